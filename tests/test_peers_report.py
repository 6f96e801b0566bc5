"""SINS against its peers: the BARN score, the bandit without context, the paired comparisons and
their controls, and experiment=peers end to end (its report)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from sins_cli.analysis import estimators as est
from sins_cli.analysis.peers import (BETTER, DIRECTION, UNCLEAR, WORSE, comparisons, control_summary, controls,
                                     with_reference)
from sins_cli.config import ConfigError, compose_config, settings_of
from sins_cli.model.world import WorldFileError, world_from_dict
from sins_cli.run.tasks import plan_tasks

from helpers import assert_one_line_error, good_world, invoke


def _rows(steps, solved, collisions, ot):
    return pd.DataFrame({"steps": steps, "solved": solved, "virtual_collisions": collisions, "optimal_time": ot})


# --- the BARN score ------------------------------------------------------------------------------------

def test_barn_score_clips_the_time_between_k_and_8_optimal_times():
    # OT = 10 steps: 5 steps (faster than k x OT) scores 1/k; 40 scores 10/40; 100 (over 8 x OT) scores 1/8
    s = est.barn_scores(_rows([5, 20, 40, 100], [True] * 4, [0] * 4, [10.0] * 4))
    assert s.tolist() == [0.5, 0.5, 0.25, 0.125]
    k4 = est.EstimatorSettings(barn_k=4.0)
    assert est.barn_scores(_rows([5, 40], [True, True], [0, 0], [10.0, 10.0]), settings=k4).tolist() == [0.25, 0.25]


def test_barn_score_is_zero_when_unsolved_or_collided_and_nan_without_a_reference():
    s = est.barn_scores(_rows([20, 20, 20, 20], [False, True, True, True], [0, 2, 0, 0], [10.0, 10.0, np.inf, np.nan]))
    assert s[0] == 0.0 and s[1] == 0.0 and np.isnan(s[2]) and np.isnan(s[3])
    lenient = est.EstimatorSettings(barn_k=2.0, barn_collision_fails=False)
    assert est.barn_scores(_rows([20], [True], [2], [10.0]), settings=lenient)[0] == 0.5


def test_barn_k_is_a_checked_config_value():
    assert compose_config([]).estimators.barn_k == 2.0
    with pytest.raises(ConfigError, match="estimators.barn_k"):
        compose_config(["estimators.barn_k=0"])
    with pytest.raises(ValueError, match="estimators.barn_k"):
        est.EstimatorSettings(barn_k=9.0)


def test_the_estimators_gain_the_barn_score_only_with_a_reference():
    rows = pd.DataFrame({"sequence": "s", "point": "p", "replication": [0, 0, 1, 1], "solved": True, "steps": 20,
                         "distance": 40.0, "actual_optimal_ratio": 1.0, "virtual_collisions": 0, "time_ms": 0.1})
    assert "barn_score" not in est.final_table(rows).columns
    with_ref = rows.assign(optimal_time=[10.0, 5.0, 10.0, 5.0])  # scores 0.5, 0.25 in each replication
    table = est.final_table(with_ref)
    assert table["barn_score"].iloc[0] == pytest.approx(0.375) and table["barn_score_ci"].iloc[0] == 0.0


def test_a_world_file_carries_a_reference_length_checked_and_kept():
    w = world_from_dict({**good_world(), "reference_length": 70.5})
    assert w.reference_length == 70.5 and world_from_dict(w.to_dict()).reference_length == 70.5
    assert "reference_length" not in world_from_dict(good_world()).to_dict()
    for bad in (0, -3.0, "far", float("inf")):
        with pytest.raises(WorldFileError, match="reference_length"):
            world_from_dict({**good_world(), "reference_length": bad})


def test_a_suite_with_reference_lengths_reports_the_barn_score(tmp_path):
    d = tmp_path / "suite"
    d.mkdir()
    (d / "a.json").write_text(json.dumps({**good_world(), "reference_length": 60.0}))
    (d / "b.json").write_text(json.dumps(good_world()))  # no reference: no score for this world
    results = tmp_path / "results"
    res = invoke("run", "experiment=single", "system=static15", "replications=2", "executor=serial", "quiet=true",
                 f"world.suite={d}", f"results_dir={results}")
    assert res.exit_code == 0, res.output
    assert "barn_sco" in res.stdout
    from sins_cli.run.store import read_metrics

    df = read_metrics(results, "single").sort_values(["replication", "world_file"])
    assert df["optimal_time"].tolist()[:1] == [60.0] and np.isnan(df["optimal_time"].tolist()[1])
    assert np.isfinite(est.estimators_of(df)["barn_score"])


def test_generated_worlds_take_the_shortest_path_as_the_reference():
    df = pd.DataFrame({"shortest_distance": [40.0, np.inf], "steps": [50, 50]})
    assert with_reference(df, 2.0)["optimal_time"].tolist() == [20.0, np.inf]
    suite_rows = df.assign(optimal_time=[7.0, 7.0])
    assert with_reference(suite_rows, 2.0)["optimal_time"].tolist() == [7.0, 7.0]  # a suite's own reference wins


# --- the bandit without context ---------------------------------------------------------------------------

def test_the_bandit_without_context_is_the_bandit_with_one_bin():
    s = settings_of(compose_config(["experiment=single", "system=bandit_nocontext"]))
    assert s["system"]["kind"] == "bandit" and s["bandit"]["bins"] == 1
    assert settings_of(compose_config(["experiment=single", "system=bandit"]))["bandit"]["bins"] == 3


def test_a_bandit_variant_pins_only_known_checked_settings():
    res = invoke("run", "experiment=single", "system=bandit_nocontext", "systems.bandit_nocontext.bandit.bins=0")
    assert_one_line_error(res, "systems.bandit_nocontext.bandit.bins")
    res = invoke("run", "experiment=single", "system=bandit_nocontext", "+systems.bandit_nocontext.bandit.arm=1")
    assert_one_line_error(res, "unknown bandit setting")


def test_the_peers_systems_leave_the_other_experiments_hashes_alone():
    ov = ["experiment=set1"]  # the root config's bandit_nocontext must not change set 1's tasks
    set1 = {(t.point, t.sequence, t.replication): t.config_hash for t in plan_tasks(compose_config(ov), ov)}
    assert set1[("static15", "c15", 0)] == "123aa99b56fd12e2"
    ov = ["experiment=peers_set1"]
    hashes = {(t.point, t.sequence, t.replication): t.config_hash for t in plan_tasks(compose_config(ov), ov)}
    assert len(set(hashes.values())) == len(hashes) == 12 * 2 * 10  # ten systems and the two twins


# --- the paired comparisons and their controls -----------------------------------------------------------

def _reps(values: dict) -> pd.DataFrame:
    rows = []
    for system, per_rep in values.items():
        for r, v in enumerate(per_rep):
            rows.append({"sequence": "c15", "system": system, "point": system, "replication": r,
                         **{e: v[e] if isinstance(v, dict) else v for e in DIRECTION}})
    return pd.DataFrame(rows)


def test_a_clearly_worse_peer_makes_sins_better_in_every_estimator_in_its_own_direction():
    rng = np.random.default_rng(0)
    base = {e: 50 + rng.normal(0, 1, 10) for e in DIRECTION}
    # worse by hand: fewer worlds solved and a lower BARN score, more of everything else
    worse = {e: base[e] + (-20 if e in ("percent_solved", "barn_score") else 20) for e in DIRECTION}
    reps = _reps({"sins": [{e: base[e][r] for e in DIRECTION} for r in range(10)],
                  "lm": [{e: worse[e][r] for e in DIRECTION} for r in range(10)]})
    comp = comparisons(reps, "w", "c15", list(DIRECTION))
    assert set(comp["verdict"]) == {BETTER} and len(comp) == 7
    flipped = comparisons(reps, "w", "c15", list(DIRECTION), base="lm")
    assert set(flipped["verdict"]) == {WORSE}


def test_noise_alone_is_mostly_no_clear_difference():
    rng = np.random.default_rng(1)
    unclear = 0
    for trial in range(20):
        reps = _reps({"sins": list(rng.normal(50, 5, 10)), "lm": list(rng.normal(50, 5, 10))})
        comp = comparisons(reps, f"w{trial}", "c15", ["avg_steps"])
        unclear += int(comp["verdict"].iloc[0] == UNCLEAR)
    assert unclear >= 15  # ~90-95% expected under the null; 15 of 20 fails only with a broken test


def test_the_controls_pass_and_a_comparison_that_ignores_its_direction_fails_them(monkeypatch):
    rng = np.random.default_rng(2)
    # SINS-like values: a few collisions, some worlds unsolved, a BARN score under 0.5
    scale = {"percent_solved": 8.0, "barn_score": 0.03}
    reps = _reps({s: [{e: (10 + rng.normal(0, 1)) * scale.get(e, 1.0) for e in DIRECTION} for _ in range(10)]
                  for s in ("sins", "lm", "static15", "sins_twin")})
    table = controls(reps, "w", "c15", list(DIRECTION))
    summary = control_summary(table)
    # self for the three shown systems (not the twin; by construction), SINS's 13 hand-written direction
    # controls (those that can fail); the twin is a calibration
    assert summary["passed"] == summary["total"] == 3 * 7 + 13 and summary["twin_total"] == 7
    assert summary["could_fail"] == summary["could_fail_passed"] == 13 and summary["by_construction"] == 3 * 7
    assert "sins_twin" not in set(comparisons(reps, "w", "c15", list(DIRECTION))["peer"])
    # a broken verdict that always reads higher as better must fail the direction controls of steps etc.
    import sins_cli.analysis.peers as peers
    from sins_cli.analysis.verdicts import direction_verdict

    monkeypatch.setattr(peers, "direction_verdict", lambda lo, hi, d: direction_verdict(lo, hi, 1))
    broken = controls(reps, "w", "c15", list(DIRECTION))
    failed = set(broken.loc[~broken["passed"], "estimator"])
    assert failed == {e for e in DIRECTION if e not in ("percent_solved", "barn_score")}


# --- experiment=peers end to end -------------------------------------------------------------------------

# the systems a peers report shows (their twins, sins_twin and sins_plus_twin, are controls)
SHOWN_SYSTEMS = ("sins", "lm", "lm_staticH", "bandit", "bandit_nocontext", "static15", "static50", "staticH", "random",
        "sins_plus")


def _peers_run(tmp_path, experiment, *extra):
    from pipelines.run import run

    return run([f"experiment={experiment}", "worlds=3", "replications=2", "executor=serial",
                f"results_dir={tmp_path / 'results'}", f"reports_dir={tmp_path / 'reports'}", *extra], quiet=True)


def _check_report(path, world_sets: int):
    text = path.read_text()
    for s in SHOWN_SYSTEMS:
        assert f"| `{s}` |" in text, s
    assert text.count("## World set:") == world_sets
    assert "direction controls pass" in text and "pass by construction" in text and "## Time per world" in text and "BARN score" in text
    comp = pd.read_csv(path.parent / "tables" / "comparisons.csv")
    assert set(comp["peer"]) == set(SHOWN_SYSTEMS) - {"sins"}
    ctrl = pd.read_csv(path.parent / "tables" / "controls.csv")
    must = ctrl[ctrl["control"] != "twin"]
    assert must["can_fail"].any() and must.loc[~must["can_fail"], "passed"].all()  # self passes by construction
    # at 2 replications the t interval (chosen when the twin differs) may miss a 20% shift: such a failure
    # is what the direction controls are for, and the report lists it
    assert must["passed"].all() or "Failed controls" in text
    assert (ctrl["control"] == "twin").any() and "| `sins_twin` |" not in text
    # no timing run in experiment=peers (D125): its time is wall time, and the report says so
    assert text.count("experiment=peers has no timing run") == 1 and "| wall time, ms |" in text


def test_the_wall_time_line_is_there_only_when_time_is_compared():
    from sins_cli.report.document import Document
    from sins_cli.report.peers import WALL_TIME, glance_section

    rng = np.random.default_rng(5)
    reps = _reps({s: [{e: 50 + rng.normal(0, 5) for e in DIRECTION} for _ in range(5)] for s in ("sins", "lm")})
    for estimators, shown in ((list(DIRECTION), True), (["avg_steps", "percent_solved"], False)):
        doc = Document("t")
        glance_section(doc, comparisons(reps, "w", "c15", estimators), ["w"])
        assert (WALL_TIME in doc.markdown()) == shown and "D65" in WALL_TIME


def test_one_peers_stage_runs_all_its_systems_resumes_and_reports(tmp_path):
    out = _peers_run(tmp_path, "peers_unseen_c30")
    assert out.report.endswith("peers_unseen_c30/report.md")
    _check_report(tmp_path / "reports" / "peers_unseen_c30" / "report.md", 1)
    again = _peers_run(tmp_path, "peers_unseen_c30")
    assert again.summaries[0].ran == 0  # every task already done
    res = invoke("report", "--experiment", "peers_unseen_c30", f"results_dir={tmp_path / 'results'}",
                 f"reports_dir={tmp_path / 'again'}")
    assert res.exit_code == 0, res.output
    _check_report(tmp_path / "again" / "peers_unseen_c30" / "report.md", 1)


@pytest.mark.slow
def test_experiment_peers_writes_reports_peers_with_all_nine_systems(tmp_path):
    out = _peers_run(tmp_path, "peers")
    assert out.report.endswith("peers/report.md")
    _check_report(tmp_path / "reports" / "peers" / "report.md", 7)


# --- the test's own calibration ----------------------------------------------------------------------------

def test_the_t_interval_and_the_rule_that_picks_the_deciding_test():
    from scipy import stats

    from sins_cli.analysis.peers import choose, null_pairs, t_interval

    d = np.array([1.0, 2.0, 3.0, 4.0])
    half = stats.t.ppf(0.975, 3) * d.std(ddof=1) / 2.0
    assert t_interval(d) == pytest.approx((2.5 - half, 2.5 + half))
    assert all(np.isnan(t_interval(np.array([1.0]))))
    # D121: D119's rule on the skew-keeping nulls of every comparison; normal differences: t is within the bound
    rng = np.random.default_rng(3)
    reps = _reps({s: [{e: 50 + rng.normal(0, 5) for e in DIRECTION} for _ in range(10)] for s in ("sins", "lm")})
    pairs = null_pairs(reps, "w", "c15", list(DIRECTION))
    assert [k for k, *_ in pairs] == [f"peers w {e} sins - lm" for e in DIRECTION]
    method, why, skew = choose(pairs, nulls=200)
    assert method == "t" and skew["comparisons"] == 7 and skew["nulls"] == 7 * 200
    assert skew["pooled"]["t"] <= 0.075 and "within the bound" in why
    # a twin that differs from SINS in every comparison decides nothing: the pairs are SINS's against the others
    twin = reps[reps["system"] == "sins"].assign(system="sins_twin", point="sins_twin")
    for e in DIRECTION:
        twin[e] = twin[e] * 1.5
    assert null_pairs(pd.concat([reps, twin]), "w", "c15", list(DIRECTION))[0][0] == pairs[0][0]
    assert len(null_pairs(pd.concat([reps, twin]), "w", "c15", list(DIRECTION))) == len(pairs)


def test_the_percentile_bootstrap_decides_when_d119s_rule_names_it(monkeypatch):
    """D119's names map onto the peers' (its percentile is the peers' ``bootstrap``), and the verdicts then read
    that method's interval, BCa's from its own columns."""
    import sins_cli.analysis.peers as peers

    rng = np.random.default_rng(4)
    reps = _reps({s: [{e: 50 + rng.normal(0, 5) + (4 if s == "lm" else 0) for e in DIRECTION} for _ in range(10)]
                  for s in ("sins", "lm")})
    for got, want in (("percentile", "bootstrap"), ("bca", "bca"), ("t", "t")):
        monkeypatch.setattr(peers, "choose_skew", lambda rates, g=got: (g, "named"))
        assert peers.choose(peers.null_pairs(reps, "w", "c15", ["avg_steps"]), nulls=20)[0] == want
    comp = comparisons(reps, "w", "c15", ["avg_steps"], method="bca").iloc[0]
    from sins_cli.analysis.intervals import intervals
    from sins_cli.analysis.verdicts import direction_verdict

    a = reps[reps["system"] == "sins"]["avg_steps"].to_numpy()
    b = reps[reps["system"] == "lm"]["avg_steps"].to_numpy()
    lo, hi = intervals(a, b, "difference", "peers w avg_steps sins - lm")["bca"]
    assert (comp["bca_lo"], comp["bca_hi"]) == (lo, hi) and comp["method"] == "bca"
    assert comp["verdict"] == direction_verdict(lo, hi, DIRECTION["avg_steps"])


def test_on_null_data_the_bootstrap_over_ten_replications_is_liberal_and_the_t_interval_is_not():
    """Why the twin matters: two systems that differ by chance alone, 10 paired replications, 400 times."""
    from sins_cli.analysis.peers import compare_values

    rng = np.random.default_rng(7)
    boot = t = 0
    for k in range(400):
        a = pd.Series(rng.normal(100, 10, 10))
        b = pd.Series(rng.normal(100, 10, 10))
        c = compare_values(a, b, "avg_steps", f"null {k}")
        boot += c["verdict"] != UNCLEAR
        t += not (c["t_lo"] <= 0 <= c["t_hi"])
    assert 0.06 <= boot / 400 <= 0.16  # the percentile bootstrap: about 10%, twice the nominal 5%
    assert 0.02 <= t / 400 <= 0.09  # Student's t: about 5%


# --- the peers take every override a system takes ------------------------------------------------------------

@pytest.mark.parametrize("system", ["lm", "bandit", "bandit_nocontext"])
def test_a_peer_takes_the_shared_overrides_a_world_file_and_a_suite(tmp_path, system):
    from sins_cli.run.store import read_metrics

    d = tmp_path / "suite"
    d.mkdir()
    for i in range(2):
        (d / f"w{i}.json").write_text(json.dumps({**good_world(), "reference_length": 60.0 + i}))
    common = ["experiment=single", f"system={system}", "replications=2", "worlds=3", "max_steps=200", "quiet=true"]
    shared = ["seed=3", "world.clutter=0.3", "robot.sphere_of_influence=3", "params.goal_gain=[0.1,2.5]",
              "sins.control_interval=6", "trace.worlds=[1]", "executor=local", "executor.workers=2"]
    runs = {"shared": shared, "file": [f"world.file={d / 'w0.json'}", "executor=serial"],
            "suite": [f"world.suite={d}", "world.suite_order=shuffle", "executor=serial"]}
    for name, extra in runs.items():
        results = tmp_path / name
        res = invoke("run", *common, *extra, f"results_dir={results}")
        assert res.exit_code == 0, (name, res.output, res.exception)
        df = read_metrics(results, "single")
        assert len(df) == 6 and set(df["point"]) == {system}, name
    assert any((tmp_path / "shared" / "traces").rglob("*.parquet"))
    suite = read_metrics(tmp_path / "suite", "single")
    assert set(suite["optimal_time"]) == {60.0, 61.0}  # the suite's reference lengths at max_step 1
