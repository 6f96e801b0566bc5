"""The robustness grid: its tasks are the ones Hydra would plan, what conditions share is reused exactly,
a condition that changes no row is the baseline, and a mistake in a condition is one line."""

from __future__ import annotations

import pandas as pd
import pyarrow.parquet as pq
import pytest

from helpers import LINE, invoke

# a small grid: two stages of the paper, a few worlds, the serial executor (one process)
SMALL = ["worlds=4", "replications=2", "max_steps=200", "executor=serial"]


@pytest.fixture(scope="module")
def baseline_plan():
    from sins_cli.run.plan import plan_run

    return plan_run(SMALL)


@pytest.mark.parametrize("condition", ["seed-1", "good_motion_0.2", "collision_at_sphere_edge"])
def test_a_conditions_derived_tasks_are_the_tasks_hydra_plans_for_it(baseline_plan, condition):
    from sins_cli.run import robustness as R
    from sins_cli.run.plan import plan_run

    cfg, plans = baseline_plan
    cond = {c.name: c for c in R.conditions_of(cfg)}[condition]
    derived = R.derive(cond, plans, R.check_reading(cond, SMALL))
    _, planned = plan_run(SMALL + cond.overrides, cond.suffix)
    assert [s for s, _e, _t in derived] == [s for s, _o, _t in planned]
    for (_s, name, mine), (_s2, _o, theirs) in zip(derived, planned):
        assert len(mine) == len(theirs) > 0
        for a, b in zip(mine, theirs):
            assert (a.experiment, a.stream, a.task_id, a.config_hash) == (b.experiment, b.stream, b.task_id,
                                                                            b.config_hash)
            assert a.settings == b.settings


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    """baseline, a reading of SINS alone, a reading outside every hash (it changes no row), and the peers on the
    report's seed (``robustness.peers``' default)."""
    from pipelines import robustness

    root = tmp_path_factory.mktemp("robustness")
    ov = SMALL + [f"results_dir={root / 'results'}", f"reports_dir={root / 'reports'}",
                  "+robustness.readings.gm=['sins.good_motion=0.2']", "+robustness.readings.barn=['estimators.barn_k=3']",
                  "robustness.seeds=[0]", "robustness.conditions=[gm,barn]"]
    lines = []
    path = robustness.run(ov, log=lines.append, paper_report=False)
    return root, ov, lines, path


def _rows(root, experiment):
    from sins_cli.run.store import read_metrics

    return read_metrics(root / "results", experiment).drop(columns=["experiment"])


def test_the_grid_writes_its_report_grid_figure_and_the_paper_reports_column(grid, tmp_path):
    from types import SimpleNamespace

    from sins_cli.report.robustness import robustness_column

    root, _ov, lines, path = grid
    assert lines[0].startswith("[robustness] 4 conditions (the baseline, 0 other root seeds, 2 readings, the peers on "
                               "1 root seed)")
    text = (root / "reports" / "robustness" / "report.md").read_text()
    assert "## SINS+ and SINS against the peers, on every root seed" in text and "on 1 root seed: " in text
    assert "figures/verdict_grid.png" in text and (root / "reports" / "robustness" / "figures" / "verdict_grid.png").is_file()
    assert "verdict_grid.svg" not in text  # report.formats' default: png only
    summary = pq.read_table(root / "results" / "robustness" / "summary.parquet").to_pandas()
    assert list(summary["claim"]) == [f"C{i}" for i in range(1, 13)]
    claims = [SimpleNamespace(id=r.claim, verdict=r.baseline) for r in summary.itertuples()]
    column = robustness_column(root / "results", claims)
    # the grid ran a subset of the configured readings: every label says it is a partial grid's
    for (cid, text), label in zip(column.items(), summary["column"]):
        assert text.startswith(label) and "a partial grid: 1 of 1 seeds, 1 of " in text, (cid, text)
    # barn changes no task of the baseline: a check, shown but not counted among the readings
    verdicts = pq.read_table(root / "results" / "robustness" / "verdicts.parquet").to_pandas()
    assert set(verdicts[verdicts["condition"] == "barn"]["kind"]) == {"check"}
    assert set(verdicts[verdicts["condition"] == "gm"]["kind"]) == {"reading"} and (summary["readings"] == 1).all()
    assert "(barn) changed no task of the baseline" in (root / "reports" / "robustness" / "report.md").read_text()
    pooled = pq.read_table(root / "results" / "robustness" / "pooled.parquet").to_pandas()
    assert {"claim", "comparison", "model", "verdict"} <= set(pooled.columns)
    assert (root / "reports" / "robustness" / "tables" / "pooled.csv").is_file()
    from sins_cli.report.robustness import _partial

    row = summary.iloc[0]
    assert _partial(row, {"seeds": int(row["seeds"]), "readings": int(row["readings"])}) == ""
    assert _partial(row, None) == ""
    # a claim whose verdict is not the grid's baseline's: the column says the grid is stale
    other = [SimpleNamespace(id="C1", verdict="a verdict no grid gives")]
    assert robustness_column(root / "results", other)["C1"].startswith("stale")
    assert robustness_column(tmp_path, claims)["C1"].startswith("no robustness results")


