"""A replay of a recorded run's world is that world as the run played it: the task's settings, seeds and
the case library its earlier worlds built, and the very row the run stored."""

from __future__ import annotations

import pytest

from helpers import assert_one_line_error, invoke


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """Set 1 on 20 worlds a sequence, one replication, recorded under a results directory of its own."""
    from sins_cli.run.stages import run_stage

    root = tmp_path_factory.mktemp("set1")
    overrides = ["worlds=20", "replications=1", "quiet=true", "executor=serial", f"results_dir={root / 'results'}",
                 f"reports_dir={root / 'reports'}"]
    run_stage("set1", overrides, quiet=True)
    return overrides, root / "results"


def test_replayed_worlds_are_the_recorded_rows(recorded):
    from sins_cli.inspection.worlds import recorded_task, replay_run, run_lines
    from sins_cli.run.store import read_metrics

    overrides, results = recorded
    task = recorded_task(overrides, "set1", "c50", "sins", 0)
    assert task.point == "sins-mc10-ms10-ci4" and task.n_worlds == 20
    stored = read_metrics(results, "set1")
    created_somewhere = False
    for index in (0, 1, 7, 19):
        r = replay_run(task, index, results)
        assert r.recorded is not None and r.differ == [], (index, r.differ)
        want = stored[(stored["point"] == task.point) & (stored["sequence"] == "c50")
                      & (stored["world_index"] == index)].iloc[0]
        for col, value in r.row.items():
            if col != "time_ms":
                assert value == want[col] or (value != value and want[col] != want[col]), (index, col)
        assert r.trace.shape[0] == int(r.row["steps"]) + 1 and "identical to the recorded row" in run_lines(r)[0]
        for case, step in r.created:
            assert 0 <= case < int(r.row["n_cases"]) and r.trace[step, 6] == case
        created_somewhere |= bool(r.created)
    assert int(r.row["n_cases"]) == 10  # world 19 plays with the full library the run had built
    assert created_somewhere
    # a system without cases, on the other sequence, replays its row too
    r = replay_run(recorded_task(overrides, "set1", "c15", "static50", 0), 12, results)
    assert r.differ == [] and r.created == []


def test_the_commands_say_whether_the_row_is_the_recorded_one(recorded, tmp_path):
    overrides, results = recorded
    out = tmp_path / "run.gif"
    res = invoke("world", "replay", "--experiment", "set1", "--sequence", "c50", "--index", "19", "--out", out,
                 "--frames", "3", *overrides)
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert lines[1].startswith("sins-mc10-ms10-ci4 (set1 c50 replication 0, world 19")
    assert lines[1].endswith("identical to the recorded row") and "wrote" in lines[-1] and out.is_file()
    # other settings than the run's: one line naming the setting
    line = assert_one_line_error(invoke("world", "show", "--experiment", "set1", "--system", "sins", "--index", "3",
                                        *[o for o in overrides if o != "worlds=20"], "worlds=30"))
    assert "worlds: recorded 20, here 30" in line
    assert_one_line_error(invoke("world", "show", "--experiment", "set1", "--system", "sins", "--index", "20",
                                 *overrides), "--index")
    # a seed names no run, and a results directory without the experiment holds none: the system runs alone
    res = invoke("world", "show", "--seed", "5", "--system", "sins", *overrides)
    assert res.exit_code == 0 and "a seed: its own noise stream and an empty case library" in res.stdout
    res = invoke("world", "show", "--experiment", "set1", "--system", "sins", "--index", "3", "max_steps=50",
                 f"results_dir={tmp_path / 'none'}")
    assert res.exit_code == 0 and "no recorded run of set1 under results_dir" in res.stdout, res.output


def test_a_single_runs_system_is_the_system_option(tmp_path):
    from sins_cli.inspection.worlds import show_world
    from sins_cli.run.stages import run_stage

    overrides = ["system=static50", "worlds=5", "max_steps=300", "executor=serial", f"results_dir={tmp_path}"]
    run_stage("single", overrides, quiet=True)
    lines = show_world(overrides[1:], "single", None, 0, 3, system="static50")  # no system= override: --system's
    assert lines[1].startswith("static50 (single main replication 0, world 3") and lines[1].endswith(
        "identical to the recorded row")


def test_a_replay_takes_the_runs_settings_from_its_manifest(recorded, tmp_path):
    """Only results_dir given: worlds=20 and replications=1 come from the manifest, and the row is the run's."""
    overrides, results = recorded
    where = [f"results_dir={results}"]
    res = invoke("world", "show", "--experiment", "set1", "--sequence", "c50", "--system", "sins", "--index", "19",
                 *where)
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert lines[1] == "the run's settings from its manifest: replications=1 worlds=20"
    assert lines[2].startswith("sins-mc10-ms10-ci4 (set1 c50 replication 0, world 19")
    assert lines[2].endswith("identical to the recorded row")
    out = tmp_path / "run.gif"
    res = invoke("world", "replay", "--experiment", "set1", "--sequence", "c15", "--system", "static50",
                 "--index", "12", "--out", out, "--frames", "3", *where)
    assert res.exit_code == 0 and res.stdout.splitlines()[1].endswith("replications=1 worlds=20"), res.output
    assert "identical to the recorded row" in res.stdout and out.is_file()
    # a setting the user changes is theirs: a run it would not be, in one line naming it
    line = assert_one_line_error(invoke("world", "show", "--experiment", "set1", "--system", "sins", "--index", "3",
                                        "max_steps=300", *where))
    assert "max_steps: recorded" in line and "here 300" in line
