"""Reliability (issue 7): a typo costs one clear line, a crash costs nothing.

- world files and case libraries are checked on load (malformed, truncated, wrong format
  version, NaN / infinite values, obstacles outside the world, start or goal inside an
  obstacle, wrong shapes and types), never with pickle, and a bad one fails a run before
  any task runs;
- impossible requests: a clutter the generator cannot reach is run, warned about and
  recorded (``achieved_clutter``); an unsolvable world ends at max_steps, unsolved;
- crash safety: ``sins run experiment=set1 ...`` killed with SIGKILL at seeded random
  moments and resumed gives the results of an uninterrupted run in every metric column,
  and a reader polling the results never sees a partial Parquet file; Ctrl-C (SIGINT)
  prints one line and keeps the finished tasks;
- hypothesis throws random overrides, garbage arguments and corrupted world and case
  files at the CLI: every failure is one line ``error: ...``, exit 2, no traceback. The
  number of inputs tried, by kind, is printed in pytest's terminal summary.
"""

from __future__ import annotations

import json
import math
import os
import pickle
import random
import re
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from sins_cli.run import store
from sins_cli.model.library import CaseFileError, library_table, load_library, new_library, save_library
from sins_cli.cli import app
from sins_cli.config import ConfigError, compose_config
from sins_cli.model.world import World, WorldFileError, load_world, save_world, world_from_dict

LINE = re.compile(r"^error: \S.*?: .+$")
SINS = Path(sys.executable).parent / "sins"


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def assert_one_line_error(result, contains: str | None = None) -> str:
    assert result.exit_code == 2, (result.exit_code, result.output[-2000:], result.exception)
    assert "Traceback" not in result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and LINE.match(lines[0]), lines
    if contains is not None:
        assert contains in lines[0], lines[0]
    return lines[0]


# --- world files ----------------------------------------------------------------------------------

def good_world() -> dict:
    return {"format": "sins-world", "version": 1, "width": 50.0, "height": 50.0, "start": [5.0, 5.0],
            "goal": [45.0, 45.0], "obstacles": [[25.0, 25.0, 5.0], [10.0, 30.0, 3.0], [49.0, 1.0, 4.0]],
            "clutter": 0.15, "achieved_clutter": 0.149, "seed": "s"}


def _with(**changes) -> dict:
    d = good_world()
    for k, v in changes.items():
        if v is _DROP:
            del d[k]
        else:
            d[k] = v
    return d


_DROP = object()
BAD_WORLDS = {
    "not an object": [1, 2],
    "wrong format": _with(format="sins-map"),
    "no format": _with(format=_DROP),
    "version 2": _with(version=2),
    "version true": _with(version=True),
    "version text": _with(version="1"),
    "unknown key": _with(obstacle=[]),
    "missing obstacles": _with(obstacles=_DROP),
    "width text": _with(width="50"),
    "width zero": _with(width=0),
    "width negative": _with(width=-5.0),
    "width huge int": _with(width=10 ** 400),
    "height bool": _with(height=True),
    "start 3 values": _with(start=[1.0, 2.0, 3.0]),
    "start scalar": _with(start=5.0),
    "start null": _with(start=None),
    "goal text": _with(goal=["a", "b"]),
    "start outside": _with(start=[-1.0, 5.0]),
    "goal outside": _with(goal=[45.0, 51.0]),
    "start == goal": _with(goal=[5.0, 5.0]),
    "start inside obstacle": _with(start=[25.0, 27.0]),
    "goal inside obstacle": _with(goal=[11.0, 31.0]),
    "obstacles dict": _with(obstacles={"x": 1}),
    "obstacle 2 values": _with(obstacles=[[1.0, 2.0]]),
    "obstacle text": _with(obstacles=[[1.0, 2.0, "r"]]),
    "obstacle radius 0": _with(obstacles=[[20.0, 20.0, 0.0]]),
    "obstacle radius negative": _with(obstacles=[[20.0, 20.0, -1.0]]),
    "obstacle outside": _with(obstacles=[[60.0, 20.0, 2.0]]),
    "clutter negative": _with(clutter=-0.5),
    "clutter text": _with(clutter="high"),
    "seed list": _with(seed=[1]),
}
BAD_WORLD_TEXTS = {
    "empty file": "",
    "truncated": json.dumps(good_world())[:57],
    "not json": "width: 50\n",
    "NaN width": json.dumps(good_world()).replace('"width": 50.0', '"width": NaN'),
    "Infinity obstacle": json.dumps(good_world()).replace("[25.0, 25.0, 5.0]", "[25.0, 25.0, Infinity]"),
    "-Infinity start": json.dumps(good_world()).replace("[5.0, 5.0]", "[-Infinity, 5.0]"),
    "1e400": json.dumps(good_world()).replace('"height": 50.0', '"height": 1e400'),
    "deeply nested": "[" * 100000 + "]" * 100000,
}


@pytest.mark.parametrize("name", list(BAD_WORLDS))
def test_bad_world_dict_is_rejected(name):
    with pytest.raises(WorldFileError):
        world_from_dict(BAD_WORLDS[name])


@pytest.mark.parametrize("name", list(BAD_WORLD_TEXTS))
def test_bad_world_text_is_rejected(tmp_path, name):
    p = tmp_path / "w.json"
    p.write_text(BAD_WORLD_TEXTS[name])
    with pytest.raises(WorldFileError, match="w.json"):
        load_world(p)


