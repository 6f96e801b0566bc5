"""One run per results directory: a second run stops at once with one line naming the first."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from typer.testing import CliRunner

from sins_cli.cli import app
from sins_cli.run.lock import results_lock
from sins_cli.run.store import StoreError

from helpers import LINE, SINS, quick

QUICK = quick("static15", max_steps=200)

HOLD = """
import sys, time
from sins_cli.run.lock import results_lock
with results_lock(sys.argv[1]):
    print("locked", flush=True)
    time.sleep(float(sys.argv[2]))
"""


def _hold(results, seconds=60):
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(results), str(seconds)], stdout=subprocess.PIPE,
                            text=True)
    assert proc.stdout.readline().strip() == "locked"
    return proc


def test_a_second_run_on_a_locked_results_dir_is_one_line_naming_the_pid(tmp_path):
    results = tmp_path / "results"
    holder = _hold(results)
    try:
        before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
        res = CliRunner().invoke(app, ["run", *QUICK, f"results_dir={results}"])
        assert res.exit_code == 2
        line = res.output.strip().splitlines()[-1]
        assert LINE.match(line) and "results_dir" in line and f"pid {holder.pid}" in line
        assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before  # nothing written
        res = CliRunner().invoke(app, ["report", "--experiment", "single", f"results_dir={results}",
                                       f"reports_dir={tmp_path / 'reports'}"])
        assert res.exit_code == 2 and LINE.match(res.output.strip().splitlines()[-1])
    finally:
        holder.kill()
        holder.wait()


def test_the_lock_of_a_killed_run_does_not_block_the_next(tmp_path):
    results = tmp_path / "results"
    holder = _hold(results)
    os.kill(holder.pid, signal.SIGKILL)
    holder.wait()
    assert (results / ".lock").exists()  # the file stays, the lock does not
    res = CliRunner().invoke(app, ["run", *QUICK, f"results_dir={results}"])
    assert res.exit_code == 0, res.output
    assert (results / "metrics" / "experiment=single" / "_manifest.json").is_file()


def test_the_lock_is_released_and_can_wait(tmp_path):
    with results_lock(tmp_path):
        with pytest.raises(StoreError, match="in use by another run"):
            with results_lock(tmp_path):  # a second descriptor: flock locks are per open file
                pass
    with results_lock(tmp_path):
        pass
    holder = _hold(tmp_path, seconds=1.5)
    t0 = time.perf_counter()
    with results_lock(tmp_path, wait=True):
        waited = time.perf_counter() - t0
    holder.wait()
    assert waited > 0.5


@pytest.mark.slow
def test_two_concurrent_runs_one_runs_the_other_stops_at_once(tmp_path):
    """Two `sins run` on one results dir started together: one exits 2 with one line naming
    the other's pid, the other finishes alone, and its results are whole."""
    results = tmp_path / "results"
    args = [str(SINS), "run", "experiment=single", "system=sins", "worlds=400", "replications=2",
            "executor=serial", "quiet=true", f"results_dir={results}"]
    procs = [subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=600) for p in procs]
    codes = sorted(p.returncode for p in procs)
    if codes == [0, 0]:
        pytest.skip("one run finished before the other reached the lock")
    assert codes == [0, 2]
    loser = next(i for i, p in enumerate(procs) if p.returncode == 2)
    winner = procs[1 - loser]
    errors = [ln for ln in outs[loser][1].splitlines() if ln.strip()]
    assert len(errors) == 1 and LINE.match(errors[0]) and f"pid {winner.pid}" in errors[0]
    from sins_cli.run.store import read_metrics

    assert len(read_metrics(results, "single")) == 800


def test_a_lock_file_removed_while_its_run_goes_on_lets_no_second_run_in(tmp_path):
    # a run holds the lock; its file is removed by hand (the file's own lock goes with it): the
    # directory's lock still stops a second run, and a run after the holder has ended gets in
    results = tmp_path / "results"
    holder = _hold(results)
    try:
        (results / ".lock").unlink()
        with pytest.raises(StoreError, match="in use by another run"):
            with results_lock(results):
                pass
    finally:
        holder.kill()
        holder.wait()
    with results_lock(results):
        pass
