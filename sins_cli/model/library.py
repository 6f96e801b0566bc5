"""Case libraries as plain arrays, and their file format.

File format: Parquet, one row per (case, position), columns ``case``,
``position``, the eight values (``obstacle_density``, ``absolute_motion``,
``relative_motion``, ``motion_towards_goal``, ``obstacle_gain``, ``goal_gain``,
``noise_gain``, ``noise_persistence``, all normalised to [0, 1]); the per-case
statistics ride along as ``sm_mean``, ``sm_var``, ``used``, ``pred_mean``,
``pred_var``, ``pred_used``. The schema metadata holds ``format`` =
"sins-cases", ``version`` = 1, ``max_cases`` and ``max_size``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sins_cli.kernels.perception import N_VALUES
from sins_cli.kernels.records import LIBRARY_ARRAYS
from sins_cli.kernels.memory import new_index
from sins_cli.kernels.retrieval import padded_width
from sins_cli.model.names import VALUE_NAMES

FORMAT = "sins-cases"
VERSION = 1
# the arrays that are a library's content (``hist`` is only a world's scratch history)
CONTENT = ("cases", "lengths", "meta", "stats", "used")


class CaseFileError(ValueError):
    """A case library file that cannot be used; the message names the problem."""


@dataclass
class Library:
    cases: np.ndarray   # float64[max_cases, max_size, 8]
    lengths: np.ndarray  # int64[max_cases]
    meta: np.ndarray    # int64[1]: number of cases
    stats: np.ndarray   # float64[max_cases, 4]
    used: np.ndarray    # int64[max_cases, 2]
    hist: np.ndarray    # float64[max_size, 8]: the environment history buffer
    # the storage behind ``cases``: float64[max_cases, 8, W], ct[n, d, q] = cases[n, q, d]
    # (``cases`` is a transposed view of it), so that retrieval reads one value of all
    # of a case's positions contiguously (learning.retrieve_best_case)
    ct: np.ndarray | None = None
    # the indexed memory's index over the cases (``kernels.memory``, ``records.INDEX_ARRAYS``): derived from
    # the cases, built by the first world that uses it, never saved
    index: tuple | None = None

    def __post_init__(self) -> None:
        if self.ct is None:
            self.ct = np.zeros((self.cases.shape[0], N_VALUES, padded_width(self.cases.shape[1])))
            view = cases_view(self.ct, self.cases.shape[1])
            view[...] = self.cases
            self.cases = view
        if self.index is None:
            self.index = new_index(self.cases.shape[0], self.ct.shape[2])

    def arrays(self) -> tuple:
        """The tuple ``run_world`` takes (``kernels.records.LIBRARY_ARRAYS``)."""
        return tuple(getattr(self, name) for name in LIBRARY_ARRAYS)

    @property
    def n_cases(self) -> int:
        return int(self.meta[0])

    @property
    def max_cases(self) -> int:
        return int(self.cases.shape[0])

    @property
    def max_size(self) -> int:
        return int(self.cases.shape[1])


def cases_view(ct: np.ndarray, max_size: int) -> np.ndarray:
    """The float64[max_cases, max_size, 8] view of a library's storage ``ct``."""
    return ct.transpose(0, 2, 1)[:, :max_size, :]


def new_library(max_cases: int, max_size: int) -> Library:
    """An empty library: SINS starts with no cases (section 2.4.4)."""
    return Library(np.zeros((max_cases, max_size, N_VALUES)), np.zeros(max_cases, dtype=np.int64),
                   np.zeros(1, dtype=np.int64), np.zeros((max_cases, 4)), np.zeros((max_cases, 2), dtype=np.int64),
                   np.zeros((max_size, N_VALUES)))


def library_arrays(lib: Library) -> dict:
    """A library's content as a dict of arrays (``CONTENT``), to send between processes."""
    return {name: getattr(lib, name) for name in CONTENT}


def library_of_arrays(arrays: dict, copy: bool = False) -> Library:
    """The library of a ``library_arrays`` dict (copies of its arrays with ``copy``), with a
    fresh history buffer."""
    content = [np.array(arrays[name], copy=True) if copy else arrays[name] for name in CONTENT]
    return Library(*content, np.zeros((content[0].shape[1], N_VALUES)))


