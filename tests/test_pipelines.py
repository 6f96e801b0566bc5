"""Pipeline stages: the paper's grids, resuming, executors, recomputation, readers.

- each stage plans the paper's grid: set1 2 sequences x 5 systems x R, set2 2 x (4 + 16 + 2) x R,
  set3 1 x (4 + 4) x R, set4 1 x (4 + 4) x R;
- a stage interrupted after some tasks and resumed equals an uninterrupted one;
- serial, local and a 2-worker Dask LocalCluster give identical metric columns;
- a second run skips every task, a changed SINS setting recomputes only the SINS tasks,
  overwrite=true recomputes all;
- the results dataset reads the same with DuckDB and with pandas.
"""

from __future__ import annotations

import random

import numpy as np
import pandas as pd
import pytest

import sins_cli.run.stages as stage_mod
from sins_cli.run.stages import run_stage
from sins_cli.run import store
from sins_cli.model.library import load_library
from sins_cli.config import compose_config
from sins_cli.run.tasks import plan_tasks

KEYS = ["system", "point", "sequence", "replication", "world_index"]


def metric_columns(df: pd.DataFrame) -> pd.DataFrame:
    """Every column except the wall time, in a fixed row order."""
    return df.drop(columns=["time_ms"]).sort_values(KEYS).reset_index(drop=True)


def small(tmp_path, *extra, name="results"):
    return ["worlds=3", "replications=1", "executor=serial", "quiet=true", "max_steps=300",
            f"results_dir={tmp_path / name}", *extra]


# --- the paper's grids -----------------------------------------------------------------------------

@pytest.mark.parametrize("experiment,sequences,points", [
    ("set1", 2, 5),          # static15, static50, staticH, random, SINS (10, 10, 4)
    ("set2", 2, 4 + 16 + 2),  # 4 fixed systems + SINS max-cases {10..40} x max-size {5..20} + the frozen learner
    # + the learner that forgets between worlds
    ("set3", 1, 4 + 4),      # 4 fixed systems + SINS control-interval {2, 4, 6, 8}
    ("set4", 1, 4 + 4),      # 4 fixed systems + SINS max-cases {10..40}
])
@pytest.mark.parametrize("replications", [1, 3])
def test_task_count_matches_the_paper_grid(experiment, sequences, points, replications):
    ov = [f"experiment={experiment}", f"replications={replications}"]
    tasks = plan_tasks(compose_config(ov), ov)
    assert len(tasks) == sequences * points * replications
    assert len({t.task_id for t in tasks}) == len(tasks) and len({t.file for t in tasks}) == len(tasks)
    assert len({t.sequence for t in tasks}) == sequences
    assert {t.replication for t in tasks} == set(range(replications))
    sins = [t for t in tasks if t.settings["system"]["kind"] == "sins" and t.settings["system"]["name"] == "sins"]
    frozen = [t for t in tasks if t.settings["system"]["name"] == "sins_frozen"]
    forget = [t for t in tasks if t.settings["system"]["name"] == "sins_forget"]
    assert len(sins) + len(frozen) + len(forget) == sequences * (points - 4) * replications
    assert len(frozen) == len(forget) == (sequences * replications if experiment == "set2" else 0)
    assert all(not t.settings["sins"]["learning"] for t in frozen)
    assert all(not t.settings["sins"]["library_across_worlds"] and t.settings["sins"]["learning"] for t in forget)
    grid = {(t.settings["sins"]["max_cases"], t.settings["sins"]["max_size"], t.settings["sins"]["control_interval"])
            for t in sins}
    expected = {"set1": {(10, 10, 4)},
                "set2": {(mc, ms, 4) for mc in (10, 20, 30, 40) for ms in (5, 10, 15, 20)},
                "set3": {(20, 15, ci) for ci in (2, 4, 6, 8)},
                "set4": {(mc, 15, 4) for mc in (10, 20, 30, 40)}}[experiment]
    assert grid == expected


def test_paper_runs_the_four_sets_and_set4_is_one_sequence_of_both_clutters():
    cfg = compose_config([])
    stages = list(cfg.experiment.stages)
    assert stages[:4] == ["set1", "set2", "set3", "set4"] and "timing" in stages[4:]  # the timing run after set 4
    ov = ["experiment=set4", "worlds=7"]
    t = plan_tasks(compose_config(ov), ov)[0]
    assert t.segments == [{"clutter": 0.15, "worlds": 7}, {"clutter": 0.5, "worlds": 7}] and t.n_worlds == 14


def test_every_system_of_a_replication_sees_the_same_worlds(tmp_path):
    run_stage("set1", small(tmp_path), quiet=True)
    df = store.read_metrics(tmp_path / "results", "set1")
    per = df.groupby(["sequence", "replication", "world_index"])["world_seed"].nunique()
    assert (per == 1).all()
    assert df.groupby("sequence")["world_seed"].nunique().min() == 3


# --- resuming --------------------------------------------------------------------------------------

