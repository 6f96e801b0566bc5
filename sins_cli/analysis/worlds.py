"""The result rows a claim reads: replications x worlds matrices of one per-world quantity.

Every claim test (sections 3.2-3.4) compares systems on the same worlds. ``world_matrix``
turns the per-world rows (``sins_cli.run.store.read_metrics``) of some grid points into a
replications x worlds matrix (worlds keyed by sequence and world index), and the helpers
below name the experiments' systems: the four baselines of Tables 2-3 and the SINS grid
points ``sins-mc<max_cases>-ms<max_size>-ci<control_interval>`` of sets 1-4.
"""

from __future__ import annotations

import re
import weakref

import numpy as np
import pandas as pd

STATICS = ("static15", "static50", "staticH")
BASELINES = STATICS + ("random",)
SINS_POINT = re.compile(r"^(?P<name>.+)-mc(?P<mc>\d+)-ms(?P<ms>\d+)-ci(?P<ci>\d+)$")
SINS_NAME = "sins"  # the paper's SINS; other SINS-kind systems (sins_frozen) are controls, not grid points
FROZEN_NAME = "sins_frozen"


class NotRun(Exception):
    """The experiment or a system a claim needs is not in the results."""


# --- data access -------------------------------------------------------------------------------

_ARRAYS: dict[int, dict] = {}
# the replication and world indexes of the matrices, by content (immutable, so shared: two matrices of the same
# worlds hold the same index objects, and their alignment is a check of identity)
_INDEXES: dict = {}


def _arrays(df: pd.DataFrame) -> dict:
    """The frame's key columns as numpy arrays and its rows per point, computed once per frame and
    dropped with it (claims and controls read the same frames hundreds of times; a frame is never
    changed in place once a claim has read it)."""
    key = id(df)
    got = _ARRAYS.get(key)
    if got is None or got["ref"]() is not df:
        point = df["point"]
        if isinstance(point.dtype, pd.CategoricalDtype):
            points = {k: np.asarray(v) for k, v in df.groupby("point", sort=False, observed=True).indices.items()}
        else:  # the rows of each point in ascending order, as groupby's indices (without its cost)
            codes, uniques = pd.factorize(point.to_numpy(object))
            order = np.argsort(codes, kind="stable")
            points, lo = {}, int((codes < 0).sum())
            for u, n in zip(uniques, np.bincount(codes[codes >= 0], minlength=len(uniques))):
                points[u], lo = order[lo:lo + int(n)], lo + int(n)
        sequence = df["sequence"].to_numpy(object)
        s_codes, s_uni = pd.factorize(sequence, sort=True)
        got = {"ref": weakref.ref(df), "points": points, "sequence": sequence, "seq_codes": s_codes,
               "seq_uniques": np.asarray(s_uni, dtype=object), "replication": df["replication"].to_numpy(),
               "world_index": df["world_index"].to_numpy(), "matrices": {}, "layouts": {}}
        _ARRAYS[key] = got
        weakref.finalize(df, _ARRAYS.pop, key, None)
    return got


def _column(df: pd.DataFrame, column: str) -> np.ndarray:
    a = _arrays(df)
    key = "col:" + column
    if key not in a:
        a[key] = df[column].to_numpy(float)
    return a[key]


def _shared(key, make):
    got = _INDEXES.get(key)
    if got is None:
        if len(_INDEXES) > 4096:
            _INDEXES.clear()
        got = _INDEXES[key] = make()
    return got


def world_matrix(df: pd.DataFrame, sequences, points, column: str, worlds=None) -> pd.DataFrame:
    """Replications x worlds of one per-world quantity, averaged over ``points``.

    Worlds are keyed by (sequence, world_index); ``solved`` becomes 0/100 so its
    mean is the percentage of worlds solved. ``worlds`` optionally keeps only
    world indices for which it returns True.
    """
    if isinstance(sequences, str):
        sequences = [sequences]
    if isinstance(points, str):
        points = [points]
    arrays = _arrays(df)
    key = (tuple(sequences), tuple(points), column)
    if worlds is None and key in arrays["matrices"]:
        return _fresh(arrays["matrices"][key])
    col = _column(df, column)
    mats = []
    for p in points:
        lay = arrays["layouts"].get(key[:1] + (p,)) if worlds is None else None
        if lay is None:
            lay = _layout(arrays, sequences, p, worlds)
            if worlds is None:
                arrays["layouts"][key[:1] + (p,)] = lay
        idx, r_codes, c_codes, index, columns = lay
        values = col[idx] * (100.0 if column == "solved" else 1.0)
        # the mean of each (replication, world) cell, by codes (a pivot table, without its cost); bincount
        # adds in row order, as np.add.at does
        ok = ~np.isnan(values)
        cells = (r_codes * len(columns) + c_codes)[ok]
        shape = (len(index), len(columns))
        sums = np.bincount(cells, weights=values[ok], minlength=shape[0] * shape[1]).reshape(shape)
        counts = np.bincount(cells, minlength=shape[0] * shape[1]).reshape(shape).astype(float)
        with np.errstate(invalid="ignore"):
            mean = np.where(counts > 0, sums / np.where(counts > 0, counts, 1.0), np.nan)
        mats.append(pd.DataFrame(mean, index=index, columns=columns))
    out = _mean_of_aligned(mats)
    if worlds is None:
        arrays["matrices"][key] = out
        return _fresh(out)
    return out