def library_table(lib: Library, extra_meta: dict | None = None):
    """The library's file as an Arrow table: one row per association (case, position), its case's
    statistics repeated; ``extra_meta`` (the task that saved it) under the schema key ``provenance``."""
    import pyarrow as pa

    lengths = np.asarray(lib.lengths[: lib.n_cases], dtype=np.int64)
    case = np.repeat(np.arange(lib.n_cases, dtype=np.int64), lengths)
    position = (np.arange(case.shape[0], dtype=np.int64)
                - np.repeat(np.cumsum(lengths) - lengths, lengths)) if case.shape[0] else case
    values = lib.cases[case, position] if case.shape[0] else np.zeros((0, len(VALUE_NAMES)))
    cols = {"case": case, "position": position,
            **{name: np.ascontiguousarray(values[:, d], dtype=np.float64) for d, name in enumerate(VALUE_NAMES)},
            "sm_mean": lib.stats[case, 0], "sm_var": lib.stats[case, 1], "used": lib.used[case, 0],
            "pred_mean": lib.stats[case, 2], "pred_var": lib.stats[case, 3], "pred_used": lib.used[case, 1]}
    table = pa.table({k: pa.array(np.asarray(v, dtype=np.int64 if k in INT_COLUMNS else np.float64))
                      for k, v in cols.items()})
    meta = {"format": FORMAT, "version": str(VERSION), "max_cases": str(lib.max_cases),
            "max_size": str(lib.max_size)}
    if extra_meta:
        meta["provenance"] = json.dumps(extra_meta, sort_keys=True)
    return table.replace_schema_metadata({k.encode(): v.encode() for k, v in meta.items()})


def save_library(lib: Library, path: str | Path, extra_meta: dict | None = None) -> None:
    """Write a library atomically (temporary file, then rename)."""
    from sins_cli.model.files import write_table

    write_table(library_table(lib, extra_meta), Path(path))


INT_COLUMNS = ("case", "position", "used", "pred_used")
FLOAT_COLUMNS = (*VALUE_NAMES, "sm_mean", "sm_var", "pred_mean", "pred_var")
COLUMNS = ("case", "position", *VALUE_NAMES, "sm_mean", "sm_var", "used", "pred_mean", "pred_var", "pred_used")
MAX_SIZE_LIMIT = 1000  # max_cases and max_size a file may declare (as sins.max_cases / sins.max_size)


def check_library_footer(path: str | Path, max_cases: int | None = None, max_size: int | None = None) -> dict:
    """Check what a case library's Parquet footer tells, before any row is read (D42).

    Checked: a readable Parquet file, its schema metadata (``format``, ``version``,
    ``max_cases`` / ``max_size`` in [1, ``MAX_SIZE_LIMIT``]), exactly the format's columns,
    and a row count (``metadata.num_rows``) within max_cases x max_size (the given ones, else
    the file's own), so a file too big to be a library is refused without reading it. Returns
    {"where", "max_cases", "max_size"}: the message prefix and the sizes the arrays get.
    Raises CaseFileError naming the problem.
    """
    import pyarrow.parquet as pq

    p = Path(path)
    where = f"case library {str(p)!r}"
    if not p.is_file():
        raise CaseFileError(f"{where}: does not exist" if not p.exists() else f"{where}: not a file")
    try:
        pf = pq.ParquetFile(p)
        schema = pf.schema_arrow
        num_rows = int(pf.metadata.num_rows)
    except Exception as exc:  # pyarrow raises ArrowInvalid, OSError, ArrowTypeError, MemoryError... on bad bytes
        detail = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise CaseFileError(f"{where}: not a readable Parquet file ({detail})") from None
    try:
        md = {k.decode(): v.decode() for k, v in (schema.metadata or {}).items()}
    except UnicodeDecodeError:
        raise CaseFileError(f"{where}: its metadata is not UTF-8 text") from None
    if md.get("format") != FORMAT:
        raise CaseFileError(f"{where}: format must be {FORMAT!r}, got {md.get('format')!r:.40}")
    if md.get("version") != str(VERSION):
        raise CaseFileError(f"{where}: unsupported format version {md.get('version')!r:.40} (expected {VERSION})")
    names = list(schema.names)
    missing = [c for c in COLUMNS if c not in names]
    if missing:
        raise CaseFileError(f"{where}: missing columns {missing}")
    extra = [c for c in names if c not in COLUMNS]
    if extra:
        raise CaseFileError(f"{where}: unknown columns {extra[:5]}")
    if len(set(names)) != len(names):
        raise CaseFileError(f"{where}: repeated columns")
    try:
        saved_cases = int(md["max_cases"])
        saved_size = int(md["max_size"])
    except (KeyError, ValueError):
        raise CaseFileError(f"{where}: max_cases / max_size missing from its metadata") from None
    for name, v in (("max_cases", saved_cases), ("max_size", saved_size)):
        if not 1 <= v <= MAX_SIZE_LIMIT:
            raise CaseFileError(f"{where}: {name} {v} in its metadata is outside [1, {MAX_SIZE_LIMIT}]")
    mc = max_cases or saved_cases
    ms = max_size or saved_size
    if num_rows > mc * ms:
        raise CaseFileError(f"{where}: holds {num_rows} associations, more than max_cases x max_size={mc * ms}")
    return {"where": where, "max_cases": mc, "max_size": ms}


