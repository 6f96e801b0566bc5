"""The peers report's direction controls (D60): written by hand per estimator, blind to DIRECTION, so a wrong
direction of any estimator fails them; and lm_staticH, Learning Momentum from staticH's start (D61)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import sins_cli.analysis.peers as peers
from sins_cli.analysis.peers import DIRECTION, HAND_CONTROLS, SELF, control_summary, controls
from sins_cli.config import ConfigError, compose_config, settings_of
from sins_cli.run.tasks import plan_tasks

# SINS-like per-replication values: some collisions and some unsolved worlds in every replication
MEANS = {"percent_solved": 95.0, "avg_steps": 190.0, "avg_distance": 130.0, "avg_actual_optimal": 3.3,
         "avg_virtual_collisions": 3.2, "avg_time_ms": 0.3, "barn_score": 0.23}


def _reps(seed=3, **fixed) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    rows = []
    for system in ("sins", "lm", "sins_twin"):
        for r in range(10):
            values = {e: m * (1 + rng.normal(0, 0.03)) for e, m in MEANS.items()}
            if system == "sins":
                values.update({e: v[r] for e, v in fixed.items()})
            rows.append({"sequence": "c50", "system": system, "point": system, "replication": r, **values})
    return pd.DataFrame(rows)


def _hand(table: pd.DataFrame) -> pd.DataFrame:
    return table[table["can_fail"]]


@pytest.mark.parametrize("method", ["bootstrap", "t"])
def test_the_hand_written_controls_pass_with_the_real_directions(method):
    table = controls(_reps(), "w", "c50", list(DIRECTION), method=method)
    hand = _hand(table)
    assert len(hand) == len(HAND_CONTROLS) == 13 and hand["passed"].all()
    assert set(hand["system"]) == {"sins"}
    # each row states its own expected verdict: worse for a copy made worse, better for one made better
    expected = {c: x for _, c, _, x in HAND_CONTROLS}
    assert hand["expected"].tolist() == [expected[c] for c in hand["control"]]
    assert set(hand["expected"]) == {"worse", "better"}
    s = control_summary(table)
    assert s["could_fail"] == s["could_fail_passed"] == 13
    assert s["by_construction"] == 2 * 7 and s["total"] == 13 + 2 * 7  # self of sins and lm (not the twin)


@pytest.mark.parametrize("estimator", list(DIRECTION))
@pytest.mark.parametrize("method", ["bootstrap", "t"])
def test_a_flipped_direction_fails_that_estimators_hand_written_controls(monkeypatch, estimator, method):
    monkeypatch.setattr(peers, "DIRECTION", {**DIRECTION, estimator: -DIRECTION[estimator]})
    table = controls(_reps(), "w", "c50", list(DIRECTION), method=method)
    hand = _hand(table)
    failed = hand[~hand["passed"]]
    assert len(failed) >= 1 and set(failed["estimator"]) == {estimator}
    assert hand.loc[hand["estimator"] == estimator, "passed"].sum() == 0  # every control of it fails
    # the self controls pass whatever the direction: they are no evidence, and counted apart
    assert table.loc[table["control"] == SELF, "passed"].all()
    s = control_summary(table)
    assert s["could_fail_passed"] < s["could_fail"]


def test_a_clipped_control_is_made_only_where_it_moves_every_replication():
    # one replication without a virtual collision and one with every world solved: their better copies
    # (one fewer collision, 5 points more solved) would leave that replication as it is
    collisions = [0.0] + [2.0] * 9
    solved = [100.0] + [90.0] * 9
    hand = _hand(controls(_reps(avg_virtual_collisions=collisions, percent_solved=solved), "w", "c50",
                          list(DIRECTION)))
    made = set(hand["control"])
    assert "one fewer virtual collision per world (clipped at 0)" not in made
    assert "5 points more worlds solved (clipped at 100)" not in made
    assert "one more virtual collision per world" in made and "5 points fewer worlds solved (clipped at 0)" in made
    assert len(hand) == 11 and hand["passed"].all()
    # clipped but still a shift in every replication (0.4 -> 0): made, and found better
    hand = _hand(controls(_reps(avg_virtual_collisions=[0.4] * 5 + [1.5] * 5), "w", "c50", list(DIRECTION)))
    row = hand[hand["control"] == "one fewer virtual collision per world (clipped at 0)"]
    assert row["passed"].tolist() == [True]


def test_without_a_reference_there_is_no_barn_control():
    est = [e for e in DIRECTION if e != "barn_score"]
    hand = _hand(controls(_reps(), "w", "c50", est))
    assert len(hand) == 12 and "barn_score" not in set(hand["estimator"])


# --- lm_staticH: Learning Momentum from staticH's start ------------------------------------------------------

def test_lm_staticH_starts_from_staticH_and_is_lm_otherwise():
    s = settings_of(compose_config(["experiment=single", "system=lm_staticH"]))
    lm = settings_of(compose_config(["experiment=single", "system=lm"]))
    static = s["systems"]["staticH"]
    assert s["system"]["kind"] == "lm"
    assert s["lm"]["start"] == {k: static[k] for k in ("obstacle_gain", "goal_gain", "noise_gain",
                                                        "noise_persistence")}
    assert lm["lm"]["start"] == {"obstacle_gain": 1.0, "goal_gain": 1.0, "noise_gain": 0.0,
                                 "noise_persistence": 10.0}
    assert {k: v for k, v in s["lm"].items() if k != "start"} == {k: v for k, v in lm["lm"].items() if k != "start"}
    # it follows staticH's calibrated values in the config
    moved = settings_of(compose_config(["experiment=single", "system=lm_staticH", "systems.staticH.goal_gain=0.6"]))
    assert moved["lm"]["start"]["goal_gain"] == 0.6


def test_an_lm_variant_pins_only_known_checked_settings():
    with pytest.raises(ConfigError, match="systems.lm_staticH.lm.start.goal_gain"):
        compose_config(["experiment=single", "system=lm_staticH", "systems.lm_staticH.lm.start.goal_gain=-1"])
    with pytest.raises(ConfigError, match="unknown lm setting"):
        compose_config(["experiment=single", "system=lm_staticH", "+systems.lm_staticH.lm.begin=1"])
    with pytest.raises(ConfigError, match="systems.random.lm"):
        compose_config(["experiment=single", "+systems.random.lm={interval: 5}"])


def test_lm_staticH_runs_in_every_peers_experiment_and_changes_no_other_hash():
    for e in ("peers_set1", "peers_unseen_c30", "peers_unseen_large", "peers_unseen_small"):
        ov = [f"experiment={e}"]
        cfg = compose_config(ov)
        systems = list(cfg.experiment.systems)
        assert systems[systems.index("lm") + 1] == "lm_staticH", e
    ov = ["experiment=peers_set1", "replications=1"]
    tasks = {t.point: t for t in plan_tasks(compose_config(ov), ov) if t.sequence == "c15"}
    assert tasks["lm_staticH"].config_hash != tasks["lm"].config_hash
    assert tasks["lm_staticH"].settings["lm"]["start"]["goal_gain"] == 0.45
    ov = ["experiment=set1"]
    set1 = {(t.point, t.sequence, t.replication): t.config_hash for t in plan_tasks(compose_config(ov), ov)}
    assert set1[("static15", "c15", 0)] == "123aa99b56fd12e2"
    assert peers.ORDER[peers.ORDER.index("lm") + 1] == "lm_staticH"
