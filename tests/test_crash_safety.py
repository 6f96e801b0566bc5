"""Crash safety: ``sins run experiment=set1 ...`` killed with SIGKILL at seeded random moments and
resumed gives the results of an uninterrupted run in every metric column, and a reader polling
the results never sees a partial Parquet file. Finished files are flushed to disk before and after
their rename, temporaries of killed writers are removed, a manifest entry whose file is gone is
recomputed, and a damaged manifest is one line. Each kill trial is summarised in pytest's terminal
summary. (Ctrl-C is in test_interrupts.py, so the two slow halves run on both workers.)
"""

from __future__ import annotations

import json
import os
import random
import re
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from helpers import (CRASH_GRID, TRIED, assert_one_line_error, invoke, quick, resume_set1, run_config,
                     set1_metrics, start_sins_run, tasks_done)
from sins_cli.model.library import load_library
from sins_cli.run import store


def _libraries(results) -> dict:
    root = Path(results) / "cases" / "experiment=set1"
    return {p.name: load_library(p) for p in sorted(root.glob("*.parquet"))}


class Poller(threading.Thread):
    """Lists every visible *.parquet file (names not starting with '.') and reads it with
    pyarrow, over and over, while a run goes on; records every failure."""

    def __init__(self, root: Path):
        super().__init__(daemon=True)
        self.root, self.stop, self.reads, self.failures = root, threading.Event(), 0, []

    def run(self):
        while not self.stop.is_set():
            for f in list(self.root.rglob("*.parquet")) if self.root.exists() else []:
                if f.name.startswith(".") or any(part.startswith(".") for part in f.relative_to(self.root).parts):
                    continue
                try:
                    pq.read_table(f)
                    self.reads += 1
                except FileNotFoundError:
                    pass  # listed, then the directory changed: not a partial file
                except Exception as exc:  # noqa: BLE001 - any failure to read is what we look for
                    self.failures.append(f"{f.name}: {type(exc).__name__}: {exc}")
            man = self.root / "metrics" / "experiment=set1" / store.MANIFEST
            if man.exists():
                try:
                    json.loads(man.read_text())
                except FileNotFoundError:
                    pass
                except Exception as exc:  # noqa: BLE001
                    self.failures.append(f"manifest: {exc}")
            time.sleep(0.002)


def _kill_at(proc, results, rng, phase):
    """SIGKILL the whole process group: at a random moment of the stage, or of the whole run."""
    t0 = time.perf_counter()
    if phase == "stage":  # once the first task of this launch is saved (kernels are loaded by then)
        before = tasks_done(results)
        while tasks_done(results) <= before and proc.poll() is None and time.perf_counter() - t0 < 60:
            time.sleep(0.005)
        delay = rng.uniform(0.0, 0.6)
    else:
        delay = rng.uniform(0.2, 3.0)
    time.sleep(delay)
    finished_before = proc.poll() is not None
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.communicate(timeout=60)
    return round(time.perf_counter() - t0, 2), finished_before


@pytest.mark.parametrize("executor,twice", [("serial", False), ("local", True)])
def test_sigkill_at_random_moments_then_resume(tmp_path, reference, executor, twice):
    """One trial per executor (more in the slow test): serial killed once and resumed by the same command
    end to end; local killed twice (once a task is saved, then at any moment of the relaunch) and resumed
    by the stage."""
    want = set1_metrics(reference)
    want_libs = _libraries(reference)
    for trial in [1 if twice else 0]:
        rng = random.Random(1993 + 17 * trial + (0 if executor == "serial" else 1000))
        results = tmp_path / f"t{trial}" / "results"
        poller = Poller(results)
        poller.start()
        kills = []
        for phase in (["stage", "any"] if trial % 2 else ["stage"]):  # odd trials are killed twice
            proc = start_sins_run(CRASH_GRID + [f"executor={executor}"], results)
            at, ended = _kill_at(proc, results, rng, phase)
            kills.append(f"{phase}+{at}s: {tasks_done(results)} tasks done" + (" (had ended)" if ended else ""))
        done_at_kill = tasks_done(results)
        # every file a reader can see is whole, and the manifest lists only such files
        store.read_metrics(results, "set1") if done_at_kill else None
        if trial == 0:  # the same command again, end to end (stage and report)
            proc = start_sins_run(CRASH_GRID + [f"executor={executor}", "quiet=false"], results)
            out, err = proc.communicate(timeout=300)
            assert proc.returncode == 0, err
            m = re.search(r"20 tasks \((\d+) run, (\d+) already done\)", err)
            assert m and int(m.group(2)) == done_at_kill, err
        else:  # the stage the command runs, in this process (faster)
            summary = resume_set1(results)
            assert summary.skipped == done_at_kill and summary.ran == 20 - done_at_kill
        poller.stop.set()
        poller.join()
        assert poller.failures == [], poller.failures
        got = set1_metrics(results)
        pd.testing.assert_frame_equal(got, want)
        libs = _libraries(results)
        assert libs.keys() == want_libs.keys()
        for k in libs:
            assert np.array_equal(libs[k].cases, want_libs[k].cases) and np.array_equal(libs[k].used, want_libs[k].used)
        TRIED.log.append(f"SIGKILL {executor} trial {trial}: {'; '.join(kills)}; resumed -> identical "
                         f"({len(got)} rows, {poller.reads} reads by the poller, 0 failures)")


