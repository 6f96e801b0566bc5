"""The pipeline's phase timers (sins_cli/run/phases.py): a stage's phases are busy time that adds up
to no more than its wall time in one process, and timing changes no row and no task hash."""

import time

import pandas as pd

SMALL = ["experiment=single", "worlds=3", "replications=1", "executor=serial", "quiet=true"]


def _run(tmp_path, name):
    from pipelines.run import run
    from sins_cli.run.store import read_metrics

    where = [f"results_dir={tmp_path / name}", f"reports_dir={tmp_path / (name + '_rep')}"]
    outcome = run(SMALL + where, quiet=True)
    return outcome.summaries[0], read_metrics(str(tmp_path / name), "single")


def test_a_small_stage_reports_its_phases_within_its_wall_time_and_the_same_rows(tmp_path):
    summary, rows = _run(tmp_path, "a")
    ph = summary.phases
    assert ph and all(v >= 0 for v in ph.values()), ph
    assert {"kernel", "write", "worlds", "rows", "manifest"} <= set(ph), ph
    assert ph["kernel"] > 0 and ph["write"] > 0
    # one process, one task: the phases never overlap by more than the writer threads' clock reads
    assert sum(ph.values()) <= summary.wall_s + 0.05, (sum(ph.values()), summary.wall_s)
    # the kernel phase is the rows' own time_ms
    assert abs(ph["kernel"] - rows["time_ms"].sum() / 1e3) < 1e-6
    _, again = _run(tmp_path, "b")
    key = ["point", "sequence", "replication", "world_index"]
    a = rows.drop(columns="time_ms").sort_values(key).reset_index(drop=True)
    b = again.drop(columns="time_ms").sort_values(key).reset_index(drop=True)
    pd.testing.assert_frame_equal(a, b)


def test_timing_changes_no_task_hash():
    from sins_cli.config import compose_config
    from sins_cli.run.tasks import plan_tasks

    t = {t.task_id: t for t in plan_tasks(compose_config(["experiment=set1"]), ["experiment=set1"])}
    assert t["c15__static15__r000"].config_hash == "123aa99b56fd12e2"


def test_nested_phases_are_exclusive_and_collected_apart():
    from sins_cli.run import phases

    with phases.collecting() as sums:
        with phases.phase("outer"):
            time.sleep(0.02)
            with phases.phase("inner"):
                time.sleep(0.02)
            phases.part("measured", 0.01)
    got = sums.as_dict()
    assert set(got) == {"outer", "inner", "measured"}
    assert 0.0 <= got["outer"] < 0.02 + 0.015 and got["inner"] >= 0.02 and got["measured"] == 0.01
    assert got["outer"] + got["inner"] + got["measured"] >= 0.04