def test_bad_world_bytes_and_paths(tmp_path):
    p = tmp_path / "w.json"
    p.write_bytes(b"\xff\xfe{")
    with pytest.raises(WorldFileError, match="UTF-8"):
        load_world(p)
    with pytest.raises(WorldFileError, match="cannot read"):
        load_world(tmp_path / "missing.json")
    with pytest.raises(WorldFileError, match="cannot read"):
        load_world(tmp_path)


def test_good_and_generated_worlds_roundtrip(tmp_path):
    from sins_cli.model.seeding import world_seed_sequence
    from sins_cli.model.simulate import world_settings

    w = world_from_dict(good_world())
    assert w.obs_x.shape == (3,) and w.clutter == 0.15
    settings = {"world": dict(compose_config([]).world)}
    for seed in range(20):
        world = __import__("sins_cli.model.world", fromlist=["generate_world"]).generate_world(
            world_seed_sequence(seed), world_settings(settings, 0.5))
        save_world(world, tmp_path / "g.json")
        back = load_world(tmp_path / "g.json")
        assert np.array_equal(back.obs_r, world.obs_r) and np.array_equal(back.start, world.start)


@pytest.mark.parametrize("name", ["version 2", "start inside obstacle", "obstacle outside", "width text"])
def test_bad_world_file_is_one_line_in_the_cli(tmp_path, name):
    p = tmp_path / "w.json"
    p.write_text(json.dumps(BAD_WORLDS[name]))
    assert_one_line_error(invoke("world", "show", "--file", p), "--file: world file")
    results = tmp_path / "results"
    r = invoke("run", "experiment=single", "system=sins", f"world.file={p}", "worlds=2", "executor=serial",
               f"results_dir={results}")
    assert_one_line_error(r, "world.file: world file")
    assert not results.exists()


def test_bad_inputs_fail_before_any_task_runs(tmp_path, monkeypatch):
    """world.file and sins.initial_cases are checked in the parent, during planning; the
    worker (sins_cli.run.tasks.run_task) is never reached."""
    import sins_cli.run.executors as ex
    import sins_cli.run.tasks as tasks

    def never(*a, **k):
        raise AssertionError("a task ran")

    monkeypatch.setattr(tasks, "run_task", never)
    monkeypatch.setattr(ex, "run_task", never)
    bad_world = tmp_path / "w.json"
    bad_world.write_text(json.dumps(BAD_WORLDS["goal inside obstacle"]))
    bad_cases = tmp_path / "c.parquet"
    bad_cases.write_bytes(b"PAR1 not really")
    results = tmp_path / "results"
    for extra in ([f"world.file={bad_world}"], [f"sins.initial_cases={bad_cases}"],
                  [f"world.file={tmp_path / 'missing.json'}"]):
        for exp in (["experiment=single", "system=sins"], ["experiment=set3", "replications=1"]):
            r = invoke("run", *exp, "worlds=2", "executor=serial", f"results_dir={results}",
                       f"reports_dir={tmp_path / 'reports'}", *extra)
            assert_one_line_error(r)
            assert not results.exists() and not (tmp_path / "reports").exists()


def test_world_file_brings_its_size(tmp_path):
    d = _with(width=80.0, height=60.0, goal=[75.0, 55.0])
    p = tmp_path / "w.json"
    p.write_text(json.dumps(d))
    cfg = compose_config(["experiment=single", f"world.file={p}"])
    assert (cfg.world.width, cfg.world.height) == (80.0, 60.0)
    with pytest.raises(ConfigError, match="world.width"):
        compose_config(["experiment=single", f"world.file={p}", "world.width=50"])


def test_changing_a_world_file_changes_the_task_hash(tmp_path):
    from sins_cli.run.tasks import plan_tasks

    p = tmp_path / "w.json"
    p.write_text(json.dumps(good_world()))
    ov = ["experiment=single", f"world.file={p}", "worlds=2"]
    h1 = plan_tasks(compose_config(ov), ov)[0].config_hash
    p.write_text(json.dumps(_with(goal=[44.0, 45.0])))
    h2 = plan_tasks(compose_config(ov), ov)[0].config_hash
    assert h1 != h2


# --- case libraries ---------------------------------------------------------------------------------

def good_library(n_cases=3, max_cases=5, max_size=4, seed=0):
    rng = np.random.default_rng(seed)
    lib = new_library(max_cases, max_size)
    for n in range(n_cases):
        length = int(rng.integers(1, max_size + 1))
        lib.cases[n, :length] = rng.uniform(0, 1, (length, 8))
        lib.lengths[n] = length
        lib.stats[n] = rng.uniform(0, 1, 4)
        lib.used[n] = rng.integers(0, 9, 2)
    lib.meta[0] = n_cases
    return lib


def _table_with(fn):
    t = library_table(good_library())
    return fn(t)


def _set_col(t, name, values, type_=None):
    arr = pa.array(values, type=type_) if type_ is not None else pa.array(values)
    return t.set_column(t.column_names.index(name), name, arr).replace_schema_metadata(t.schema.metadata)


def _meta(t, **kv):
    md = dict(t.schema.metadata)
    for k, v in kv.items():
        if v is None:
            md.pop(k.encode(), None)
        else:
            md[k.encode()] = v if isinstance(v, bytes) else str(v).encode()
    return t.replace_schema_metadata(md)


def _n(t):
    return t.num_rows