def test_a_condition_outside_every_hash_reuses_every_task_and_is_the_baseline(grid):
    root, _ov, lines, _path = grid
    barn = [ln for ln in lines if ln.startswith("[robustness] barn:")][0]
    assert "(0 run," in barn
    v = pq.read_table(root / "results" / "robustness" / "verdicts.parquet").to_pandas()
    base = v[v["condition"] == "baseline"].set_index("claim")["verdict"]
    mine = v[v["condition"] == "barn"].set_index("claim")["verdict"]
    assert mine.equals(base)
    for stage in ("set1", "set2", "set3", "set4"):
        a, b = _rows(root, stage), _rows(root, f"{stage}__robust-barn")
        pd.testing.assert_frame_equal(a.sort_values(["point", "sequence", "replication", "world_index"]).reset_index(drop=True),
                                      b.sort_values(["point", "sequence", "replication", "world_index"]).reset_index(drop=True))


def test_a_reading_of_sins_alone_reuses_the_static_rows_bit_identical_to_recomputing_them(grid, tmp_path):
    """The good-motion reading's static and random tasks are linked from the baseline; recomputed from
    nothing (overwrite, a fresh results_dir) they are the same rows in every column but time."""
    from sins_cli.run.stages import run_stage

    root, ov, lines, _path = grid
    gm = [ln for ln in lines if ln.startswith("[robustness] gm:")][0]
    reused = int(gm.split(" run, ")[1].split(" reused")[0].replace(",", ""))
    assert reused > 0
    mine = _rows(root, "set1__robust-gm")
    statics = mine[~mine["point"].str.startswith("sins")]
    fresh_dir = tmp_path / "fresh"
    run_stage("set1", SMALL + ["sins.good_motion=0.2", f"results_dir={fresh_dir}"], quiet=True)
    from sins_cli.run.store import read_metrics

    fresh = read_metrics(fresh_dir, "set1").drop(columns=["experiment"])
    fresh = fresh[~fresh["point"].str.startswith("sins")]
    key = ["point", "sequence", "replication", "world_index"]
    a = statics.sort_values(key).reset_index(drop=True).drop(columns=["time_ms"])
    b = fresh.sort_values(key).reset_index(drop=True).drop(columns=["time_ms"])
    pd.testing.assert_frame_equal(a, b)
    assert len(a) > 0
    # and SINS itself did change: the reading is not a no-op
    sins_base = _rows(root, "set1")
    assert not sins_base[sins_base["point"].str.startswith("sins")]["steps"].reset_index(drop=True).equals(
        mine[mine["point"].str.startswith("sins")]["steps"].reset_index(drop=True))


def test_a_rerun_plans_nothing_to_run_or_reuse(grid):
    from pipelines import robustness
    from sins_cli.run import reuse

    root, ov, _lines, _path = grid
    cfg, conditions, derived = robustness.plan(ov)
    index = reuse.finished_index(cfg.results_dir, [e for c in conditions for _s, e, _t in derived[c.name]])
    line, est = robustness.plan_line(cfg, conditions, derived, index)
    assert est.tasks == 0 and " 0 reused from another condition, 0 to run (0 worlds" in line, line


@pytest.mark.parametrize("override,names", [
    ("+robustness.readings.bad=['sins.max_case=3']", "robustness.readings.bad"),
    ("+robustness.readings.bad=['sins.explore_range=sideways']", "robustness.readings.bad"),
    ("+robustness.readings.bad=['sins.max_cases=30']", "robustness.readings.bad"),
    ("+robustness.readings.bad=['seed=3']", "robustness.readings.bad"),
    ("robustness.conditions=[nothing_like_it]", "robustness.conditions"),
])
def test_a_mistake_in_a_condition_is_one_line_naming_it_before_anything_runs(tmp_path, override, names):
    r = invoke("robustness", f"results_dir={tmp_path / 'r'}", f"reports_dir={tmp_path / 'p'}", *SMALL, override)
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and LINE.match(lines[0]) and names in lines[0], r.output
    assert not (tmp_path / "r").exists() and not (tmp_path / "p").exists()


def test_the_labels_of_a_claim():
    from sins_cli.analysis.robustness import summary

    rows = []
    for cond, kind, verdicts in [("baseline", "baseline", ["holds", "holds", "holds"]),
                                 ("seed-1", "seed", ["holds", "inconclusive", "holds"]),
                                 ("r1", "reading", ["holds", "holds", "does not hold"]),
                                 ("r2", "reading", ["holds", "holds", "holds"])]:
        rows += [{"condition": cond, "kind": kind, "claim": c, "verdict": v} for c, v in zip(["C1", "C2", "C3"], verdicts)]
    s = summary(pd.DataFrame(rows)).set_index("claim")
    assert list(s["robustness"]) == ["robust", "seed-sensitive", "reading-sensitive"]
    # the column the paper report shows is the directional label (D117-D118), with the readings that change it
    assert s.loc["C1", "column"] == "holds on every seed and reading"
    assert s.loc["C2", "column"] == "holds on 1 of 2 seeds, 2 of 2 readings"
    assert s.loc["C3", "column"] == "holds on 2 of 2 seeds, 1 of 2 readings (readings that change it: r1)"
    assert (s.loc["C1", "seeds_holds"], s.loc["C1", "seeds"], s.loc["C1", "readings_holds"]) == (2, 2, 2)
