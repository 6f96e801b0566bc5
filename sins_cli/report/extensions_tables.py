"""The rows of the report beyond the paper: each beyond_* experiment's results, labelled per system,
and the cells of its tables (mean ± 95% CI over replications; paired differences with verdicts).

Reads only the Parquet results (``sins_cli.run.store``); the statistics are
``sins_cli.analysis.replications``.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from sins_cli.analysis import formatting
from sins_cli.analysis.estimators import mean_ci
from sins_cli.analysis.replications import METRICS, VERDICT_METRICS, compare, rep_stats
from sins_cli.run.store import read_metrics

SINS_LABEL = "sins"
TRANSFER_ORDER = ("scratch", "frozen_from15", "frozen_from50", "warm_from15", "warm_from50")
UNSEEN_TITLES = {"beyond_unseen_c30": "30% clutter (default geometry)",
                 "beyond_unseen_large": "100 x 100 world, start-goal 80 u",
                 "beyond_unseen_small": "obstacle radii 1-3 u"}
TABLE_METRICS = ("solved", "steps", "collisions", "ratio_shortest")


def _label_points(df: pd.DataFrame, mapping) -> pd.DataFrame:
    """Add a 'label' column: the system name, the SINS point as 'sins', or mapping(point)."""
    df = df.copy()
    df["label"] = [mapping(p) if mapping else (SINS_LABEL if s == "sins" else p)
                   for p, s in zip(df["point"], df["system"])]
    return df


def load(results_dir) -> dict[str, pd.DataFrame]:
    """Every beyond_* experiment's rows, with a 'label' per system."""
    root = Path(results_dir) / "metrics"
    out = {}
    for d in sorted(root.glob("experiment=beyond_*")):
        name = d.name.split("=", 1)[1]
        df = read_metrics(results_dir, name)
        if df.empty:
            continue
        if name.endswith("_best"):
            df = _label_points(df, lambda p: {"static15": "static-best15", "static50": "static-best50"}.get(p, p))
        else:
            df = _label_points(df, None)
        out[name] = df
    return out


def stats_of(df: pd.DataFrame, sequence: str, label: str) -> pd.DataFrame | None:
    """One system's per-replication estimates on one sequence (None without rows)."""
    rows = df[(df["sequence"] == sequence) & (df["label"] == label)]
    return None if rows.empty else rep_stats(rows)


def sequences(df: pd.DataFrame) -> list[str]:
    return sorted(df["sequence"].unique())


def cell(values, dec: int) -> str:
    """mean ± 95% CI half-width over replications."""
    m, h = mean_ci(list(values))
    return formatting.mean_ci(m, h, dec)


def diff_cell(c, dec: int) -> str:
    """A paired difference: '+1.0 [+0.5, +2.0] **better**' (no CI: '+1.0 (n/a)')."""
    est, lo, hi, v = c
    if formatting.missing(lo):
        return f"{formatting.number(est, dec)} ({v})"
    return f"{formatting.interval(est, lo, hi, dec)} **{v}**"


def header(first: str, metrics=TABLE_METRICS) -> list[str]:
    return [first] + [METRICS[m][0] for m in metrics]


def stats_rows(entries: list[tuple[str, pd.DataFrame]], metrics) -> list[list[str]]:
    """One row per system: mean ± CI of each metric."""
    return [[name] + [cell(s[m], METRICS[m][2]) for m in metrics] for name, s in entries if s is not None]


def verdict_rows(pairs, boot, metrics=VERDICT_METRICS) -> list[list[str]]:
    """One row per (label, A, B, key) pair: the paired difference A - B of each metric with its verdict."""
    rows = []
    for label, sa, sb, key in pairs:
        if sa is None or sb is None:
            continue
        c = compare(sa, sb, key, boot, metrics)
        rows.append([label] + [diff_cell(c[m], METRICS[m][2]) for m in metrics])
    return rows


def verdict_of(sa, sb, key, boot, metric):
    """(estimate, lo, hi, verdict) of one metric's A - B, or None when a side is missing."""
    if sa is None or sb is None:
        return None
    return compare(sa, sb, key, boot, (metric,))[metric]
