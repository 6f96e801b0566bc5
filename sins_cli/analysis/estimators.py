"""The six estimators of section 3.1, from per-world result rows.

- percent of worlds solved;
- average steps per world;
- average distance per world [u];
- average actual/optimal distance (optimal = the Euclidean start-goal
  distance), over all worlds like the distance (``ratio_over="all"``, the
  default: the paper's tables give distance / ratio = 40.6-40.8 in every column,
  D32) or over the solved worlds only (``ratio_over="solved"``);
- average virtual collisions per world;
- average time per world [ms]: the CPU time of the world's control loop, read inside the compiled code, from
  the timing run (``cpu_times``, D65: every system of set 1 in one process, each world's fastest repeat);
  a run's own ``time_ms`` (the wall time of simulating the world) where there is no timing run.

Worlds with a reference path (a suite's ``reference_length``, BARN's stored A* path) add a
seventh, the BARN score (``barn_scores``): success x OT / clip(AT, k x OT, 8 x OT), with OT
the reference at full speed and AT the steps taken, in [0, 1/k] (D52).

The figures use cumulative averages over the world sequence; the tables use
final values. With several replications, each estimator is computed per
replication, then summarised by its mean and a 95% confidence interval
(Student's t over replications).

How they are read (the config's ``estimators`` section) is an ``EstimatorSettings`` argument of each
function that depends on it, never state of this module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.stats import t as _student_t

ESTIMATORS = ("percent_solved", "avg_steps", "avg_distance", "avg_actual_optimal", "avg_virtual_collisions",
              "avg_time_ms")
LABELS = {
    "percent_solved": "Percentage of worlds solved",
    "avg_steps": "Average steps per world",
    "avg_distance": "Average distance per world",
    "avg_actual_optimal": "Average actual/optimal distance",
    "avg_virtual_collisions": "Average virtual collisions",
    "avg_time_ms": "Average time per world, ms",
}


RATIO_OVER = ("all", "solved")
BARN = "barn_score"
LABELS[BARN] = "BARN score (0-1/k)"


@dataclass(frozen=True)
class EstimatorSettings:
    """How the estimators are read (the config's ``estimators`` section): the actual/optimal average
    over ``all`` worlds or the ``solved`` ones (D32), the BARN score's k and whether a virtual collision
    fails a world (D52). A value passed to each function that reads it, so that a result depends on its
    arguments alone, in whichever process it is computed."""

    ratio_over: str = "all"
    barn_k: float = 2.0
    barn_collision_fails: bool = True

    def __post_init__(self):
        if self.ratio_over not in RATIO_OVER:
            raise ValueError(f"estimators.ratio_over: must be one of {', '.join(RATIO_OVER)}, "
                             f"got {self.ratio_over!r}")
        try:
            k = float(self.barn_k)
        except (TypeError, ValueError):
            k = float("nan")
        if not 0.0 < k <= 8.0:
            raise ValueError(f"estimators.barn_k: must be > 0 and <= 8, got {self.barn_k!r}")
        object.__setattr__(self, "barn_k", k)
        object.__setattr__(self, "barn_collision_fails", bool(self.barn_collision_fails))

    @classmethod
    def of(cls, section) -> EstimatorSettings:
        """The settings of a config's ``estimators`` section (ratio_over, barn_k, barn_collision_fails)."""
        return cls(str(section.ratio_over), float(section.barn_k), bool(section.barn_collision_fails))


DEFAULT_SETTINGS = EstimatorSettings()  # the config's defaults


def barn_scores(rows: pd.DataFrame, optimal_time="optimal_time", *,
                settings: EstimatorSettings = DEFAULT_SETTINGS) -> np.ndarray:
    """The BARN score of each world: success x OT / clip(AT, k x OT, 8 x OT), OT = ``optimal_time``
    (a column name, or an array: the reference path at full speed [steps]), AT = steps; success =
    solved (and no virtual collision unless ``settings.barn_collision_fails`` is false). NaN where the
    world has no finite positive reference (an enclosed goal, no reference)."""
    ot = np.asarray(rows[optimal_time] if isinstance(optimal_time, str) else optimal_time, dtype=float)
    at = rows["steps"].to_numpy(dtype=float)
    success = rows["solved"].to_numpy(dtype=bool)
    if settings.barn_collision_fails:
        success = success & (rows["virtual_collisions"].to_numpy() == 0)
    valid = np.isfinite(ot) & (ot > 0)
    safe = np.where(valid, ot, 1.0)
    score = np.where(success, safe / np.clip(at, settings.barn_k * safe, 8.0 * safe), 0.0)
    return np.where(valid, score, np.nan)


def has_reference(rows: pd.DataFrame) -> bool:
    """Whether the worlds carry a reference path, so the BARN score is defined."""
    return "optimal_time" in rows.columns and bool(np.isfinite(rows["optimal_time"].to_numpy(dtype=float)).any())


def estimators_of(rows: pd.DataFrame, *, settings: EstimatorSettings = DEFAULT_SETTINGS) -> dict:
    """The six final estimators of one group of worlds (and the BARN score with a reference)."""
    solved = rows["solved"].astype(bool)
    if settings.ratio_over == "all":
        ratio = rows["actual_optimal_ratio"].mean()
    else:
        ratio = rows.loc[solved, "actual_optimal_ratio"].mean() if solved.any() else float("nan")
    extra = {}
    if has_reference(rows):
        scores = barn_scores(rows, settings=settings)
        extra[BARN] = float(np.nanmean(scores)) if np.isfinite(scores).any() else float("nan")
    return {
        "percent_solved": 100.0 * solved.mean(),
        "avg_steps": rows["steps"].mean(),
        "avg_distance": rows["distance"].mean(),
        "avg_actual_optimal": ratio,
        "avg_virtual_collisions": rows["virtual_collisions"].mean(),
        "avg_time_ms": rows["time_ms"].mean(),
        **extra,
    }


# the columns ``estimators_of`` reads: a group is split off with these alone (its key columns, strings, are not)
ESTIMATOR_COLUMNS = ("solved", "actual_optimal_ratio", "steps", "distance", "virtual_collisions", "time_ms",
                     "optimal_time")


def per_replication(df: pd.DataFrame, keys=("experiment", "sequence", "point"), *,
                    settings: EstimatorSettings = DEFAULT_SETTINGS) -> pd.DataFrame:
    """One row per (keys, replication) with the six estimators."""
    keys = [k for k in keys if k in df.columns]
    by = list(keys) + ["replication"]
    values = df[[c for c in ESTIMATOR_COLUMNS if c in df.columns]]
    out = []
    for key, group in values.groupby([df[k] for k in by], sort=True):
        out.append({**dict(zip(by, key)), **estimators_of(group, settings=settings)})
    return pd.DataFrame(out)


# the timing run's CPU time per world (``run.timing``, D65): one row per (point, sequence, replication, world, repeat)
CPU_COLUMN = "cpu_ms"
TIME_KEYS = ["point", "sequence", "replication", "world_index"]


def fastest_repeat(timing: pd.DataFrame, column: str = CPU_COLUMN) -> pd.DataFrame:
    """One row per (point, sequence, replication, world) of the timing run: the world's fastest repeat of
    ``column`` (an interruption only ever adds time, D26) and its clutter."""
    return timing.groupby(TIME_KEYS, sort=True, observed=True).agg(
        **{column: (column, "min"), "clutter": ("clutter", "first")}).reset_index()


def cpu_times(timing: pd.DataFrame) -> pd.DataFrame:
    """The timing run's rows as world rows whose ``time_ms`` is the world's CPU time (its fastest repeat), the
    rows every time estimator reads (Tables 2-3's time column, C12's time, C10)."""
    fast = fastest_repeat(timing)
    return fast.rename(columns={CPU_COLUMN: "time_ms"})


def cpu_time_per_replication(timing: pd.DataFrame, sequence: str) -> pd.DataFrame:
    """Per (point, replication) of one sequence of the timing run: ``avg_time_ms``, the mean CPU time per world."""
    rows = cpu_times(timing)
    rows = rows[rows["sequence"] == sequence]
    return rows.groupby(["point", "replication"], sort=True)["time_ms"].mean().rename("avg_time_ms").reset_index()


def t_quantile(df_: int) -> float:
    """The 97.5% quantile of Student's t with df_ degrees of freedom (exact, scipy.stats.t)."""
    return float(_student_t.ppf(0.975, df_))


def mean_ci(values) -> tuple[float, float]:
    """(mean, half-width of the 95% CI) over replications; half-width NaN with one value."""
    v = np.asarray([x for x in values if not (isinstance(x, float) and math.isnan(x))], dtype=float)
    if len(v) == 0:
        return float("nan"), float("nan")
    if len(v) == 1:
        return float(v[0]), float("nan")
    return float(v.mean()), float(t_quantile(len(v) - 1) * v.std(ddof=1) / math.sqrt(len(v)))


def final_table(df: pd.DataFrame, *, settings: EstimatorSettings = DEFAULT_SETTINGS) -> pd.DataFrame:
    """Per (sequence, point): each estimator's mean over replications (and its CI)."""
    reps = per_replication(df, settings=settings)
    rows = []
    for (seq, point), g in reps.groupby(["sequence", "point"], sort=True):
        row = {"sequence": seq, "system": point, "replications": len(g)}
        for e in ESTIMATORS + ((BARN,) if BARN in g.columns else ()):
            m, h = mean_ci(g[e])
            row[e] = m
            if len(g) > 1:
                row[e + "_ci"] = h
        rows.append(row)
    return pd.DataFrame(rows)


def cumulative(df: pd.DataFrame, estimator: str, *, settings: EstimatorSettings = DEFAULT_SETTINGS) -> pd.DataFrame:
    """Cumulative average of an estimator over the world sequence, per replication.

    Returns columns point, sequence, replication, world_index, value: the groups (sequence, point,
    replication) in sorted order, each in world order. One sort of the rows, then one cumulative sum per
    group over plain arrays (the same sums, in the same order, as a group at a time).
    """
    if not len(df):
        return pd.DataFrame()
    codes = [pd.factorize(df[k], sort=True)[0] for k in ("sequence", "point", "replication")]
    world = df["world_index"].to_numpy()
    order = np.lexsort((world, codes[2], codes[1], codes[0]))
    keys = np.stack([c[order] for c in codes])
    starts = np.flatnonzero(np.r_[True, (keys[:, 1:] != keys[:, :-1]).any(axis=0)])
    ends = np.r_[starts[1:], len(order)]
    column = {"avg_steps": "steps", "avg_distance": "distance", "avg_virtual_collisions": "virtual_collisions",
              "avg_time_ms": "time_ms"}
    solved = df["solved"].to_numpy()[order].astype(bool) if estimator in ("percent_solved", "avg_actual_optimal") \
        else None
    if estimator == "percent_solved":
        x = solved.astype(float)
    elif estimator == "avg_actual_optimal":
        x = df["actual_optimal_ratio"].to_numpy()[order].astype(float)
    else:
        x = df[column[estimator]].to_numpy()[order].astype(float)
    value = np.empty(len(order))
    for a, b in zip(starts, ends):
        n = np.arange(1, b - a + 1)
        if estimator == "percent_solved":
            value[a:b] = 100.0 * np.cumsum(x[a:b]) / n
        elif estimator == "avg_actual_optimal" and settings.ratio_over != "all":
            s = solved[a:b]
            num = np.cumsum(np.where(s, x[a:b], 0.0))
            den = np.cumsum(s.astype(float))
            with np.errstate(invalid="ignore", divide="ignore"):
                value[a:b] = np.where(den > 0, num / np.maximum(den, 1), np.nan)
        else:
            value[a:b] = np.cumsum(x[a:b]) / n
    return pd.DataFrame({"sequence": df["sequence"].to_numpy()[order], "point": df["point"].to_numpy()[order],
                         "replication": df["replication"].to_numpy()[order], "world_index": world[order],
                         "value": value})
