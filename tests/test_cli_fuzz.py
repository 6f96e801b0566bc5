"""Hypothesis throws random inputs at the CLI: random and near-default overrides, garbage
arguments, random and corrupted world files and case libraries. Every failure is one line
``error: <key>: ...`` and exit 2, with no traceback and nothing written; the number of inputs tried,
by kind and outcome, is printed in pytest's terminal summary.
"""

from __future__ import annotations

import io
import json
import math

import pyarrow as pa
import pyarrow.parquet as pq
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from helpers import TRIED, check, good_library, good_world, invoke, quick
from sins_cli.config import compose_config
from sins_cli.model.library import library_table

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
FUZZ = settings(max_examples=120, deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@FUZZ
@given(overrides=OVERRIDES)
def test_random_overrides_config_show(overrides):
    kind = "overrides (random and near-default): config show"
    check(kind, invoke("config", "show", *overrides))


@settings(FUZZ, max_examples=100)
@given(overrides=OVERRIDES)
def test_random_overrides_run(no_run, overrides):
    results = no_run / "fuzz-results"
    base = [*quick(None, replications=None, max_steps=None, quiet=False), f"results_dir={results}",
            f"reports_dir={no_run / 'fuzz-reports'}"]
    check("overrides (random and near-default): run", invoke("run", *base, *overrides), results if not any(
        o.lstrip("+").startswith(("results_dir", "reports_dir")) for o in overrides) else None)


GARBAGE = st.lists(st.one_of(TEXT, st.text(st.characters(blacklist_categories=("Cs",)), max_size=30),
    st.sampled_from(["-m", "--quiet", "-q", "--multirun", "--", "-", "--x", "=", "==", "a=", "=a", "[", "]",
                     "${", "'", '"', "\\", "a=b=c", "a.b.c=", ",", "a=1,", "a=,1", "x=[1,", "x={a:", "%", "\n",
                     "\x00", "a=\x00"])), max_size=4)


@settings(FUZZ, max_examples=100)
@given(command=st.sampled_from([["run"], ["run", "-m"], ["config", "show"], ["world", "show"], ["report"],
                                ["cases", "show"], ["world"], ["cases"], []]), args=GARBAGE)
def test_random_garbage_arguments(no_run, command, args):
    args = [a for a in args if a not in ("--help",)]
    if command[:2] == ["world", "show"] or command == ["report"]:
        args = args + ["results_dir=fuzz-results", "reports_dir=fuzz-reports"]
        result = invoke(*command, *args)
        if result.exit_code == 0:  # a world was drawn or a report written (in no_run's directory)
            TRIED.record("garbage arguments", "accepted")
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


@settings(FUZZ, max_examples=120)
@given(case=world_bytes())
def test_random_world_files(no_run, case):
    kind, raw = case
    p = no_run / "fuzz-world.json"
    p.write_bytes(raw)
    check(f"world file ({kind}): world show", invoke("world", "show", "--file", p))


@settings(FUZZ, max_examples=40)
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
        buf = io.BytesIO()
        pq.write_table(library_table(good_library(n_cases=4, max_cases=6, max_size=5, seed=3)), buf)
        _GOOD_PARQUET.append(buf.getvalue())
    return _GOOD_PARQUET[0]


@st.composite
def case_bytes(draw):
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


@settings(FUZZ, max_examples=120)
@given(case=case_bytes())
def test_random_case_files(no_run, case):
    kind, raw = case
    p = no_run / "fuzz-cases.parquet"
    p.write_bytes(raw)
    check(f"case file ({kind}): cases show", invoke("cases", "show", p))


@settings(FUZZ, max_examples=40)
@given(case=case_bytes())
def test_random_case_files_in_a_run(no_run, case):
    kind, raw = case
    p = no_run / "fuzz-cases.parquet"
    p.write_bytes(raw)
    results = no_run / "fuzz-results"
    check(f"case file ({kind}): run", invoke("run", "experiment=single", "system=sins", "worlds=2",
                                              f"sins.initial_cases={p}", f"results_dir={results}"), results)
