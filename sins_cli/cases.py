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

from .perception import N_VALUES

FORMAT = "sins-cases"
VERSION = 1
VALUE_NAMES = ("obstacle_density", "absolute_motion", "relative_motion", "motion_towards_goal",
               "obstacle_gain", "goal_gain", "noise_gain", "noise_persistence")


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

    @property
    def n_cases(self) -> int:
        return int(self.meta[0])

    @property
    def max_cases(self) -> int:
        return int(self.cases.shape[0])

    @property
    def max_size(self) -> int:
        return int(self.cases.shape[1])


def new_library(max_cases: int, max_size: int) -> Library:
    """An empty library: SINS starts with no cases (section 2.4.4)."""
    return Library(np.zeros((max_cases, max_size, N_VALUES)), np.zeros(max_cases, dtype=np.int64),
                   np.zeros(1, dtype=np.int64), np.zeros((max_cases, 4)), np.zeros((max_cases, 2), dtype=np.int64),
                   np.zeros((max_size, N_VALUES)))


def library_table(lib: Library):
    import pyarrow as pa

    cols = {name: [] for name in ("case", "position", *VALUE_NAMES, "sm_mean", "sm_var", "used", "pred_mean",
                                  "pred_var", "pred_used")}
    for n in range(lib.n_cases):
        for q in range(int(lib.lengths[n])):
            cols["case"].append(n)
            cols["position"].append(q)
            for d, name in enumerate(VALUE_NAMES):
                cols[name].append(float(lib.cases[n, q, d]))
            cols["sm_mean"].append(float(lib.stats[n, 0]))
            cols["sm_var"].append(float(lib.stats[n, 1]))
            cols["used"].append(int(lib.used[n, 0]))
            cols["pred_mean"].append(float(lib.stats[n, 2]))
            cols["pred_var"].append(float(lib.stats[n, 3]))
            cols["pred_used"].append(int(lib.used[n, 1]))
    table = pa.table({k: pa.array(v, type=pa.int64() if k in ("case", "position", "used", "pred_used")
                                  else pa.float64()) for k, v in cols.items()})
    meta = {"format": FORMAT, "version": str(VERSION), "max_cases": str(lib.max_cases),
            "max_size": str(lib.max_size)}
    return table.replace_schema_metadata({k.encode(): v.encode() for k, v in meta.items()})


def save_library(lib: Library, path: str | Path, extra_meta: dict | None = None) -> None:
    """Write a library atomically (temporary file, then rename)."""
    import os

    import pyarrow.parquet as pq

    table = library_table(lib)
    if extra_meta:
        md = dict(table.schema.metadata)
        md[b"provenance"] = json.dumps(extra_meta, sort_keys=True).encode()
        table = table.replace_schema_metadata(md)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name("." + path.name + ".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def load_library(path: str | Path, max_cases: int | None = None, max_size: int | None = None) -> Library:
    """Load and check a case library; raises CaseFileError naming the problem.

    With ``max_cases`` / ``max_size`` given, the arrays are sized for them (a
    library may start a learner with more room than it was saved with).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    p = Path(path)
    if not p.is_file():
        raise CaseFileError(f"case library {str(p)!r} does not exist")
    try:
        table = pq.read_table(p)
    except (pa.ArrowInvalid, OSError) as exc:
        raise CaseFileError(f"case library {str(p)!r} is not a readable Parquet file: {exc}") from None
    md = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
    if md.get("format") != FORMAT:
        raise CaseFileError(f"case library {str(p)!r}: format must be {FORMAT!r}, got {md.get('format')!r}")
    if md.get("version") != str(VERSION):
        raise CaseFileError(f"case library {str(p)!r}: unsupported format version {md.get('version')!r}")
    need = ("case", "position", *VALUE_NAMES, "sm_mean", "sm_var", "used", "pred_mean", "pred_var", "pred_used")
    missing = [c for c in need if c not in table.column_names]
    if missing:
        raise CaseFileError(f"case library {str(p)!r}: missing columns {missing}")
    try:
        saved_cases = int(md["max_cases"])
        saved_size = int(md["max_size"])
    except (KeyError, ValueError):
        raise CaseFileError(f"case library {str(p)!r}: max_cases / max_size missing from its metadata") from None
    df = table.to_pandas()
    case = df["case"].to_numpy()
    pos = df["position"].to_numpy()
    values = df[list(VALUE_NAMES)].to_numpy(dtype=float)
    if not np.all(np.isfinite(values)) or not np.all(np.isfinite(df[["sm_mean", "sm_var", "pred_mean", "pred_var"]]
                                                                     .to_numpy(dtype=float))):
        raise CaseFileError(f"case library {str(p)!r}: NaN or infinite values")
    if values.size and (values.min() < 0.0 or values.max() > 1.0):
        raise CaseFileError(f"case library {str(p)!r}: values must be normalised to [0, 1]")
    n_cases = int(case.max()) + 1 if len(case) else 0
    mc = max_cases or saved_cases
    ms = max_size or saved_size
    if n_cases > mc:
        raise CaseFileError(f"case library {str(p)!r} holds {n_cases} cases, more than max_cases={mc}")
    lib = new_library(mc, ms)
    for n in range(n_cases):
        sel = np.where(case == n)[0]
        positions = pos[sel]
        if len(sel) == 0 or sorted(positions.tolist()) != list(range(len(sel))):
            raise CaseFileError(f"case library {str(p)!r}: case {n} has missing or repeated positions")
        if len(sel) > ms:
            raise CaseFileError(f"case library {str(p)!r}: case {n} has {len(sel)} associations, more than "
                                f"max_size={ms}")
        order = sel[np.argsort(positions)]
        lib.cases[n, : len(sel)] = values[order]
        lib.lengths[n] = len(sel)
        first = sel[0]
        lib.stats[n] = [df["sm_mean"].iat[first], df["sm_var"].iat[first], df["pred_mean"].iat[first],
                        df["pred_var"].iat[first]]
        lib.used[n] = [df["used"].iat[first], df["pred_used"].iat[first]]
        if lib.stats[n, 1] < 0 or lib.stats[n, 3] < 0 or lib.used[n].min() < 0:
            raise CaseFileError(f"case library {str(p)!r}: case {n} has negative statistics")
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
