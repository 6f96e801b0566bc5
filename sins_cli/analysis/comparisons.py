"""One comparison of a claim test: a statistic of two systems on the same worlds, its CI and verdict.

A comparison is a difference or a ratio of means of two systems, or one system's mean, with
the seeded paired bootstrap CI of ``sins_cli.analysis.bootstrap``, tested against a margin
by ``sins_cli.analysis.verdicts.verdict`` (sections 3.2-3.4 state every claim this way).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from sins_cli.analysis import formatting
from sins_cli.analysis.bootstrap import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, paired_bootstrap, percentile_ci, statistic
from sins_cli.analysis.intervals import METHODS, _indices, _intervals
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
    # every method's interval over replications, (method, lo, hi) in METHODS' order (empty with one
    # replication: the worlds' percentile bootstrap is the only interval), and the method lo/hi/verdict are of
    intervals: tuple = ()
    method: str = "percentile"
    # the per-replication values compared (a, b; b None for a mean): the simulated nulls are built from them
    values: tuple = ()
    # D118: the one-sided p-values from Student's t (NaN over one replication's worlds), the failing one
    # Holm-adjusted over the claim, and the comparison's family-wise verdict (what the claim's rule reads)
    p_hold: float = float("nan")
    p_fail: float = float("nan")
    p_fail_holm: float = float("nan")
    familywise: str = ""

    def interval(self, method: str) -> tuple[float, float]:
        """(lo, hi) of one method (the decided interval when that method was not computed)."""
        for m, lo, hi in self.intervals:
            if m == method:
                return lo, hi
        return self.lo, self.hi


def decided_by(c: Comparison, method: str) -> Comparison:
    """The comparison with its interval and verdict from ``method`` (unchanged without intervals over
    replications, or when it is already that method's)."""
    if not c.intervals or method == c.method:
        return c
    if method not in METHODS:
        raise ValueError(f"method: one of {', '.join(METHODS)}, got {method!r}")
    from sins_cli.analysis.verdicts import margin_of

    lo, hi = c.interval(method)
    margin, side = margin_of(c.criterion)
    return replace(c, lo=lo, hi=hi, verdict=verdict(lo, hi, margin, side), method=method)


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
    est, lo, hi, unit, boot = _paired_bootstrap(x, None if b is None else y, statistic, label)
    return Comparison(label, statistic, est, lo, hi, criterion(margin, test), verdict(lo, hi, margin, test), unit,
                      kind, *_over_replications(x, None if b is None else y, statistic, label, boot))


def _paired_bootstrap(a, b, name: str, key: str):
    """``bootstrap.paired_bootstrap`` (the same steps), its indices over two or more replications drawn once
    per comparison (``intervals`` draws the same ones); over worlds, or with one value, it is called."""
    a = np.asarray(a, dtype=float)
    b = a if b is None else np.asarray(b, dtype=float)
    if a.ndim == 1:
        a, b = a[:, None], b[:, None]
    n_rep = a.shape[0]
    if n_rep < 2:
        return (*paired_bootstrap(a, b, name, key), None)
    est = float(statistic(name, np.float64(a.mean()), np.float64(b.mean())))
    ma, mb = a.mean(axis=1), b.mean(axis=1)
    idx = _indices(n_rep, key, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED)
    boot = statistic(name, ma[idx].mean(axis=1), mb[idx].mean(axis=1))
    lo, hi = percentile_ci(boot)
    return est, lo, hi, f"replications (n={n_rep})", np.asarray(boot, float)


def _over_replications(x, y, statistic: str, label: str, boot=None) -> tuple:
    """(intervals, method, values) of replications x worlds matrices (nothing with one replication)."""
    x = np.asarray(x, float)
    if x.ndim == 1:
        ma, mb = x, (None if y is None else np.asarray(y, float))
    else:
        if x.shape[0] < 2:
            return (), "percentile", ()
        ma, mb = x.mean(axis=1), (None if y is None else np.asarray(y, float).mean(axis=1))
    if len(ma) < 2:
        return (), "percentile", ()
    got = _intervals(ma, mb, statistic, label, boot=boot)  # boot: the bootstrap of these means, if drawn
    return tuple((m, *got[m]) for m in METHODS), "percentile", (ma, mb)


def replication_compare(label: str, values, statistic: str, test: str, margin: float, kind: str) -> Comparison:
    """Bootstrap the mean over replications of a per-replication statistic of a learning curve and test it
    against margin. World order matters here, so worlds cannot be resampled: one replication is inconclusive."""
    v = np.asarray(values, dtype=float)
    est, lo, hi, unit, boot = _paired_bootstrap(v, None, "mean", label)
    if len(v) < 2:
        unit = "needs >= 2 replications (world order cannot be resampled)"
    return Comparison(label, statistic, est, lo, hi, criterion(margin, test), verdict(lo, hi, margin, test), unit,
                      kind, *_over_replications(v, None, "mean", label, boot))
