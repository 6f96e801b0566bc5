"""Case libraries are checked on load: metadata (format, version, max_cases, max_size), columns and
their types, NaN or infinite values, values outside their ranges, gaps and repeats in the cases,
more cases or longer cases than the run allows, and unreadable files. Neither a case library nor a
world file is ever read with pickle, and a bad one fails a run before any task runs.
"""

from __future__ import annotations

import json
import math
import pickle
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from helpers import assert_one_line_error, good_library, good_world, invoke, world_with
from sins_cli.config import ConfigError, compose_config
from sins_cli.model.library import CaseFileError, library_table, load_library, save_library
from sins_cli.model.world import WorldFileError, load_world, save_world, world_from_dict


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
    pq.write_table(BAD_TABLES[name](library_table(good_library())), p)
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


# --- both input files ----------------------------------------------------------------------------------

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
    for f in ("model/world.py", "model/library.py", "model/files.py", "model/importers.py", "run/store.py",
              "config/compose.py", "config/inputs.py"):
        text = (Path(__file__).resolve().parent.parent / "sins_cli" / f).read_text()
        assert "import pickle" not in text and "allow_pickle=True" not in text and "read_pickle" not in text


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
    bad_world.write_text(json.dumps(world_with(goal=[11.0, 31.0])))  # inside an obstacle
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
