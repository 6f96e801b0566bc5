"""Per-replication estimators and their paired comparisons, for the report beyond the paper.

Besides the paper's estimators (section 3.1) these read the true shortest path of each
world (``shortest_distance``; inf when the goal is enclosed): percent solved of the
solvable worlds and actual / shortest distance. A comparison A - B is the mean over
replications of the per-replication difference, with the seeded paired bootstrap of
``sins_cli.analysis.bootstrap`` over replications and the two-sided verdict of
``sins_cli.analysis.verdicts.direction_verdict``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from sins_cli.analysis.bootstrap import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, paired_bootstrap
from sins_cli.analysis.verdicts import direction_verdict

# per-replication estimates: name -> (label, +1 if higher is better else -1, decimals)
METRICS = {
    "solved": ("solved %", +1, 1),
    "solvable_solved": ("solved % of solvable", +1, 1),
    "steps": ("steps", -1, 1),
    "collisions": ("virtual collisions", -1, 2),
    "ratio_euclid": ("actual/Euclidean", -1, 3),
    "ratio_shortest": ("actual/shortest", -1, 3),
}
VERDICT_METRICS = ("solved", "steps", "collisions", "ratio_shortest")


def rep_stats(rows: pd.DataFrame) -> pd.DataFrame:
    """Per replication: the estimators compared here (index: replication). Path ratios are over the
    solved worlds (actual/shortest over the solved, solvable ones)."""
    out = {}
    for rep, g in rows.groupby("replication", sort=True):
        solved = g["solved"].astype(bool)
        finite = np.isfinite(g["shortest_distance"].astype(float)) if "shortest_distance" in g else solved & False
        out[int(rep)] = {
            "solved": 100.0 * solved.mean(),
            "solvable_solved": 100.0 * solved[finite].mean() if finite.any() else float("nan"),
            "steps": g["steps"].mean(),
            "collisions": g["virtual_collisions"].mean(),
            "ratio_euclid": g.loc[solved, "actual_optimal_ratio"].mean() if solved.any() else float("nan"),
            "ratio_shortest": (g.loc[solved & finite, "actual_shortest_ratio"].mean() if (solved & finite).any()
                               else float("nan")),
        }
    return pd.DataFrame.from_dict(out, orient="index").sort_index()


def paired_difference(a: pd.Series, b: pd.Series, key: str, resamples: int = BOOTSTRAP_RESAMPLES,
                      seed: int = BOOTSTRAP_SEED):
    """(estimate, lo, hi, n) of mean(a - b) over the replications both have; the bootstrap CI over
    replications (NaN with fewer than 2)."""
    d = (a - b).dropna()
    if len(d) == 0:
        return float("nan"), float("nan"), float("nan"), 0
    est, lo, hi, _ = paired_bootstrap(d.to_numpy(float), None, "mean", key, resamples, seed)
    return est, lo, hi, len(d)


def compare(sa: pd.DataFrame, sb: pd.DataFrame, key: str, boot: dict, metrics=VERDICT_METRICS) -> dict:
    """metric -> (estimate, lo, hi, verdict) of A - B; boot: {'resamples', 'seed'}."""
    out = {}
    for m in metrics:
        est, lo, hi, _ = paired_difference(sa[m], sb[m], f"{key}|{m}", boot["resamples"], boot["seed"])
        out[m] = (est, lo, hi, direction_verdict(lo, hi, METRICS[m][1]))
    return out
