"""Ctrl-C: ``sins run experiment=set1 ...`` given SIGINT (at its whole process group, as a terminal
sends it, or at the sins process alone, as ``kill -INT`` does) once a task is saved stops with exit
130 and one line, keeps the finished tasks, and resumes to the results of an uninterrupted run.
"""

from __future__ import annotations

import os
import random
import signal
import time

import pandas as pd
import pytest

from helpers import CRASH_GRID, TRIED, resume_set1, set1_metrics, start_sins_run, tasks_done
from sins_cli.run import store

MESSAGE = "interrupted: finished tasks are saved; run the same command again to resume"


def _interrupt(tmp_path, executor, group: bool, seed: int):
    """Ctrl-C a run (SIGINT to its whole process group, as a terminal does, or to the sins
    process alone, as kill -INT does) once its first task is saved; returns (exit code,
    stderr lines, tasks kept)."""
    rng = random.Random(seed)
    results = tmp_path / "results"
    proc = start_sins_run(CRASH_GRID + [f"executor={executor}"], results)
    t0 = time.perf_counter()
    while tasks_done(results) < 1 and proc.poll() is None and time.perf_counter() - t0 < 60:
        time.sleep(0.005)
    time.sleep(rng.uniform(0.0, 0.3))
    try:
        if group:
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGINT)
    except ProcessLookupError:  # it had ended already (a fast run): the skip below says so
        pass
    out, err = proc.communicate(timeout=120)
    if proc.returncode == 0:
        # the disposition of SIGINT this process passes to its children: SIG_IGN here would mean the run
        # never saw the signal (an ignored signal stays ignored across exec)
        pytest.skip(f"the run had finished before the signal (SIGINT here: {signal.getsignal(signal.SIGINT)!r}, "
                    f"{tasks_done(results)} tasks done)")
    assert "Traceback" not in out
    return proc.returncode, err.strip().splitlines(), tasks_done(results), results


def _resume_identical(results, reference, done):
    store.read_metrics(results, "set1")  # what was kept is whole
    summary = resume_set1(results)
    assert summary.skipped == done and summary.ran == 20 - done
    pd.testing.assert_frame_equal(set1_metrics(results), set1_metrics(reference))


@pytest.mark.parametrize("executor,group", [("serial", True), ("serial", False), ("local", False)])
def test_sigint_prints_one_line_and_keeps_finished_tasks(tmp_path, reference, executor, group):
    code, lines, done, results = _interrupt(tmp_path, executor, group, seed=7)
    assert code == 130 and lines == [MESSAGE], lines
    _resume_identical(results, reference, done)
    TRIED.log.append(f"SIGINT to the {'process group' if group else 'sins process'}, {executor}: exit 130, "
                     f"one line, {done} of 20 tasks kept, resumed -> identical")


def test_ctrl_c_with_local_workers_keeps_finished_tasks(tmp_path, reference):
    """Ctrl-C at a terminal also reaches the pool's worker processes. The run stops with exit
    130 and the message, the finished tasks are kept and resume identically. (The workers may
    print their own interruption, before or, when they are slow to stop, after the message.)"""
    code, lines, done, results = _interrupt(tmp_path, "local", True, seed=8)
    assert code == 130 and MESSAGE in lines, lines[-5:]
    _resume_identical(results, reference, done)
    TRIED.log.append(f"SIGINT to the process group, local: exit 130, {done} of 20 tasks kept, resumed -> "
                     f"identical; {len(lines) - 1} lines from the workers besides the message")


def test_ctrl_c_with_local_workers_prints_one_line(tmp_path):
    code, lines, _done, _results = _interrupt(tmp_path, "local", True, seed=9)
    assert code == 130 and lines == [MESSAGE], lines


HALF_SENT = '''
import multiprocessing as mp, struct, sys, time
from concurrent.futures import ProcessPoolExecutor

from sins_cli.run import executors


def half_sent():
    """In a pool worker: begin sending a result (a 1 MiB message's header and 1,000 of its bytes, under the
    queue's write lock, as a real send does) and be stopped before the rest."""
    frame = sys._getframe()
    while "result_queue" not in frame.f_locals:
        frame = frame.f_back
    queue = frame.f_locals["result_queue"]
    queue._wlock.acquire()
    queue._writer._send(struct.pack("!i", 1 << 20) + b"x" * 1000)
    time.sleep(600)


def reading(thread) -> bool:
    frame = sys._current_frames().get(thread.ident)
    while frame is not None:
        if frame.f_code.co_name in ("_recv", "_recv_bytes"):
            return True
        frame = frame.f_back
    return False


if __name__ == "__main__":
    pool = ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("spawn"))
    pool.submit(half_sent)
    t0 = time.monotonic()
    while not reading(pool._executor_manager_thread):
        assert time.monotonic() - t0 < 60, "the pool never read the half-sent result"
        time.sleep(0.05)
    t1 = time.monotonic()
    executors._close(pool, stop=True)  # as an interrupted run stops its workers
    print(f"closed in {time.monotonic() - t1:.1f} s", flush=True)
'''


def test_a_stop_does_not_wait_on_a_half_sent_result(tmp_path):
    """A worker stopped while it sends a result leaves half a message in the pool's result pipe, with the
    pool's thread inside it (the hang of an interrupted run seen under load). Stopping the pool returns at
    once, and so does the interpreter's exit (which joins that thread)."""
    import subprocess
    import sys

    script = tmp_path / "half_sent.py"
    script.write_text(HALF_SENT)
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and res.stdout.startswith("closed in "), res.stderr[-2000:]
    assert float(res.stdout.split()[2]) < 15 and time.perf_counter() - t0 < 90
