"""The claim tests on data whose verdict is known (unit tests of every claim function), and the
controls table (sins_cli.analysis.controls) on synthetic results: every claim C1-C12 gets its known answer.

Expected values here are written by hand from the construction of the data, never taken from the
code under test.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from sins_cli.analysis import claims as C
from sins_cli.analysis import claims_set2 as L
from sins_cli.analysis import worlds as W
from sins_cli.analysis.comparisons import Comparison
from sins_cli.analysis import controls as K

from test_report import write_results

REPS, N = 4, 200


def _curve(kind: str, rng, n=N) -> np.ndarray:
    """Steps per world, replications x worlds: flat noise, or a learner falling from 3x to 100 steps."""
    noise = rng.lognormal(0.0, 0.25, size=(REPS, n))
    i = np.arange(n)
    level = {"flat": 100.0 + 0 * i, "fast": 100.0 * (1 + 2.0 * np.exp(-i / 1.0)),
             "slow": 100.0 * (1 + 2.0 * np.exp(-i / 10.0)), "late": 100.0 * (1 + 2.0 * np.exp(-i / 80.0))}[kind]
    return level * noise


def _gain(kind: str, rng, frozen=150.0) -> np.ndarray:
    """Per-world gains over a frozen learner at a flat 150 steps (its own noise)."""
    return frozen * rng.lognormal(0.0, 0.1, size=(REPS, N)) / _curve(kind, rng)


def test_learning_test_against_the_frozen_learner():
    rng = np.random.default_rng(11)
    fast, flat = _gain("fast", rng), _gain("flat", rng, frozen=100.0)
    assert L.check_learns("fast", fast).verdict == "holds"  # settled at 100 steps against 150: a gain of 1.5
    assert L.check_learns("flat", flat).verdict == "does not hold"  # the frozen learner's own level
    assert L.check_settled("fast", fast).verdict == "holds"
    assert L.check_settled("flat", flat).verdict == "holds"  # a flat curve gains nothing after world 40
    # a curve still falling after world 40 is not "settled by world 40"
    assert L.check_settled("late", _gain("late", rng, frozen=200.0)).verdict == "does not hold"
    # a learner that settles within 2 worlds learns: D37's own-curve ratio could not see it (about 1.0)
    assert abs(float(np.mean(L.learning_gain(_curve("fast", rng)))) - 1.0) < 0.1
    # one replication: world order cannot be resampled
    assert L.check_learns("one", fast[:1]).verdict == "inconclusive"


def test_slower_and_no_later_gain():
    rng = np.random.default_rng(12)
    fast, slow = _gain("fast", rng), _gain("slow", rng)
    assert L.check_slower("x", slow, fast).verdict == "holds"
    assert L.check_slower("x", fast, slow).verdict == "does not hold"
    assert L.check_slower("x", fast, fast).verdict == "does not hold"  # identical: ratio exactly 1
    assert L.check_no_later_gain("x", slow, fast).verdict == "holds"
    assert L.check_no_later_gain("x", 2.0 * fast, fast).verdict == "does not hold"
    with pytest.raises(W.NotRun):
        L.learn_windows(60)


def test_early_share_of_a_step_learner():
    """Gain 1 before world k, 2 from k: the share of the settled gain over worlds 0-39, by hand."""
    for k, share in ((0, 1.0), (2, 1.0), (10, (5 * 1 + 15 * 2 + 20 * 2) / 80), (30, (5 + 15 + 20 * 1.5) / 80)):
        g = np.where(np.arange(N) < k, 1.0, 2.0)[None, :].repeat(2, axis=0)
        assert np.allclose(L.early_share(g), share), k
    g = np.where(np.arange(N) < 30, 1.0, 2.0)[None, :].repeat(2, axis=0)
    assert L.window_gain(g, "before40").tolist() == [1.5, 1.5]  # 10 worlds at 1, 10 at 2: the median on the step
    assert L.window_gain(g, "settled").tolist() == [2.0, 2.0]


def _set1_frame(levels: dict, worlds=30, reps=3) -> pd.DataFrame:
    """set-1 rows: system -> (solved fraction, steps, collisions, distance, time) at both clutters."""
    rng = np.random.default_rng(5)
    frames = []
    for seq, clutter in (("c15", 0.15), ("c50", 0.5)):
        for point, (solved, steps, vc, dist, ms) in levels.items():
            for r in range(reps):
                idx = np.arange(worlds)
                frames.append(pd.DataFrame({
                    "point": point, "system": point.split("-")[0], "sequence": seq, "replication": r,
                    "clutter": clutter, "world_index": idx, "solved": idx < round(solved * worlds),
                    "steps": steps * rng.uniform(0.95, 1.05, worlds), "virtual_collisions": vc + 0 * idx,
                    "distance": dist * rng.uniform(0.95, 1.05, worlds),
                    "actual_optimal_ratio": dist / 40 * rng.uniform(0.95, 1.05, worlds),
                    "time_ms": ms * rng.uniform(0.95, 1.05, worlds)}))
    return pd.concat(frames, ignore_index=True)


BASE = {"static15": (1.0, 100, 2.0, 60, 1.0), "static50": (1.0, 110, 2.0, 62, 1.0),
        "staticH": (0.8, 200, 3.0, 60, 1.0), "random": (1.0, 120, 4.0, 70, 1.2)}
SINS = "sins-mc10-ms10-ci4"


def test_c11_and_c12_on_known_frames():
    good = _set1_frame({**BASE, SINS: (1.0, 90, 1.0, 58, 5.0)})  # better everywhere but time
    v = {c.id: c.verdict for c in C.evaluate({"set1": good})}
    assert v["C11"] == "holds" and v["C12"] == "holds"
    bad = _set1_frame({**BASE, SINS: (1.0, 150, 1.0, 90, 5.0)})  # more steps and distance than random
    v = {c.id: c for c in C.evaluate({"set1": bad})}
    assert v["C12"].verdict == "does not hold"  # steps, distance, actual/optimal and time fail
    assert v["C11"].verdict == "holds"  # fewer collisions than random still counts
    worse = _set1_frame({**BASE, SINS: (0.5, 150, 5.0, 90, 5.0)})
    assert C.evaluate_claim("C11", {"set1": worse}).verdict == "does not hold"


def test_c1_to_c5_and_c10_on_known_frames():
    df = _set1_frame({**BASE, SINS: (1.0, 101, 1.0, 61, 5.0)})
    v = {c.id: c.verdict for c in C.evaluate({"set1": df})}
    assert v["C1"] == "holds" and v["C2"] == "holds" and v["C3"] == "holds" and v["C10"] == "holds"
    assert v["C4"] == "holds"  # random solves more than staticH (all vs 80%) and travels farther than sins
    df = _set1_frame({**BASE, SINS: (0.8, 200, 3.0, 60, 1.0)})  # sins behaves as staticH
    v = {c.id: c.verdict for c in C.evaluate({"set1": df})}
    assert v["C1"] == v["C3"] == v["C5"] == "does not hold"


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> dict:
    from sins_cli.run import store

    root = write_results(tmp_path_factory.mktemp("results"))
    d = {e: store.read_metrics(root, e) for e in ("set1", "set2", "set3", "set4")}
    s2 = d["set2"]
    frozen = s2[s2["point"] == "staticH"].assign(point="sins_frozen-mc20-ms15-ci4", system="sins_frozen")
    d["set2"] = pd.concat([s2, frozen], ignore_index=True)
    return d


def test_frozen_point_is_not_a_grid_point(data):
    assert "sins_frozen-mc20-ms15-ci4" not in W.sins_points(data["set2"])
    assert W.frozen_points(data["set2"]) == ["sins_frozen-mc20-ms15-ci4"]


def test_every_claim_passes_its_controls_on_synthetic_results(data):
    found = K.run_controls(data)
    t = K.table(found)
    assert list(t.columns) == ["claim", "control", "expected", "verdict", "passed", "shift_se", "detection_rate"]
    assert set(t["claim"]) == {f"C{i}" for i in range(1, 13)}
    assert set(t["expected"]) <= {"holds", "does not hold", "not holds"}
    # the synthetic rows solve a fixed share of worlds in every replication: no noise to size a shift by
    unsized = t["control"].str.startswith("shifted by standard errors (") & (t["verdict"] == "not run")
    for row in t[~unsized].itertuples():
        if row.expected == "not holds":
            assert row.verdict in ("does not hold", "inconclusive"), row
        else:
            assert row.verdict == row.expected, row
    assert (t[~unsized]["passed"] == "yes").all()
    # each claim has a control that must hold and one that must not
    for cid in t["claim"].unique():
        mine = t[(t["claim"] == cid) & ~unsized]
        assert (mine["expected"] == "holds").any() and (mine["expected"] != "holds").any(), cid
    # with 3 replications the redrawn-replication rates are not measured
    assert t["detection_rate"].isna().all()


def test_a_broken_test_fails_its_control(data, monkeypatch):
    """A learning test that always says 'learns' is caught by the non-learner controls."""
    always = lambda label, m: Comparison(label + " learns", "ratio", 2.0, 2.0, 2.0, "", "holds", "", "ratio")  # noqa
    monkeypatch.setattr(L, "check_learns", always)
    c6 = K.run_controls(data, ["C6"])
    found = [c for c in c6 if c.control.startswith("learns") and c.expected != "holds"]
    assert found and all(c.passed == "no" for c in found)
    assert "C6 failed at least one" in K.summary(c6)