def load_library(path: str | Path, max_cases: int | None = None, max_size: int | None = None) -> Library:
    """Load and check a case library; raises CaseFileError naming the problem.

    With ``max_cases`` / ``max_size`` given, the arrays are sized for them (a
    library may start a learner with more room than it was saved with).

    Checked: first its footer (``check_library_footer``: a readable Parquet
    file, read with pyarrow only, never pickle or the pandas metadata; ``format``
    / ``version`` / ``max_cases`` / ``max_size`` in its schema metadata, exactly
    the format's columns, and no more rows than max_cases x max_size), then its
    rows: integer or floating types and no nulls, finite values in [0, 1], case
    ids 0..n-1 and positions 0..l-1 without gaps or repeats, non-negative
    statistics, and the library fitting max_cases x max_size.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    footer = check_library_footer(path, max_cases, max_size)
    where, mc, ms = footer["where"], footer["max_cases"], footer["max_size"]
    try:
        table = pq.read_table(Path(path))
    except Exception as exc:  # pyarrow raises ArrowInvalid, OSError, ArrowTypeError, MemoryError... on bad bytes
        detail = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise CaseFileError(f"{where}: not a readable Parquet file ({detail})") from None
    cols = {}
    for name in COLUMNS:
        col = table.column(name)
        if col.null_count:
            raise CaseFileError(f"{where}: column {name} has missing values")
        t = col.type
        if name in INT_COLUMNS and not pa.types.is_integer(t):
            raise CaseFileError(f"{where}: column {name} must hold integers, not {t}")
        if name in FLOAT_COLUMNS and not (pa.types.is_floating(t) or pa.types.is_integer(t)):
            raise CaseFileError(f"{where}: column {name} must hold numbers, not {t}")
        try:
            arr = col.to_numpy()
        except Exception as exc:
            raise CaseFileError(f"{where}: column {name} cannot be read ({type(exc).__name__})") from None
        cols[name] = arr.astype(np.int64) if name in INT_COLUMNS else arr.astype(np.float64)
    case = cols["case"]
    pos = cols["position"]
    values = np.stack([cols[n] for n in VALUE_NAMES], axis=1) if len(case) else np.zeros((0, N_VALUES))
    stats_cols = np.stack([cols[n] for n in ("sm_mean", "sm_var", "pred_mean", "pred_var")], axis=1) \
        if len(case) else np.zeros((0, 4))
    if not np.all(np.isfinite(values)) or not np.all(np.isfinite(stats_cols)):
        raise CaseFileError(f"{where}: NaN or infinite values")
    if values.size and (values.min() < 0.0 or values.max() > 1.0):
        raise CaseFileError(f"{where}: values must be normalised to [0, 1]")
    if len(case) and (case.min() < 0 or pos.min() < 0):
        raise CaseFileError(f"{where}: negative case or position numbers")
    if len(case) and (cols["used"].min() < 0 or cols["pred_used"].min() < 0):
        raise CaseFileError(f"{where}: negative use counts")
    if stats_cols.size and (stats_cols[:, 1].min() < 0 or stats_cols[:, 3].min() < 0):
        raise CaseFileError(f"{where}: negative variances")
    n_cases = int(case.max()) + 1 if len(case) else 0
    if n_cases > mc:
        raise CaseFileError(f"{where}: holds {n_cases} cases, more than max_cases={mc}")
    if len(case) > mc * ms:
        raise CaseFileError(f"{where}: holds {len(case)} associations, more than max_cases x max_size={mc * ms}")
    lib = new_library(mc, ms)
    order_all = np.lexsort((pos, case))
    case_s, pos_s = case[order_all], pos[order_all]
    bounds = np.searchsorted(case_s, np.arange(n_cases + 1))
    for n in range(n_cases):
        lo, hi = int(bounds[n]), int(bounds[n + 1])
        length = hi - lo
        if length == 0 or not np.array_equal(pos_s[lo:hi], np.arange(length)):
            raise CaseFileError(f"{where}: case {n} has missing or repeated positions")
        if length > ms:
            raise CaseFileError(f"{where}: case {n} has {length} associations, more than max_size={ms}")
        rows = order_all[lo:hi]
        lib.cases[n, :length] = values[rows]
        lib.lengths[n] = length
        first = rows[0]
        lib.stats[n] = stats_cols[first]
        lib.used[n] = [cols["used"][first], cols["pred_used"][first]]
    lib.meta[0] = n_cases
    return lib


def summarise(lib: Library) -> list[dict]:
    """One dict per case: length, uses, SM statistics, mean recommended parameters."""
    rows = []
    for n in range(lib.n_cases):
        length = int(lib.lengths[n])
        vals = lib.cases[n, :length]
        rows.append({
            "case": n, "length": length, "used": int(lib.used[n, 0]),
            "sm_mean": float(lib.stats[n, 0]), "sm_std": math.sqrt(max(0.0, float(lib.stats[n, 1]))),
            **{f"mean_{name}": float(vals[:, d].mean()) for d, name in enumerate(VALUE_NAMES)},
        })
    return rows