@pytest.mark.slow
@pytest.mark.parametrize("executor", ["serial", "local"])
def test_sigkill_many_trials(tmp_path, reference, executor):
    """More seeded kill trials (slow)."""
    want = set1_metrics(reference)
    for trial in range(10):
        rng = random.Random(4242 + trial)
        results = tmp_path / f"t{trial}" / "results"
        poller = Poller(results)
        poller.start()
        for phase in ("any", "stage", "stage")[: 1 + trial % 3]:
            proc = start_sins_run(CRASH_GRID + [f"executor={executor}"], results)
            _kill_at(proc, results, rng, phase)
        done = tasks_done(results)
        summary = resume_set1(results)
        poller.stop.set()
        poller.join()
        assert poller.failures == [] and summary.skipped == done
        pd.testing.assert_frame_equal(set1_metrics(results), want)
        TRIED.log.append(f"SIGKILL {executor} slow trial {trial}: {done} tasks kept -> identical")


def test_finished_files_are_flushed_to_disk_before_and_after_the_rename(tmp_path, monkeypatch):
    """Durability against a machine crash: the temporary file is fsynced before it is renamed
    into place, and its directory after."""
    events = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        events.append(("fsync", os.readlink(f"/proc/self/fd/{fd}") if os.path.exists("/proc/self/fd") else fd))
        real_fsync(fd)

    def replace(src, dst):
        events.append(("replace", str(src), str(dst)))
        real_replace(src, dst)

    monkeypatch.setattr(store.os, "fsync", fsync)
    monkeypatch.setattr(store.os, "replace", replace)
    target = tmp_path / "sub" / "data.json"
    store.write_json({"a": 1}, target)
    assert json.loads(target.read_text()) == {"a": 1}
    kinds = [e[0] for e in events]
    assert kinds == ["fsync", "replace", "fsync"]
    if os.path.exists("/proc/self/fd"):
        assert events[0][1] == events[1][1]           # the temporary file itself
        assert events[2][1] == str(target.parent)    # then its directory


def test_stale_temporaries_of_killed_writers_are_removed(tmp_path):
    root = store.experiment_dir(tmp_path, "set1") / "system=sins"
    root.mkdir(parents=True)
    dead = root / ".x.parquet.999999999.tmp"
    alive = root / f".y.parquet.{os.getpid()}.tmp"
    dead.write_text("partial")
    alive.write_text("partial")
    store.load_manifest(tmp_path, "set1")
    assert not dead.exists() and alive.exists()


def test_manifest_entry_whose_file_is_gone_is_recomputed(cfg):
    cfg.replications = 3
    assert run_config(cfg).ran == 3
    victim = next((store.experiment_dir(cfg.results_dir, "single") / "system=sins").glob("*.parquet"))
    victim.unlink()
    assert len(store.read_metrics(cfg.results_dir, "single")) == 4  # a reader leaves it out, with one line
    s = run_config(cfg)
    assert (s.ran, s.skipped) == (1, 2) and len(store.read_metrics(cfg.results_dir, "single")) == 6


def test_damaged_manifest_is_one_line(cfg):
    run_config(cfg)
    man = store.experiment_dir(cfg.results_dir, "single") / store.MANIFEST
    for text in ("{", "[1, 2]", '{"tasks": 3}'):
        man.write_text(text)
        assert_one_line_error(invoke("run", *quick(None, replications=None, max_steps=None, quiet=False),
                                     f"results_dir={cfg.results_dir}"), "manifest")
