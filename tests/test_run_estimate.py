"""A look before a run: its size and time on the first line of a run that goes ahead, and a run whose
results would not fit the disk is refused with one line (unless force=true), before anything is created."""

from __future__ import annotations

import collections

from typer.testing import CliRunner

import sins_cli.run.plan as plan
from sins_cli.cli import app
from sins_cli.config import compose_config

from helpers import LINE

HUGE = ["experiment=single", "system=static15", "worlds=1000000", "replications=20"]


def _small_disk(monkeypatch, free: int):
    usage = collections.namedtuple("usage", "total used free")
    monkeypatch.setattr(plan.shutil, "disk_usage", lambda _p: usage(10 * free, 9 * free, free))


def test_a_run_that_would_not_fit_is_one_line_and_creates_nothing(tmp_path, monkeypatch):
    _small_disk(monkeypatch, 100_000_000)  # 100 MB free; the run needs about 1.3 GB
    res = CliRunner().invoke(app, ["run", *HUGE, f"results_dir={tmp_path / 'r'}", f"reports_dir={tmp_path / 'p'}"])
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and LINE.match(lines[0])
    assert lines[0].startswith("error: results_dir: the run would write about 1.3 GB")
    assert "(20 tasks, 20,000,000 worlds)" in lines[0] and "force=true" in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_force_runs_anyway(no_run, monkeypatch):
    _small_disk(monkeypatch, 100_000_000)
    res = CliRunner().invoke(app, ["run", *HUGE, "force=true", f"results_dir={no_run / 'r'}"])
    assert isinstance(res.exception, Exception) and type(res.exception).__name__ == "Ran"  # it went on to run


def test_the_estimate_counts_only_the_tasks_still_to_run(tmp_path):
    grid = ["experiment=set1", "worlds=4", "replications=1", "executor=serial", "quiet=true",
            f"results_dir={tmp_path / 'r'}", f"reports_dir={tmp_path / 'p'}"]
    cfg, plans = plan.plan_run(grid)
    before = plan.estimate(cfg, plans)
    tasks = [t for p in plans for t in p[2]]
    assert before.tasks == len(tasks) and before.worlds == sum(t.n_worlds for t in tasks) == 4 * len(tasks)
    assert CliRunner().invoke(app, ["run", *grid]).exit_code == 0
    after = plan.estimate(cfg, plans)
    assert (after.tasks, after.worlds, after.bytes) == (0, 0, 0)
    cfg_over = compose_config(grid + ["overwrite=true"])
    assert plan.estimate(cfg_over, plans).tasks == before.tasks
