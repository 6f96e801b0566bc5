"""The shifted controls (sins_cli.analysis.controls_noisy, decisions D63-D64) on small noisy synthetic
results: the shift lands the estimate where it says, the controls pass on a sound test, and a test
hard-wired to one answer fails them.

Expected values are written by hand from the construction of the data.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from sins_cli.analysis import claims_set1
from sins_cli.analysis import controls as K
from sins_cli.analysis import controls_noisy as N
from sins_cli.analysis.comparisons import Comparison

REPS, WORLDS = 10, 20
SINS = "sins-mc10-ms10-ci4"
# system -> (P(solved), steps, collisions, distance, time): staticH solves fewest, random travels farthest
LEVELS = {"static15": (0.97, 100, 2.0, 60, 1.0), "static50": (0.97, 110, 2.5, 62, 1.0),
          "staticH": (0.85, 150, 3.0, 60, 1.0), "random": (0.97, 120, 4.0, 75, 1.2),
          SINS: (0.97, 98, 1.0, 58, 3.0)}


def _set1() -> pd.DataFrame:
    """Per-world rows with noise in every column, replication effects included."""
    rng = np.random.default_rng(7)
    frames = []
    for seq, clutter in (("c15", 0.15), ("c50", 0.5)):
        for point, (p, steps, vc, dist, ms) in LEVELS.items():
            for r in range(REPS):
                u = rng.lognormal(0, 0.05)  # a replication's own level
                frames.append(pd.DataFrame({
                    "point": point, "system": point.split("-")[0], "sequence": seq, "replication": r,
                    "clutter": clutter, "world_index": np.arange(WORLDS), "solved": rng.random(WORLDS) < p,
                    "steps": steps * u * rng.lognormal(0, 0.2, WORLDS), "virtual_collisions": rng.poisson(vc, WORLDS),
                    "distance": dist * u * rng.lognormal(0, 0.1, WORLDS),
                    "actual_optimal_ratio": dist / 40 * rng.lognormal(0, 0.1, WORLDS),
                    "time_ms": ms * rng.lognormal(0, 0.1, WORLDS)}))
    return pd.concat(frames, ignore_index=True)


@pytest.fixture(scope="module")
def data() -> dict:
    return {"set1": _set1()}


def test_the_shift_puts_the_estimate_k_standard_errors_from_the_margin():
    rng = np.random.default_rng(1)
    ma, mb = rng.normal(10, 1, 10), rng.normal(9, 1, 10)
    se = N.standard_error(ma, mb, "difference")
    assert se == pytest.approx(np.std(ma - mb, ddof=1) / np.sqrt(10))
    for k in (3.0, 0.0, -3.0):
        c = N.shift_for(ma, mb, "difference", -2.0, "above", k, se)
        assert ma.mean() - (mb + c).mean() == pytest.approx(-2.0 + k * se)
        c = N.shift_for(ma, mb, "difference", 0.0, "below", k, se)
        assert ma.mean() - (mb + c).mean() == pytest.approx(-k * se)
    # a ratio: b times f; the SE scales with the ratio, so the estimate is k of its own SEs from the margin
    se = N.standard_error(ma, mb, "ratio")
    f = N.shift_for(ma, mb, "ratio", 1.1, "below", 3.0, se)
    r = ma.mean() / (f * mb).mean()
    assert r == pytest.approx(1.1 - 3.0 * N.standard_error(ma, f * mb, "ratio"))


def test_shifted_controls_pass_on_a_sound_test(data):
    found = K.run_controls(data, ["C1", "C4"])
    t = K.table(found)
    shifted = t[t["shift_se"].notna()]
    assert set(shifted["claim"]) == {"C1", "C4", "pooled"}
    assert (t["passed"] == "yes").all(), t[t["passed"] != "yes"]
    # each claim: a shifted control that must hold and one that must say "does not hold"
    for cid in ("C1", "C4"):
        mine = shifted[shifted["claim"] == cid]
        assert {"holds", "not holds", "does not hold"} <= set(mine["expected"]), cid
    rates = shifted.dropna(subset=["detection_rate"])
    assert len(rates[rates["claim"] != "pooled"]) == 3 * 4  # 4 SE, 3 SE and 0 for each of 4 comparisons
    pool = rates[rates["claim"] == "pooled"].set_index("shift_se")["detection_rate"]
    assert pool[4.0] >= 0.9 and pool[0.0] <= 0.075 and pool[4.0] >= pool[3.0] >= pool[0.0]
    assert "redrawn replication sets" in K.summary(found)


def _always(verdict):
    def compare(label, a, b, statistic, test, margin, kind):
        return Comparison(label, statistic, 0.0, 0.0, 0.0, f"CI lower bound > {margin:g}" if test == "above" else
                          f"CI upper bound < {margin:g}", verdict, "replications (n=10)", kind)
    return compare


def test_a_test_hard_wired_to_holds_fails_its_shifted_controls(data, monkeypatch):
    monkeypatch.setattr(claims_set1, "compare", _always("holds"))
    t = K.table(K.run_controls(data, ["C1"]))
    bad = t[(t["passed"] == "no")]
    assert (bad["shift_se"] <= 0).any()  # the zero and -3 SE shifts catch it
    assert "does not hold" in set(bad["expected"])


def test_a_c4_hard_wired_to_does_not_hold_fails_a_control(data, monkeypatch):
    monkeypatch.setattr(claims_set1, "compare", _always("does not hold"))
    t = K.table(K.run_controls(data, ["C4"]))
    # every must-hold control the claim's own test decides (not the 4-SE rows of the redrawn replications)
    by_test = t[(t["expected"] == "holds") & (t["shift_se"].isna() | (t["shift_se"] == 3.0))]
    assert len(by_test) >= 3 and (by_test["passed"] == "no").all()