def _interrupt_after(monkeypatch, k):
    """Make the stage's executor raise KeyboardInterrupt (as Ctrl-C does) after k results."""
    real = stage_mod.run_tasks

    def run_tasks(tasks, executor):
        for i, result in enumerate(real(tasks, executor)):
            if i == k:
                raise KeyboardInterrupt
            yield result

    monkeypatch.setattr(stage_mod, "run_tasks", run_tasks)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_interrupted_then_resumed_equals_uninterrupted(tmp_path, monkeypatch, seed):
    ref = run_stage("set3", small(tmp_path, name="ref"), quiet=True)
    want = metric_columns(store.read_metrics(tmp_path / "ref", "set3"))
    k = random.Random(seed).randrange(1, ref.tasks)
    with monkeypatch.context() as m:
        _interrupt_after(m, k)
        with pytest.raises(KeyboardInterrupt):
            run_stage("set3", small(tmp_path), quiet=True)
    assert len(store.load_manifest(tmp_path / "results", "set3")["tasks"]) == k
    resumed = run_stage("set3", small(tmp_path), quiet=True)
    assert (resumed.skipped, resumed.ran) == (k, ref.tasks - k)
    pd.testing.assert_frame_equal(metric_columns(store.read_metrics(tmp_path / "results", "set3")), want)
    for f in sorted((tmp_path / "ref" / "cases" / "experiment=set3").glob("*.parquet")):
        a, b = load_library(f), load_library(tmp_path / "results" / "cases" / "experiment=set3" / f.name)
        assert np.array_equal(a.cases, b.cases) and np.array_equal(a.stats, b.stats)


# --- executors ---------------------------------------------------------------------------------------

def test_serial_local_and_dask_give_identical_metrics(tmp_path):
    frames = {}
    for name, extra in (("serial", ["executor=serial"]), ("local", ["executor=local", "executor.workers=2"]),
                        ("dask", ["executor=dask", "executor.workers=2"])):
        ov = small(tmp_path, *extra, name=name)
        s = run_stage("set3", ov, quiet=True)
        assert s.ran == s.tasks == 8
        frames[name] = metric_columns(store.read_metrics(tmp_path / name, "set3"))
    pd.testing.assert_frame_equal(frames["serial"], frames["local"])
    pd.testing.assert_frame_equal(frames["serial"], frames["dask"])


# --- what reruns --------------------------------------------------------------------------------------

def test_rerun_skips_all_sins_change_reruns_sins_only_overwrite_reruns_all(tmp_path):
    ov = small(tmp_path, "replications=2")
    first = run_stage("set1", ov, quiet=True)
    assert (first.tasks, first.ran, first.skipped) == (20, 20, 0)
    before = store.load_manifest(tmp_path / "results", "set1")["tasks"]
    again = run_stage("set1", ov, quiet=True)
    assert (again.ran, again.skipped) == (0, 20)
    changed = run_stage("set1", ov + ["sins.alpha=0.7"], quiet=True)
    assert (changed.ran, changed.skipped) == (4, 16)  # 2 sequences x 2 replications of SINS
    after = store.load_manifest(tmp_path / "results", "set1")["tasks"]
    rerun = {k for k in after if after[k]["config_hash"] != before[k]["config_hash"]}
    assert rerun == {k for k in after if after[k]["system"] == "sins"}
    # the random system's control interval is sins.control_interval; set1's SINS grid pins its own (4)
    ci = run_stage("set1", ov + ["sins.alpha=0.7", "sins.control_interval=5"], quiet=True)
    assert (ci.ran, ci.skipped) == (4, 16)
    assert {e["system"] for k, e in store.load_manifest(tmp_path / "results", "set1")["tasks"].items()
            if e["config_hash"] != after[k]["config_hash"]} == {"random"}
    everything = run_stage("set1", ov + ["sins.alpha=0.7", "sins.control_interval=5", "overwrite=true"], quiet=True)
    assert (everything.ran, everything.skipped) == (20, 0)


def test_a_changed_replication_count_keeps_what_it_can(tmp_path):
    run_stage("set3", small(tmp_path, "replications=2"), quiet=True)
    more = run_stage("set3", small(tmp_path, "replications=3"), quiet=True)
    assert (more.ran, more.skipped) == (8, 16)
    fewer = run_stage("set3", small(tmp_path, "replications=1"), quiet=True)
    assert (fewer.ran, fewer.skipped) == (0, 8)
    assert len(store.read_metrics(tmp_path / "results", "set3")) == 8 * 3


# --- independent readers -------------------------------------------------------------------------------

def test_duckdb_and_pandas_read_the_same_rows(tmp_path):
    duckdb = pytest.importorskip("duckdb")
    run_stage("set1", small(tmp_path, "replications=2"), quiet=True)
    root = tmp_path / "results" / "metrics"
    via_store = store.read_metrics(tmp_path / "results", "set1")
    via_pandas = pd.read_parquet(root)  # pyarrow's hive-partitioned dataset reader
    con = duckdb.connect()
    via_duckdb = con.execute(f"SELECT * FROM read_parquet('{root.as_posix()}/**/*.parquet', "
                             f"hive_partitioning=true)").df()
    assert len(via_duckdb) == len(via_pandas) == len(via_store) == 20 * 3
    cols = [c for c in via_store.columns if c not in ("experiment", "system")]

    def norm(df):
        out = df.copy()
        for c in ("experiment", "system"):
            out[c] = out[c].astype(str)
        return out[["experiment", "system", *cols]].sort_values(KEYS).reset_index(drop=True)

    a, b, c = norm(via_store), norm(via_pandas), norm(via_duckdb)
    pd.testing.assert_frame_equal(a, b, check_dtype=False)
    pd.testing.assert_frame_equal(a, c, check_dtype=False)
    assert set(a["experiment"]) == {"set1"}
    assert set(a["system"]) == {"static15", "static50", "staticH", "random", "sins"}