BAD_TABLES = {
    "no metadata": lambda t: t.replace_schema_metadata({}),
    "wrong format": lambda t: _meta(t, format="sins-world"),
    "version 2": lambda t: _meta(t, version="2"),
    "no max_cases": lambda t: _meta(t, max_cases=None),
    "max_cases text": lambda t: _meta(t, max_cases="many"),
    "max_cases huge": lambda t: _meta(t, max_cases=10 ** 9),
    "max_size 0": lambda t: _meta(t, max_size=0),
    "metadata not utf-8": lambda t: _meta(t, format=b"\xff\xfe"),
    "missing column": lambda t: t.drop_columns(["goal_gain"]),
    "extra column": lambda t: t.append_column("extra", pa.array([0.0] * _n(t))),
    "case as text": lambda t: _set_col(t, "case", [str(v) for v in t.column("case").to_pylist()]),
    "case as float": lambda t: _set_col(t, "case", [float(v) for v in t.column("case").to_pylist()]),
    "value as text": lambda t: _set_col(t, "goal_gain", ["x"] * _n(t)),
    "value as list": lambda t: _set_col(t, "goal_gain", [[0.5]] * _n(t)),
    "null value": lambda t: _set_col(t, "noise_gain", [None] + [0.5] * (_n(t) - 1), pa.float64()),
    "NaN value": lambda t: _set_col(t, "noise_gain", [math.nan] + [0.5] * (_n(t) - 1)),
    "inf statistic": lambda t: _set_col(t, "sm_mean", [math.inf] * _n(t)),
    "value above 1": lambda t: _set_col(t, "obstacle_gain", [1.5] * _n(t)),
    "value below 0": lambda t: _set_col(t, "obstacle_gain", [-0.1] * _n(t)),
    "negative variance": lambda t: _set_col(t, "sm_var", [-1.0] * _n(t)),
    "negative uses": lambda t: _set_col(t, "used", [-1] * _n(t), pa.int64()),
    "negative case": lambda t: _set_col(t, "case", [-1] * _n(t), pa.int64()),
    "gap in cases": lambda t: _set_col(t, "case", [v * 2 for v in t.column("case").to_pylist()], pa.int64()),
    "repeated position": lambda t: _set_col(t, "position", [0] * _n(t), pa.int64()),
    "too many cases": lambda t: _meta(_set_col(t, "case", list(range(_n(t))), pa.int64()).set_column(
        1, "position", pa.array([0] * _n(t), pa.int64())), max_cases=2),
    "case too long": lambda t: _meta(t, max_size=1),
}


@pytest.mark.parametrize("name", list(BAD_TABLES))
def test_bad_case_library_is_rejected(tmp_path, name):
    p = tmp_path / "c.parquet"
    pq.write_table(_table_with(BAD_TABLES[name]), p)
    with pytest.raises(CaseFileError, match="c.parquet"):
        load_library(p)