def _fresh(m: pd.DataFrame) -> pd.DataFrame:
    """A copy of a kept matrix: its values copied by the constructor (laid out in memory as the matrix built
    afresh is: a mean over worlds of other strides rounds differently), its immutable index objects shared."""
    return pd.DataFrame(m.to_numpy(), index=m.index, columns=m.columns)


def _layout(arrays: dict, sequences, p: str, worlds) -> tuple:
    """(rows, replication codes, world codes, replication index, world index) of one point's rows on the
    sequences: the same for every column, so kept per frame."""
    uniques = arrays["seq_uniques"]
    wanted = np.flatnonzero(np.isin(uniques, list(sequences)))
    idx = arrays["points"].get(p, np.zeros(0, dtype=np.int64))
    idx = idx[np.isin(arrays["seq_codes"][idx], wanted)]
    if len(idx) == 0:
        raise NotRun(f"no rows for {p} on {', '.join(sequences)}")
    if worlds is not None:
        idx = idx[np.asarray(worlds(pd.Series(arrays["world_index"][idx])), dtype=bool)]
    r_uni, r_codes = np.unique(arrays["replication"][idx], return_inverse=True)
    # worlds in (sequence, world_index) order, by one integer key per world
    s_idx, s_codes = np.unique(arrays["seq_codes"][idx], return_inverse=True)
    w = arrays["world_index"][idx].astype(np.int64)
    span = int(w.max()) + 1
    keys, c_codes = np.unique(s_codes.astype(np.int64) * span + w, return_inverse=True)
    s_uni = uniques[s_idx]
    columns = _shared(("columns", tuple(s_uni), span, keys.tobytes()), lambda: pd.MultiIndex.from_arrays(
        [s_uni[keys // span], keys % span], names=["sequence", "world_index"]))
    index = _shared(("index", r_uni.dtype.str, r_uni.tobytes()), lambda: pd.Index(r_uni, name="replication"))
    return idx, r_codes, c_codes, index, columns


def _mean_of_aligned(mats: list[pd.DataFrame]) -> pd.DataFrame:
    """Mean of several replication x world matrices over their common cells."""
    if len(mats) == 1:
        m = mats[0]
        return m if not np.isnan(m.to_numpy()).any() else m.dropna(axis=1, how="any")
    index = mats[0].index
    columns = mats[0].columns
    for m in mats[1:]:
        index = index.intersection(m.index)
        columns = columns.intersection(m.columns)
    arr = np.mean([m.to_numpy() if m.index.equals(index) and m.columns.equals(columns) else
                   m.loc[index, columns].to_numpy() for m in mats], axis=0)
    out = pd.DataFrame(arr, index=index, columns=columns)
    return out if not np.isnan(arr).any() else out.dropna(axis=1, how="any")


def aligned(a: pd.DataFrame, b: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Two matrices restricted to the replications and worlds they share (the pairing of a comparison)."""
    if a.index.equals(b.index) and a.columns.equals(b.columns) and len(a.index) and len(a.columns):
        return a.to_numpy(float), b.to_numpy(float)  # the same cells in the same order: what .loc would give
    index = a.index.intersection(b.index)
    columns = a.columns.intersection(b.columns)
    if len(index) == 0 or len(columns) == 0:
        raise NotRun("the two systems share no replication and world")
    return a.loc[index, columns].to_numpy(float), b.loc[index, columns].to_numpy(float)


# --- the experiments' systems ------------------------------------------------------------------

def point_names(df: pd.DataFrame) -> list:
    """The frame's points in order of first appearance, as ``df["point"].unique()`` (its missing values left out:
    no pattern matches them)."""
    if isinstance(df["point"].dtype, pd.CategoricalDtype):
        return list(df["point"].unique())
    return list(_arrays(df)["points"])


def point_rows(df: pd.DataFrame, points) -> np.ndarray:
    """The positions of the rows of ``points`` (a point or a collection of them), ascending."""
    got = _arrays(df)["points"]
    parts = [got[p] for p in ([points] if isinstance(points, str) else points) if p in got]
    return np.sort(np.concatenate(parts)) if parts else np.zeros(0, dtype=np.int64)


def sequence_rows(df: pd.DataFrame, sequences) -> np.ndarray:
    """Whether each row's sequence is one of ``sequences`` (a boolean per row)."""
    a = _arrays(df)
    return np.isin(a["seq_codes"], np.flatnonzero(np.isin(a["seq_uniques"], list(sequences))))


def sins_points(df: pd.DataFrame) -> list[str]:
    """The SINS grid points of an experiment, ordered by (max_cases, max_size, control_interval)."""
    pts = [p for p in point_names(df) if SINS_POINT.match(str(p)) and
           SINS_POINT.match(str(p)).group("name") == SINS_NAME]
    return sorted(pts, key=lambda p: tuple(int(SINS_POINT.match(p).group(g)) for g in ("mc", "ms", "ci")))


def sins_grid(df: pd.DataFrame) -> dict:
    """point -> (max_cases, max_size, control_interval)."""
    return {p: tuple(int(SINS_POINT.match(p).group(g)) for g in ("mc", "ms", "ci")) for p in sins_points(df)}


def frozen_points(df: pd.DataFrame) -> list[str]:
    """The frozen learner's points (SINS with sins.learning=false, set 2's null control of learning)."""
    return sorted(p for p in point_names(df) if SINS_POINT.match(str(p)) and
                  SINS_POINT.match(str(p)).group("name") == FROZEN_NAME)


FORGET_NAME = "sins_forget"


def forget_points(df: pd.DataFrame) -> list[str]:
    """The points of the learner that forgets between worlds (``sins.library_across_worlds=false``, D136): C6's
    reference (D140)."""
    return sorted(p for p in point_names(df) if SINS_POINT.match(str(p)) and
                  SINS_POINT.match(str(p)).group("name") == FORGET_NAME)


def need(data: dict, experiment: str) -> pd.DataFrame:
    """The experiment's rows; NotRun when it has none."""
    df = data.get(experiment)
    if df is None or len(df) == 0:
        raise NotRun(f"{experiment} has no results in this report")
    return df


def need_points(df: pd.DataFrame, experiment: str, points) -> None:
    have = set(point_names(df))
    missing = [p for p in points if p not in have]
    if missing:
        raise NotRun(f"{experiment} lacks {', '.join(missing)}")


def set1(data: dict) -> tuple[pd.DataFrame, str]:
    """Set 1's rows (Tables 2-3) and its SINS point; NotRun without them or a baseline."""
    df = need(data, "set1")
    pts = sins_points(df)
    if not pts:
        raise NotRun("set1 has no SINS point")
    need_points(df, "set1", BASELINES)
    return df, pts[0]


def sequence_of(df: pd.DataFrame, clutter: float) -> str:
    """The sequence whose worlds all have this clutter (c15 / c50)."""
    if isinstance(df["sequence"].dtype, pd.CategoricalDtype):  # its unobserved categories are groups too
        for seq, g in sorted(df.groupby("sequence")):
            if np.allclose(g["clutter"].to_numpy(float), clutter):
                return str(seq)
        raise NotRun(f"no sequence at {clutter:.0%} clutter")
    arrays = _arrays(df)
    key = ("sequence_of", clutter)
    if key not in arrays:
        codes, col = arrays["seq_codes"], _column(df, "clutter")
        order = np.argsort(codes, kind="stable")
        bounds = np.searchsorted(codes[order], np.arange(len(arrays["seq_uniques"]) + 1))
        # the sequences in sorted order (as sorted(groupby) gives them), each with its rows' clutter
        arrays[key] = next((str(seq) for i, seq in enumerate(arrays["seq_uniques"])
                            if np.allclose(col[np.sort(order[bounds[i]:bounds[i + 1]])], clutter)), None)
    if arrays[key] is None:
        raise NotRun(f"no sequence at {clutter:.0%} clutter")
    return arrays[key]


def switch_index(df: pd.DataFrame) -> int:
    """The first world index whose clutter differs from world 0's (set 4's switch)."""
    g = df.drop_duplicates("world_index").sort_values("world_index")
    first = float(g["clutter"].iloc[0])
    changed = g[~np.isclose(g["clutter"].to_numpy(float), first)]
    if changed.empty:
        raise NotRun("set4 has no clutter switch")
    return int(changed["world_index"].iloc[0])
