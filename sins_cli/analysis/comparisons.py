"""One comparison of a claim test: a statistic of two systems on the same worlds, its CI and verdict.

A comparison is a difference or a ratio of means of two systems, or one system's mean, with
the seeded paired bootstrap CI of ``sins_cli.analysis.bootstrap``, tested against a margin
by ``sins_cli.analysis.verdicts.verdict`` (sections 3.2-3.4 state every claim this way).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from sins_cli.analysis import formatting
from sins_cli.analysis.bootstrap import paired_bootstrap
from sins_cli.analysis.verdicts import criterion, verdict
from sins_cli.analysis.worlds import aligned


@dataclass(frozen=True)
class Comparison:
    """One bootstrap comparison and its verdict."""

    label: str
    statistic: str  # difference | ratio | mean | worlds
    estimate: float
    lo: float
    hi: float
    criterion: str
    verdict: str
    unit: str
    kind: str = "pp"  # how to print it: pp, ratio, pct, steps, worlds, n


def describe(c: Comparison) -> str:
    """e.g. 'c15 solved, sins - static15: +0.50 pp [-1.00, +2.00]'."""
    u = formatting.UNITS.get(c.kind, "")
    return (f"{c.label}: {formatting.of_kind(c.estimate, c.kind)}{u} "
            f"[{formatting.of_kind(c.lo, c.kind)}, {formatting.of_kind(c.hi, c.kind)}]")


def compare(label: str, a: pd.DataFrame, b: pd.DataFrame | None, statistic: str, test: str, margin: float,
            kind: str) -> Comparison:
    """Bootstrap one statistic of two replications x worlds matrices (b None: a's mean) and test it
    against ``margin`` (test = 'above' or 'below')."""
    x, y = aligned(a, a if b is None else b)
    est, lo, hi, unit = paired_bootstrap(x, None if b is None else y, statistic, label)
    return Comparison(label, statistic, est, lo, hi, criterion(margin, test), verdict(lo, hi, margin, test), unit,
                      kind)


def replication_compare(label: str, values, statistic: str, test: str, margin: float, kind: str) -> Comparison:
    """Bootstrap the mean over replications of a per-replication statistic of a learning curve and test it
    against margin. World order matters here, so worlds cannot be resampled: one replication is inconclusive."""
    v = np.asarray(values, dtype=float)
    est, lo, hi, unit = paired_bootstrap(v, None, "mean", label)
    if len(v) < 2:
        unit = "needs >= 2 replications (world order cannot be resampled)"
    return Comparison(label, statistic, est, lo, hi, criterion(margin, test), verdict(lo, hi, margin, test), unit,
                      kind)