@pytest.mark.parametrize("kind", ["empty", "truncated", "not parquet", "flipped footer", "directory", "missing"])
def test_unreadable_case_library_is_rejected(tmp_path, kind):
    good = tmp_path / "good.parquet"
    save_library(good_library(), good)
    raw = good.read_bytes()
    p = tmp_path / "c.parquet"
    if kind == "empty":
        p.write_bytes(b"")
    elif kind == "truncated":
        p.write_bytes(raw[: len(raw) // 2])
    elif kind == "not parquet":
        p.write_text("case,position\n0,0\n")
    elif kind == "flipped footer":
        b = bytearray(raw)
        for i in range(len(b) - 40, len(b) - 8):
            b[i] ^= 0xFF
        p.write_bytes(bytes(b))
    elif kind == "directory":
        p.mkdir()
    with pytest.raises(CaseFileError, match="c.parquet"):
        load_library(p)


def test_good_library_roundtrip_and_resize(tmp_path):
    lib = good_library()
    save_library(lib, tmp_path / "c.parquet")
    back = load_library(tmp_path / "c.parquet")
    assert np.array_equal(back.cases, lib.cases) and np.array_equal(back.lengths, lib.lengths)
    assert np.array_equal(back.stats, lib.stats) and np.array_equal(back.used, lib.used)
    bigger = load_library(tmp_path / "c.parquet", 10, 8)
    assert bigger.cases.shape == (10, 8, 8) and np.array_equal(bigger.cases[:5, :4], lib.cases)
    with pytest.raises(CaseFileError, match="more than max_cases"):
        load_library(tmp_path / "c.parquet", 2, 8)


def test_initial_cases_checked_with_the_run_sizes(tmp_path):
    save_library(good_library(n_cases=3, max_cases=5, max_size=4), tmp_path / "c.parquet")
    compose_config(["experiment=single", f"sins.initial_cases={tmp_path / 'c.parquet'}"])
    with pytest.raises(ConfigError, match="sins.initial_cases: .*more than max_cases=2"):
        compose_config(["experiment=single", f"sins.initial_cases={tmp_path / 'c.parquet'}", "sins.max_cases=2"])
    r = invoke("cases", "show", tmp_path / "c.parquet")
    assert r.exit_code == 0 and "3 cases" in r.stdout


def test_nothing_is_loaded_with_pickle(tmp_path, monkeypatch):
    """Loading world files and case libraries never calls pickle (good or bad files)."""
    def refuse(*a, **k):
        raise AssertionError("pickle used")

    for name in ("load", "loads", "Unpickler"):
        monkeypatch.setattr(pickle, name, refuse)
    save_world(world_from_dict(good_world()), tmp_path / "w.json")
    load_world(tmp_path / "w.json")
    save_library(good_library(), tmp_path / "c.parquet")
    load_library(tmp_path / "c.parquet")
    (tmp_path / "p.parquet").write_bytes(pickle.dumps({"a": 1}))
    with pytest.raises(CaseFileError):
        load_library(tmp_path / "p.parquet")
    (tmp_path / "p.json").write_bytes(pickle.dumps({"a": 1}))
    with pytest.raises(WorldFileError):
        load_world(tmp_path / "p.json")
    for f in ("model/world.py", "model/library.py", "model/files.py", "run/store.py", "config/compose.py"):
        text = (Path(__file__).resolve().parent.parent / "sins_cli" / f).read_text()
        assert "import pickle" not in text and "allow_pickle=True" not in text and "read_pickle" not in text


# --- impossible requests ------------------------------------------------------------------------------

def test_unreachable_clutter_runs_warns_and_records_achieved(tmp_path):
    results = tmp_path / "results"
    r = invoke("run", "experiment=single", "system=static15", "world.clutter=0.9",
               "world.clutter_definition=occupied_over_total", "world.allow_overlap=false",
               "world.max_attempts=2000", "worlds=3", "max_steps=100", "executor=serial", f"results_dir={results}")
    assert r.exit_code == 0, r.output
    warnings = [ln for ln in r.stderr.splitlines() if ln.startswith("warning:")]
    assert len(warnings) == 1 and "clutter 0.9" in warnings[0] and "achieved_clutter" in warnings[0]
    df = store.read_metrics(results, "single")
    assert len(df) == 3 and (df["clutter"] == 0.9).all()
    assert (df["achieved_clutter"] < 0.9).all() and (df["achieved_clutter"] > 0.3).all()
    # a reachable clutter gives no warning
    r = invoke("run", "experiment=single", "system=static15", "world.clutter=0.5", "worlds=2", "max_steps=50",
               "executor=serial", f"results_dir={tmp_path / 'r2'}")
    assert r.exit_code == 0 and "warning" not in r.stderr


def ring_world(n=14, ring=6.0, r=2.0) -> dict:
    gx, gy = 38.0, 38.0
    obstacles = [[gx + ring * math.cos(2 * math.pi * k / n), gy + ring * math.sin(2 * math.pi * k / n), r]
                 for k in range(n)]
    return {"format": "sins-world", "version": 1, "width": 50.0, "height": 50.0, "start": [8.0, 8.0],
            "goal": [gx, gy], "obstacles": obstacles}


def test_enclosed_goal_ends_at_max_steps_unsolved(tmp_path):
    # neighbouring obstacles overlap (spacing 2 pi 6 / 14 = 2.7 < 2 r), so the goal is sealed off
    p = tmp_path / "ring.json"
    p.write_text(json.dumps(ring_world()))
    results = tmp_path / "results"
    for system in ("static15", "sins", "random"):
        r = invoke("run", "experiment=single", f"system={system}", f"world.file={p}", "worlds=3", "max_steps=300",
                   "executor=serial", "overwrite=true", f"results_dir={results}")
        assert r.exit_code == 0, r.output
        df = store.read_metrics(results, "single")
        assert len(df) == 3
        assert not df["solved"].any() and (df["steps"] == 300).all()
        assert r.stdout.count("0.00") >= 1  # percent solved 0


# --- crash safety -------------------------------------------------------------------------------------

CRASH_GRID = ["experiment=set1", "worlds=40", "replications=2", "quiet=true"]
METRIC_SORT = ["system", "point", "sequence", "replication", "world_index"]


def _metrics(results) -> pd.DataFrame:
    df = store.read_metrics(results, "set1")
    return df.drop(columns=["time_ms"]).sort_values(METRIC_SORT).reset_index(drop=True)


def _libraries(results) -> dict:
    root = Path(results) / "cases" / "experiment=set1"
    return {p.name: load_library(p) for p in sorted(root.glob("*.parquet"))}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted run of the crash grid (in-process, serial)."""
    from sins_cli.run.stages import run_stage

    root = tmp_path_factory.mktemp("reference")
    run_stage("set1", CRASH_GRID + ["executor=serial", f"results_dir={root / 'results'}"], quiet=True)
    return root / "results"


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


def _start(args, results):
    return subprocess.Popen([str(SINS), "run", *args, f"results_dir={results}",
                             f"reports_dir={results.parent / 'reports'}"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _finished(results) -> int:
    man = store.experiment_dir(results, "set1") / store.MANIFEST
    try:
        return len(json.loads(man.read_text())["tasks"])
    except FileNotFoundError:
        return 0


def _kill_at(proc, results, rng, phase):
    """SIGKILL the whole process group: at a random moment of the stage, or of the whole run."""
    t0 = time.perf_counter()
    if phase == "stage":  # once the first task of this launch is saved (kernels are loaded by then)
        before = _finished(results)
        while _finished(results) <= before and proc.poll() is None and time.perf_counter() - t0 < 60:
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


INTERRUPT_LOG: list[str] = []


@pytest.mark.parametrize("executor,trials", [("serial", 2), ("local", 1)])
def test_sigkill_at_random_moments_then_resume(tmp_path, reference, executor, trials):
    from sins_cli.run.stages import run_stage

    want = _metrics(reference)
    want_libs = _libraries(reference)
    for trial in range(trials):
        rng = random.Random(1993 + 17 * trial + (0 if executor == "serial" else 1000))
        results = tmp_path / f"t{trial}" / "results"
        poller = Poller(results)
        poller.start()
        kills = []
        for phase in (["stage", "any"] if trial % 2 else ["stage"]):  # odd trials are killed twice
            proc = _start(CRASH_GRID + [f"executor={executor}"], results)
            at, ended = _kill_at(proc, results, rng, phase)
            kills.append(f"{phase}+{at}s: {_finished(results)} tasks done" + (" (had ended)" if ended else ""))
        done_at_kill = _finished(results)
        # every file a reader can see is whole, and the manifest lists only such files
        store.read_metrics(results, "set1") if done_at_kill else None
        if trial == 0:  # the same command again, end to end (stage and report)
            proc = _start(CRASH_GRID + [f"executor={executor}", "quiet=false"], results)
            out, err = proc.communicate(timeout=300)
            assert proc.returncode == 0, err
            m = re.search(r"20 tasks \((\d+) run, (\d+) already done\)", err)
            assert m and int(m.group(2)) == done_at_kill, err
        else:  # the stage the command runs, in this process (faster)
            summary = run_stage("set1", CRASH_GRID + ["executor=serial", f"results_dir={results}"], quiet=True)
            assert summary.skipped == done_at_kill and summary.ran == 20 - done_at_kill
        poller.stop.set()
        poller.join()
        assert poller.failures == [], poller.failures
        got = _metrics(results)
        pd.testing.assert_frame_equal(got, want)
        libs = _libraries(results)
        assert libs.keys() == want_libs.keys()
        for k in libs:
            assert np.array_equal(libs[k].cases, want_libs[k].cases) and np.array_equal(libs[k].used, want_libs[k].used)
        INTERRUPT_LOG.append(f"SIGKILL {executor} trial {trial}: {'; '.join(kills)}; resumed -> identical "
                             f"({len(got)} rows, {poller.reads} reads by the poller, 0 failures)")


def _interrupt(tmp_path, executor, group: bool, seed: int):
    """Ctrl-C a run (SIGINT to its whole process group, as a terminal does, or to the sins
    process alone, as kill -INT does) once its first task is saved; returns (exit code,
    stderr lines, tasks kept)."""
    rng = random.Random(seed)
    results = tmp_path / "results"
    proc = _start(CRASH_GRID + [f"executor={executor}"], results)
    t0 = time.perf_counter()
    while _finished(results) < 1 and proc.poll() is None and time.perf_counter() - t0 < 60:
        time.sleep(0.005)
    time.sleep(rng.uniform(0.0, 0.3))
    if group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    if proc.returncode == 0:
        pytest.skip("the run had finished before the signal")
    assert "Traceback" not in out
    return proc.returncode, err.strip().splitlines(), _finished(results), results


def _resume_identical(results, reference, done):
    from sins_cli.run.stages import run_stage

    store.read_metrics(results, "set1")  # what was kept is whole
    summary = run_stage("set1", CRASH_GRID + ["executor=serial", f"results_dir={results}"], quiet=True)
    assert summary.skipped == done and summary.ran == 20 - done
    pd.testing.assert_frame_equal(_metrics(results), _metrics(reference))


MESSAGE = "interrupted: finished tasks are saved; run the same command again to resume"


@pytest.mark.parametrize("executor,group", [("serial", True), ("serial", False), ("local", False)])
def test_sigint_prints_one_line_and_keeps_finished_tasks(tmp_path, reference, executor, group):
    code, lines, done, results = _interrupt(tmp_path, executor, group, seed=7)
    assert code == 130 and lines == [MESSAGE], lines
    _resume_identical(results, reference, done)
    INTERRUPT_LOG.append(f"SIGINT to the {'process group' if group else 'sins process'}, {executor}: exit 130, "
                         f"one line, {done} of 20 tasks kept, resumed -> identical")


def test_ctrl_c_with_local_workers_keeps_finished_tasks(tmp_path, reference):
    """Ctrl-C at a terminal also reaches the pool's worker processes. The run stops with exit
    130 and the message, the finished tasks are kept and resume identically. (The workers may
    print their own interruption, before or, when they are slow to stop, after the message.)"""
    code, lines, done, results = _interrupt(tmp_path, "local", True, seed=8)
    assert code == 130 and MESSAGE in lines, lines[-5:]
    _resume_identical(results, reference, done)
    INTERRUPT_LOG.append(f"SIGINT to the process group, local: exit 130, {done} of 20 tasks kept, resumed -> "
                         f"identical; {len(lines) - 1} lines from the workers besides the message")


def test_ctrl_c_with_local_workers_prints_one_line(tmp_path):
    code, lines, _done, _results = _interrupt(tmp_path, "local", True, seed=9)
    assert code == 130 and lines == [MESSAGE], lines


@pytest.mark.slow
@pytest.mark.parametrize("executor", ["serial", "local"])
def test_sigkill_many_trials(tmp_path, reference, executor):
    """More seeded kill trials (slow)."""
    from sins_cli.run.stages import run_stage

    want = _metrics(reference)
    for trial in range(10):
        rng = random.Random(4242 + trial)
        results = tmp_path / f"t{trial}" / "results"
        poller = Poller(results)
        poller.start()
        for phase in ("any", "stage", "stage")[: 1 + trial % 3]:
            proc = _start(CRASH_GRID + [f"executor={executor}"], results)
            _kill_at(proc, results, rng, phase)
        done = _finished(results)
        summary = run_stage("set1", CRASH_GRID + ["executor=serial", f"results_dir={results}"], quiet=True)
        poller.stop.set()
        poller.join()
        assert poller.failures == [] and summary.skipped == done
        pd.testing.assert_frame_equal(_metrics(results), want)
        INTERRUPT_LOG.append(f"SIGKILL {executor} slow trial {trial}: {done} tasks kept -> identical")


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


def test_manifest_entry_whose_file_is_gone_is_recomputed(tmp_path):
    from sins_cli.run.stages import run_stage

    ov = ["experiment=single", "system=static15", "worlds=2", "replications=3", "executor=serial",
          f"results_dir={tmp_path}"]
    assert run_stage("single", ov, quiet=True).ran == 3
    victim = next((store.experiment_dir(tmp_path, "single") / "system=static15").glob("*.parquet"))
    victim.unlink()
    with pytest.raises(store.StoreError, match="missing"):
        store.read_metrics(tmp_path, "single")
    s = run_stage("single", ov, quiet=True)
    assert (s.ran, s.skipped) == (1, 2) and len(store.read_metrics(tmp_path, "single")) == 6


def test_damaged_manifest_is_one_line(tmp_path):
    from sins_cli.run.stages import run_stage

    ov = ["experiment=single", "system=static15", "worlds=2", "executor=serial", f"results_dir={tmp_path}"]
    run_stage("single", ov, quiet=True)
    man = store.experiment_dir(tmp_path, "single") / store.MANIFEST
    for text in ("{", "[1, 2]", '{"tasks": 3}'):
        man.write_text(text)
        assert_one_line_error(invoke("run", *ov), "manifest")


# --- hypothesis: random inputs at the CLI -----------------------------------------------------------

COUNTS: Counter = Counter()
OUTCOMES: Counter = Counter()


class _Summary:
    def pytest_terminal_summary(self, terminalreporter):
        if not COUNTS and not INTERRUPT_LOG:
            return
        tr = terminalreporter
        tr.section("reliability: inputs tried")
        for kind, n in sorted(COUNTS.items()):
            rejected, accepted = OUTCOMES[(kind, "rejected")], OUTCOMES[(kind, "accepted")]
            helped = OUTCOMES[(kind, "help shown")]
            tr.write_line(f"{kind:<56} {n:>5}  (one-line error {rejected}, accepted {accepted}"
                          + (f", help shown {helped})" if helped else ")"))
        if COUNTS:
            tr.write_line(f"{'total':<56} {sum(COUNTS.values()):>5}")
        for line in INTERRUPT_LOG:
            tr.write_line(line)


@pytest.fixture(scope="module", autouse=True)
def _summary(request):
    plugin = _Summary()
    pm = request.config.pluginmanager
    if not pm.has_plugin("sins-reliability-summary"):
        pm.register(plugin, "sins-reliability-summary")
    yield


class _Ran(Exception):
    """Raised instead of running a stage: the inputs were accepted."""


@pytest.fixture
def no_run(monkeypatch, tmp_path):
    import socket

    import sins_cli.run.stages

    def ran(*a, **k):
        raise _Ran()

    def refused(*a, **k):
        raise ConnectionRefusedError(111, "Connection refused")

    monkeypatch.setattr(sins_cli.run.stages, "run_stage", ran)
    monkeypatch.setattr(socket, "create_connection", refused)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def check(kind: str, result, results_dir: Path | None = None) -> None:
    """The outcome of one random input: accepted, or exactly one line 'error: <key>: ...' and exit 2."""
    COUNTS[kind] += 1
    if isinstance(result.exception, _Ran) or (result.exit_code == 0 and result.exception is None):
        OUTCOMES[(kind, "accepted")] += 1
        return
    if result.exit_code == 2 and not result.stderr.strip() and "Usage" in result.stdout:
        OUTCOMES[(kind, "help shown")] += 1  # a command group given no command prints its help
        return
    assert "Traceback" not in result.output, result.output[-3000:]
    assert result.exit_code == 2, (kind, result.exit_code, repr(result.exception), result.output[-3000:])
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and LINE.match(lines[0]), (kind, lines)
    if results_dir is not None:
        assert not results_dir.exists()
    OUTCOMES[(kind, "rejected")] += 1


def _leaf_keys() -> list[str]:
    from omegaconf import OmegaConf

    out = []

    def walk(node, prefix):
        if isinstance(node, dict):
            if prefix:
                out.append(prefix)
            for k, v in node.items():
                walk(v, f"{prefix}.{k}" if prefix else str(k))
        else:
            out.append(prefix)

    walk(OmegaConf.to_container(compose_config(["experiment=set1"]), resolve=False), "")
    return sorted(set(out)) + ["world", "robot", "system", "experiment", "executor"]


KEYS = _leaf_keys()
TEXT = st.text(st.characters(blacklist_categories=("Cs",)), max_size=12)
SCALARS = st.one_of(st.integers(-10 ** 6, 10 ** 6), st.integers(-10 ** 30, 10 ** 30), st.floats(), st.booleans(),
                    st.none(), TEXT, st.sampled_from(["set1", "sins", "static15", "dask", "serial", "default",
                                                      "text", "printed", "paper", "single", "0.5", "[]", "{}"]))
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=3),
                                                        st.dictionaries(st.sampled_from(["a", "clutter", "worlds",
                                                                                         "kind", "name"]),
                                                                        inner, max_size=2)), max_leaves=5)


def render(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if v is None:
        return "null"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, list):
        return "[" + ",".join(render(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ",".join(f"{k}:{render(x)}" for k, x in v.items()) + "}"
    return str(v)


def _defaults() -> dict:
    from omegaconf import OmegaConf

    out = {}

    def walk(node, prefix):
        if isinstance(node, dict):
            for k, v in node.items():
                walk(v, f"{prefix}.{k}" if prefix else str(k))
        elif not isinstance(node, list) and not (isinstance(node, str) and "${" in node):
            out[prefix] = node

    walk(OmegaConf.to_container(compose_config(["experiment=single"]), resolve=False), "")
    return out


DEFAULTS = _defaults()


@st.composite
def plausible(draw):
    """A key with a value near its default: many of these are valid, so the accepting path is exercised."""
    key = draw(st.sampled_from(sorted(DEFAULTS)))
    d = DEFAULTS[key]
    if isinstance(d, bool):
        v = draw(st.booleans())
    elif isinstance(d, int):
        v = draw(st.integers(max(-1, d // 2 - 1), d * 2 + 2))
    elif isinstance(d, float):
        v = round(d * draw(st.floats(0.0, 2.0)), 3)
    elif isinstance(d, str):
        v = draw(st.sampled_from([d, "text", "literal", "printed", "recency", "next", "incremental", "exhaustive",
                                  "occupied_over_total", "static15", "staticH", "random", "sins", "serial"]))
    else:
        v = draw(st.sampled_from([None, "x.json"]))
    return f"{key}={render(v)}"


RANDOM_OVERRIDE = st.tuples(st.sampled_from(["", "", "", "", "+", "++", "~"]),
                            st.one_of(st.sampled_from(KEYS), st.sampled_from(KEYS), TEXT), VALUES) \
    .map(lambda t: f"{t[0]}{t[1]}={render(t[2])}")
OVERRIDES = st.lists(st.one_of(RANDOM_OVERRIDE, plausible()), min_size=1, max_size=4)
FUZZ = settings(max_examples=250, deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@FUZZ
@given(overrides=OVERRIDES)
def test_random_overrides_config_show(overrides):
    kind = "overrides (random and near-default): config show"
    check(kind, invoke("config", "show", *overrides))


@settings(FUZZ, max_examples=200)
@given(overrides=OVERRIDES)
def test_random_overrides_run(no_run, overrides):
    results = no_run / "fuzz-results"
    base = ["experiment=single", "worlds=2", "executor=serial", f"results_dir={results}",
            f"reports_dir={no_run / 'fuzz-reports'}"]
    check("overrides (random and near-default): run", invoke("run", *base, *overrides), results if not any(
        o.lstrip("+").startswith(("results_dir", "reports_dir")) for o in overrides) else None)


GARBAGE = st.lists(st.one_of(TEXT, st.text(st.characters(blacklist_categories=("Cs",)), max_size=30),
    st.sampled_from(["-m", "--quiet", "-q", "--multirun", "--", "-", "--x", "=", "==", "a=", "=a", "[", "]",
                     "${", "'", '"', "\\", "a=b=c", "a.b.c=", ",", "a=1,", "a=,1", "x=[1,", "x={a:", "%", "\n",
                     "\x00", "a=\x00"])), max_size=4)


@settings(FUZZ, max_examples=200)
@given(command=st.sampled_from([["run"], ["run", "-m"], ["config", "show"], ["world", "show"], ["report"],
                                ["cases", "show"], ["world"], ["cases"], []]), args=GARBAGE)
def test_random_garbage_arguments(no_run, command, args):
    args = [a for a in args if a not in ("--help",)]
    if command[:2] == ["world", "show"] or command == ["report"]:
        args = args + ["results_dir=fuzz-results", "reports_dir=fuzz-reports"]
        result = invoke(*command, *args)
        if result.exit_code == 0:  # a world was drawn or a report written: fine, but tidy up
            COUNTS["garbage arguments"] += 1
            OUTCOMES[("garbage arguments", "accepted")] += 1
            return
    else:
        result = invoke(*command, *args, *(["experiment=single", "worlds=1"] if command and command[0] == "run"
                                           else []))
    check("garbage arguments", result)


# random and corrupted world files

def _json_paths(d, prefix=()):
    yield prefix
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _json_paths(v, prefix + (k,))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield from _json_paths(v, prefix + (i,))


def _replace(d, path, value):
    if not path:
        return value
    d = json.loads(json.dumps(d))
    node = d
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    return d


JSON = st.recursive(st.one_of(st.none(), st.booleans(), st.integers(-10 ** 20, 10 ** 20), st.floats(), TEXT),
                    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(TEXT, inner, max_size=4)),
                    max_leaves=8)


@st.composite
def world_bytes(draw):
    d = good_world()
    d["obstacles"] = [[draw(st.floats(0, 50)), draw(st.floats(0, 50)), draw(st.floats(0.5, 6))]
                      for _ in range(draw(st.integers(0, 5)))]
    kind = draw(st.sampled_from(["truncated", "flipped bytes", "wrong type", "NaN or infinity", "geometry",
                                 "random JSON", "random bytes"]))
    text = json.dumps(d)
    if kind == "truncated":
        raw = text.encode()[: draw(st.integers(0, len(text) - 1))]
    elif kind == "flipped bytes":
        b = bytearray(text.encode())
        for _ in range(draw(st.integers(1, 4))):
            i = draw(st.integers(0, len(b) - 1))
            b[i] ^= 1 << draw(st.integers(0, 7))
        raw = bytes(b)
    elif kind == "wrong type":
        paths = list(_json_paths(d))
        raw = json.dumps(_replace(d, draw(st.sampled_from(paths)), draw(JSON))).encode()
    elif kind == "NaN or infinity":
        paths = [p for p in _json_paths(d) if p and isinstance(p[-1], int) or p in (("width",), ("height",))]
        raw = json.dumps(_replace(d, draw(st.sampled_from(paths)),
                                  draw(st.sampled_from([math.nan, math.inf, -math.inf])))).encode()
    elif kind == "geometry":
        what = draw(st.sampled_from(["start", "goal", "obstacle"]))
        if what == "obstacle":
            d["obstacles"].append([draw(st.floats(-100, 150)), draw(st.floats(-100, 150)), draw(st.floats(-5, 60))])
        else:
            d[what] = [draw(st.floats(-20, 70)), draw(st.floats(-20, 70))]
        raw = json.dumps(d).encode()
    elif kind == "random JSON":
        raw = json.dumps(draw(JSON)).encode()
    else:
        raw = draw(st.binary(max_size=200))
    return kind, raw


@settings(FUZZ, max_examples=250)
@given(case=world_bytes())
def test_random_world_files(no_run, case):
    kind, raw = case
    p = no_run / "fuzz-world.json"
    p.write_bytes(raw)
    check(f"world file ({kind}): world show", invoke("world", "show", "--file", p))


@settings(FUZZ, max_examples=80)
@given(case=world_bytes())
def test_random_world_files_in_a_run(no_run, case):
    kind, raw = case
    p = no_run / "fuzz-world.json"
    p.write_bytes(raw)
    results = no_run / "fuzz-results"
    check(f"world file ({kind}): run", invoke("run", "experiment=single", "worlds=2", f"world.file={p}",
                                               f"results_dir={results}"), results)


# random and corrupted case libraries

_GOOD_PARQUET: list[bytes] = []


def _good_parquet_bytes() -> bytes:
    if not _GOOD_PARQUET:
        import io

        buf = io.BytesIO()
        pq.write_table(library_table(good_library(n_cases=4, max_cases=6, max_size=5, seed=3)), buf)
        _GOOD_PARQUET.append(buf.getvalue())
    return _GOOD_PARQUET[0]


@st.composite
def case_bytes(draw):
    import io

    kind = draw(st.sampled_from(["truncated", "flipped bytes", "wrong column type", "NaN or infinity",
                                 "bad values", "metadata", "columns", "random bytes"]))
    raw = _good_parquet_bytes()
    table = pq.read_table(io.BytesIO(raw))
    name = draw(st.sampled_from(table.column_names))
    n = table.num_rows
    if kind == "truncated":
        return kind, raw[: draw(st.integers(0, len(raw) - 1))]
    if kind == "flipped bytes":
        b = bytearray(raw)
        for _ in range(draw(st.integers(1, 6))):
            i = draw(st.integers(0, len(b) - 1))
            b[i] ^= 1 << draw(st.integers(0, 7))
        return kind, bytes(b)
    if kind == "random bytes":
        return kind, draw(st.one_of(st.binary(max_size=300), st.binary(max_size=100).map(lambda b: b"PAR1" + b
                                                                                          + b"PAR1")))
    if kind == "wrong column type":
        typ = draw(st.sampled_from(["string", "float", "int", "bool", "list", "null"]))
        vals = table.column(name).to_pylist()
        arr = {"string": lambda: pa.array([str(v) for v in vals]),
               "float": lambda: pa.array([float(v) for v in vals]),
               "int": lambda: pa.array([int(v) for v in vals]),
               "bool": lambda: pa.array([bool(v) for v in vals]),
               "list": lambda: pa.array([[v] for v in vals]),
               "null": lambda: pa.nulls(n)}[typ]()
        table = table.set_column(table.column_names.index(name), name, arr)
    elif kind == "NaN or infinity":
        vals = table.column(name).to_pylist()
        vals[draw(st.integers(0, n - 1))] = draw(st.sampled_from([math.nan, math.inf, -math.inf]))
        table = table.set_column(table.column_names.index(name), name, pa.array([float(v) for v in vals]))
    elif kind == "bad values":
        vals = table.column(name).to_pylist()
        vals[draw(st.integers(0, n - 1))] = draw(st.one_of(st.integers(-5, 10), st.floats(-2, 3)))
        typ = table.schema.field(name).type
        vals = [int(v) if pa.types.is_integer(typ) else float(v) for v in vals]
        table = table.set_column(table.column_names.index(name), name, pa.array(vals, type=typ))
    elif kind == "metadata":
        md = dict(table.schema.metadata)
        key = draw(st.sampled_from([b"format", b"version", b"max_cases", b"max_size"]))
        if draw(st.booleans()):
            md.pop(key, None)
        else:
            md[key] = draw(st.one_of(TEXT.map(lambda s: s.encode("utf-8", "replace")), st.binary(max_size=8),
                                     st.integers(-3, 10 ** 12).map(lambda i: str(i).encode())))
        table = table.replace_schema_metadata(md)
    elif kind == "columns":
        if draw(st.booleans()):
            table = table.drop_columns([name])
        else:
            table = table.append_column(draw(TEXT.filter(bool)) + "_x", pa.array([0.0] * n))
    if kind != "metadata":
        table = table.replace_schema_metadata(pq.read_table(io.BytesIO(raw)).schema.metadata)
    buf = io.BytesIO()
    pq.write_table(table, buf)
    return kind, buf.getvalue()


@settings(FUZZ, max_examples=250)
@given(case=case_bytes())
def test_random_case_files(no_run, case):
    kind, raw = case
    p = no_run / "fuzz-cases.parquet"
    p.write_bytes(raw)
    check(f"case file ({kind}): cases show", invoke("cases", "show", p))


@settings(FUZZ, max_examples=80)
@given(case=case_bytes())
def test_random_case_files_in_a_run(no_run, case):
    kind, raw = case
    p = no_run / "fuzz-cases.parquet"
    p.write_bytes(raw)
    results = no_run / "fuzz-results"
    check(f"case file ({kind}): run", invoke("run", "experiment=single", "system=sins", "worlds=2",
                                              f"sins.initial_cases={p}", f"results_dir={results}"), results)
