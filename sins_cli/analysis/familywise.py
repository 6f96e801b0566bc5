"""The family-wise verdict of a claim (D118): intersection-union for "holds", Holm for "does not hold".

Each comparison over two or more replications has two one-sided p-values from Student's t of its
per-replication values (``t_statistic``): ``p_hold`` against "the true value lies on the failing side of
the margin" and ``p_fail`` against "it lies on the holding side". A comparison holds when its deciding
interval lies on the holding side (a claim that needs all of them is an intersection-union test, valid
without adjustment); inside an any-of group of a claim (``UNION_GROUPS``: C5, C11) the holding p-values
are Holm-adjusted over the group. A comparison fails when its interval lies on the failing side and its
failing p-value, Holm-adjusted over all the claim's comparisons with a p-value, is below ``LEVEL``. The
claim's own combining rule then reads these verdicts. A comparison over one replication's worlds has no
p-value and keeps its interval's verdict.
"""

from __future__ import annotations

import math

import numpy as np

from sins_cli.analysis.verdicts import FAILS, HOLDS, INCONCLUSIVE, margin_of

LEVEL = 0.025  # one-sided: each side of the 95% interval
# the any-of groups of a claim's comparisons (indices in the claim's order): a group holds when one holds
UNION_GROUPS = {"C5": ((0, 1), (2, 3)), "C11": ((1, 2), (4, 5))}


def holm(p: np.ndarray) -> np.ndarray:
    """Holm's step-down adjusted p-values along the last axis (NaN entries left out of the family and
    returned NaN); the same as ``statsmodels.stats.multitest.multipletests(p, method="holm")``."""
    p = np.asarray(p, float)
    flat = p.reshape(-1, p.shape[-1]) if p.ndim else p.reshape(1, 1)
    out = np.full_like(flat, np.nan)
    for r in range(flat.shape[0]):
        row = flat[r]
        ok = np.flatnonzero(~np.isnan(row))
        if not len(ok):
            continue
        order = ok[np.argsort(row[ok], kind="stable")]
        m = len(order)
        adj = np.maximum.accumulate((m - np.arange(m)) * row[order])
        out[r, order] = np.minimum(adj, 1.0)
    return out.reshape(p.shape)


def holm_many(p: np.ndarray) -> np.ndarray:
    """``holm`` over axis 1 of a draws x comparisons matrix without NaN, vectorised."""
    p = np.asarray(p, float)
    m = p.shape[1]
    order = np.argsort(p, axis=1, kind="stable")
    srt = np.take_along_axis(p, order, axis=1)
    adj = np.minimum(np.maximum.accumulate(srt * (m - np.arange(m)), axis=1), 1.0)
    out = np.empty_like(adj)
    np.put_along_axis(out, order, adj, axis=1)
    return out


def t_statistic(a, b, statistic: str) -> tuple[float, float, int]:
    """(estimate, standard error, degrees of freedom) of per-replication values (b None: a's mean):
    a difference of paired values, a ratio of means by the delta method, or a mean."""
    a = np.asarray(a, float)
    n = len(a)
    if n < 2:
        return float("nan"), float("nan"), 0
    if b is None or statistic == "mean":
        return float(a.mean()), float(a.std(ddof=1) / math.sqrt(n)), n - 1
    b = np.asarray(b, float)
    if statistic == "ratio":
        mb = b.mean()
        r = a.mean() / mb if mb != 0 else float("nan")
        return float(r), float(np.std(a - r * b, ddof=1) / math.sqrt(n) / abs(mb)) if mb != 0 else float("nan"), n - 1
    return float(a.mean() - b.mean()), float(np.std(a - b, ddof=1) / math.sqrt(n)), n - 1


def _cdf(x, df):
    """Student's t cdf (the normal one when df is 0 or inf: a pooled estimate)."""
    from scipy.special import ndtr, stdtr

    if not df or df == math.inf:
        return ndtr(x)
    return stdtr(df, x)


def p_values(est, se, df, margin: float, side: str) -> tuple:
    """(p_hold, p_fail) of estimate(s) with standard error(s) se against margin. A zero SE: 0 or 1 by the
    estimate's side (the margin itself counts as failing, as the interval rule says: 'at or below')."""
    est, se = np.asarray(est, float), np.asarray(se, float)
    sign = 1.0 if side == "above" else -1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        z = sign * (est - margin) / se
        p_hold = 1.0 - _cdf(z, df)
        p_fail = _cdf(z, df)
    zero = se == 0
    if np.any(zero):
        beyond = sign * (est - margin) > 0
        p_hold = np.where(zero, np.where(beyond, 0.0, 1.0), p_hold)
        p_fail = np.where(zero, np.where(beyond, 1.0, 0.0), p_fail)
    bad = np.isnan(est) | np.isnan(se)
    p_hold, p_fail = np.where(bad, np.nan, p_hold), np.where(bad, np.nan, p_fail)
    return (float(p_hold), float(p_fail)) if p_hold.ndim == 0 else (p_hold, p_fail)


def comparison_p(comp) -> tuple[float, float]:
    """(p_hold, p_fail) of a claim comparison from its per-replication values; NaN without them."""
    vals = getattr(comp, "values", ())
    if not vals or len(vals[0]) < 2:
        return float("nan"), float("nan")
    name = "mean" if vals[1] is None else comp.statistic
    est, se, df = t_statistic(vals[0], vals[1], name)
    margin, side = margin_of(comp.criterion)
    return p_values(est, se, df, margin, side)


def verdicts(cid: str, interval_verdicts, p_hold, p_fail, level: float = LEVEL) -> list[str]:
    """The family-wise verdict of each comparison (the list the claim's combining rule reads), from each
    comparison's interval verdict and its two p-values (NaN: no p-value; the interval's verdict stands)."""
    v = list(interval_verdicts)
    ph, pf = np.asarray(p_hold, float), np.asarray(p_fail, float)
    adj_fail = holm(pf) if len(pf) else pf
    hold = [x == HOLDS for x in v]
    for group in UNION_GROUPS.get(cid, ()):
        idx = [i for i in group if i < len(v) and not np.isnan(ph[i])]
        if len(idx) > 1:
            adj = holm(ph[idx])
            for i, a in zip(idx, adj):
                hold[i] = hold[i] and a < level
    out = []
    for i, x in enumerate(v):
        if hold[i]:
            out.append(HOLDS)
        elif x == FAILS and (np.isnan(pf[i]) or adj_fail[i] < level):
            out.append(FAILS)
        else:
            out.append(INCONCLUSIVE)
    return out


def familywise(cid: str, comparisons: list, combine) -> tuple[str, list, list, list, list]:
    """(claim verdict, per-comparison family-wise verdicts, p_hold, p_fail, Holm-adjusted p_fail)."""
    ps = [comparison_p(c) for c in comparisons]
    ph = np.array([p[0] for p in ps], float)
    pf = np.array([p[1] for p in ps], float)
    fw = verdicts(cid, [c.verdict for c in comparisons], ph, pf)
    adj = holm(pf) if len(pf) else pf
    return combine(fw), fw, list(ph), list(pf), list(adj)
