"""SIGTERM and SIGHUP stop a run the way Ctrl-C does: one line, exit 128 + the signal's number,
every worker process gone, finished tasks kept, and the resume identical to a clean run."""

from __future__ import annotations

import os
import signal
import subprocess
import time

import pandas as pd
import pytest

from helpers import CRASH_GRID, SINS

GRID = CRASH_GRID  # the reference fixture runs the same grid
MESSAGE = "interrupted: finished tasks are saved; run the same command again to resume"
SORT = ["system", "point", "sequence", "replication", "world_index"]


def _metrics(results) -> pd.DataFrame:
    from sins_cli.run.store import read_metrics

    df = read_metrics(results, "set1").drop(columns=["time_ms"])
    return df.sort_values(SORT).reset_index(drop=True)


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def _finished(results) -> int:
    import json

    try:
        return len(json.loads((results / "metrics" / "experiment=set1" / "_manifest.json").read_text())["tasks"])
    except (OSError, ValueError, KeyError):
        return 0


@pytest.fixture(scope="module")
def clean(reference):
    """The uninterrupted run's rows (the crash grid, ``reference``: the same overrides as GRID)."""
    return _metrics(reference)


@pytest.mark.parametrize("sig", [signal.SIGTERM, pytest.param(signal.SIGHUP, marks=pytest.mark.slow)],
                         ids=["SIGTERM", "SIGHUP"])
def test_stop_signal_is_one_line_no_orphans_and_resumes(tmp_path, clean, sig):
    results, reports = tmp_path / "results", tmp_path / "reports"
    args = [str(SINS), "run", *GRID, "executor=local", "executor.workers=2", f"results_dir={results}",
            f"reports_dir={reports}"]
    # its own session: the signal goes to the `sins` process alone, as `kill <pid>` sends it
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.time() + 300
    while _finished(results) < 2:
        assert proc.poll() is None, proc.communicate()
        assert time.time() < deadline
        time.sleep(0.05)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)
    if proc.returncode == 0:
        pytest.skip("the run finished before the signal arrived")
    assert proc.returncode == 128 + sig
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines[-1] == MESSAGE and "Traceback" not in err
    deadline = time.time() + 10
    while _group_alive(proc.pid):  # the pool's workers and the resource tracker end with the run
        assert time.time() < deadline, "worker processes outlived the run"
        time.sleep(0.1)
    done = _finished(results)
    assert done >= 2
    subprocess.run(args, check=True, capture_output=True, timeout=600)
    pd.testing.assert_frame_equal(_metrics(results), clean)
