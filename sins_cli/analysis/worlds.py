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


def _arrays(df: pd.DataFrame) -> dict:
    """The frame's key columns as numpy arrays and its rows per point, computed once per frame and
    dropped with it (claims and controls read the same frames hundreds of times; a frame is never
    changed in place once a claim has read it)."""
    key = id(df)
    got = _ARRAYS.get(key)
    if got is None or got["ref"]() is not df:
        got = {"ref": weakref.ref(df),
               "points": {k: np.asarray(v) for k, v in df.groupby("point", sort=False, observed=True).indices.items()},
               "sequence": df["sequence"].to_numpy(object), "replication": df["replication"].to_numpy(),
               "world_index": df["world_index"].to_numpy()}
        _ARRAYS[key] = got
        weakref.finalize(df, _ARRAYS.pop, key, None)
    return got


def _column(df: pd.DataFrame, column: str) -> np.ndarray:
    a = _arrays(df)
    key = "col:" + column
    if key not in a:
        a[key] = df[column].to_numpy(float)
    return a[key]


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
    col = _column(df, column)
    mats = []
    for p in points:
        idx = arrays["points"].get(p, np.zeros(0, dtype=np.int64))
        seq = arrays["sequence"][idx]
        idx = idx[np.isin(seq, list(sequences))]
        if len(idx) == 0:
            raise NotRun(f"no rows for {p} on {', '.join(sequences)}")
        if worlds is not None:
            idx = idx[np.asarray(worlds(pd.Series(arrays["world_index"][idx])), dtype=bool)]
        values = col[idx] * (100.0 if column == "solved" else 1.0)
        # the mean of each (replication, world) cell, by codes (a pivot table, without its cost)
        r_codes, r_uni = pd.factorize(arrays["replication"][idx], sort=True)
        # worlds in (sequence, world_index) order, by one integer key per world
        s_codes, s_uni = pd.factorize(arrays["sequence"][idx], sort=True)
        w = arrays["world_index"][idx].astype(np.int64)
        span = int(w.max()) + 1
        keys, c_codes = np.unique(s_codes.astype(np.int64) * span + w, return_inverse=True)
        columns = pd.MultiIndex.from_arrays([np.asarray(s_uni, dtype=object)[keys // span], keys % span],
                                            names=["sequence", "world_index"])
        ok = ~np.isnan(values)
        sums = np.zeros((len(r_uni), len(keys)))
        counts = np.zeros((len(r_uni), len(keys)))
        np.add.at(sums, (r_codes[ok], c_codes[ok]), values[ok])
        np.add.at(counts, (r_codes[ok], c_codes[ok]), 1.0)
        with np.errstate(invalid="ignore"):
            mean = np.where(counts > 0, sums / np.where(counts > 0, counts, 1.0), np.nan)
        mats.append(pd.DataFrame(mean, index=pd.Index(r_uni, name="replication"), columns=columns))
    return _mean_of_aligned(mats)


def _mean_of_aligned(mats: list[pd.DataFrame]) -> pd.DataFrame:
    """Mean of several replication x world matrices over their common cells."""
    if len(mats) == 1:
        return mats[0].dropna(axis=1, how="any")
    index = mats[0].index
    columns = mats[0].columns
    for m in mats[1:]:
        index = index.intersection(m.index)
        columns = columns.intersection(m.columns)
    arr = np.mean([m.loc[index, columns].to_numpy() for m in mats], axis=0)
    out = pd.DataFrame(arr, index=index, columns=columns).dropna(axis=1, how="any")
    return out


def aligned(a: pd.DataFrame, b: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Two matrices restricted to the replications and worlds they share (the pairing of a comparison)."""
    index = a.index.intersection(b.index)
    columns = a.columns.intersection(b.columns)
    if len(index) == 0 or len(columns) == 0:
        raise NotRun("the two systems share no replication and world")
    return a.loc[index, columns].to_numpy(float), b.loc[index, columns].to_numpy(float)


# --- the experiments' systems ------------------------------------------------------------------

def sins_points(df: pd.DataFrame) -> list[str]:
    """The SINS grid points of an experiment, ordered by (max_cases, max_size, control_interval)."""
    pts = [p for p in df["point"].unique() if SINS_POINT.match(str(p)) and
           SINS_POINT.match(str(p)).group("name") == SINS_NAME]
    return sorted(pts, key=lambda p: tuple(int(SINS_POINT.match(p).group(g)) for g in ("mc", "ms", "ci")))


def sins_grid(df: pd.DataFrame) -> dict:
    """point -> (max_cases, max_size, control_interval)."""
    return {p: tuple(int(SINS_POINT.match(p).group(g)) for g in ("mc", "ms", "ci")) for p in sins_points(df)}


def frozen_points(df: pd.DataFrame) -> list[str]:
    """The frozen learner's points (SINS with sins.learning=false, set 2's null control of learning)."""
    return sorted(p for p in df["point"].unique() if SINS_POINT.match(str(p)) and
                  SINS_POINT.match(str(p)).group("name") == FROZEN_NAME)


def need(data: dict, experiment: str) -> pd.DataFrame:
    """The experiment's rows; NotRun when it has none."""
    df = data.get(experiment)
    if df is None or len(df) == 0:
        raise NotRun(f"{experiment} has no results in this report")
    return df


def need_points(df: pd.DataFrame, experiment: str, points) -> None:
    have = set(df["point"].unique())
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
    for seq, g in sorted(df.groupby("sequence")):
        if np.allclose(g["clutter"].to_numpy(float), clutter):
            return str(seq)
    raise NotRun(f"no sequence at {clutter:.0%} clutter")


def switch_index(df: pd.DataFrame) -> int:
    """The first world index whose clutter differs from world 0's (set 4's switch)."""
    g = df.drop_duplicates("world_index").sort_values("world_index")
    first = float(g["clutter"].iloc[0])
    changed = g[~np.isclose(g["clutter"].to_numpy(float), first)]
    if changed.empty:
        raise NotRun("set4 has no clutter switch")
    return int(changed["world_index"].iloc[0])
