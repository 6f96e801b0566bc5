"""Three intervals of a comparison over replications, and their false-difference rates on simulated nulls.

Every comparison of a claim over two or more replications gets three 95% intervals (D56):

- ``percentile``: the seeded percentile bootstrap over replications (``sins_cli.analysis.bootstrap``);
- ``bca``: the bias-corrected and accelerated bootstrap of the same resamples (jackknife acceleration
  over replications);
- ``t``: Student's t of the per-replication values: a difference from the paired differences, a ratio
  of means by the delta method (the paired values ma_i - R mb_i over mean(mb)), a mean from the values.

``null_rates`` measures each method's false-difference rate on simulated nulls: the real
per-replication pairs of a comparison with the two systems swapped in a random half of the
replications, so the pairs are exchangeable (true difference 0, true ratio 1) with the real spread.
``choose`` applies D56's rule to the rates. Everything is vectorised over nulls: the resample
indices are drawn once and their counts multiply the values.
"""

from __future__ import annotations

import functools
import math
import zlib

import numpy as np

from sins_cli.analysis.bootstrap import (BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, CONFIDENCE, percentile_ci, resample,
                                         statistic)

METHODS = ("percentile", "bca", "t")
AUTO = "auto"
RATE_BOUND = 0.075        # D56: a method whose false-difference rate is at most this may decide
PREFERENCE = ("t", "bca")  # D56: the order in which the others are tried when the percentile's rate is above
NULLS = 500                # D56: simulated nulls per comparison
NULL_SEED = 1993


def _norm_ppf(p):
    """norm.ppf without its argument checks: its special function, as ``scipy.stats.norm`` computes it
    (x 1 + 0, so -0 becomes 0 as there; NaN outside [0, 1] and -inf, inf at 0, 1 as there)."""
    from scipy.special import ndtri

    out = ndtri(p) * 1.0 + 0.0
    return out if not np.isnan(out).any() else np.where(np.isnan(out), np.nan, out)[()]  # scipy's own NaN


def _norm_cdf(x):
    """norm.cdf without its argument checks (the same special function; NaN stays NaN)."""
    from scipy.special import ndtr

    return ndtr(x)


@functools.lru_cache(maxsize=None)
def t_quantile(df_: int) -> float:
    """Student's t quantile, as ``scipy.stats.t.ppf`` computes it (its special function, x 1 + 0), without
    importing scipy.stats (seconds)."""
    from scipy.special import stdtrit

    if not df_ > 0:
        return float("nan")
    return float(stdtrit(df_, 0.5 + CONFIDENCE / 2.0) * 1.0 + 0.0)


@functools.lru_cache(maxsize=512)
def _indices(n: int, key: str, resamples: int, seed: int) -> np.ndarray:
    """``bootstrap.resample``'s indices, drawn once per comparison (the claims, their controls and the nulls
    draw the same ones again and again); read-only."""
    idx = resample(n, key, resamples, seed)
    idx.flags.writeable = False
    return idx


def _quantile_rows(sorted_stats: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Per row, the linear quantile at q (one q per row) of already sorted rows (k x resamples)."""
    m = sorted_stats.shape[1]
    pos = np.clip(q, 0.0, 1.0) * (m - 1)
    lo = np.floor(pos).astype(np.int64)
    hi = np.minimum(lo + 1, m - 1)
    frac = pos - lo
    rows = np.arange(sorted_stats.shape[0])
    return sorted_stats[rows, lo] * (1.0 - frac) + sorted_stats[rows, hi] * frac


def _stat(name: str, ma, mb):
    return statistic(name, ma, mb)


def _counts(idx: np.ndarray, n: int) -> np.ndarray:
    """resamples x n: how often each replication is drawn, over n (so counts @ values = resample means)."""
    r = idx.shape[0]
    cells = (np.repeat(np.arange(r), idx.shape[1]) * n + idx.ravel())
    return np.bincount(cells, minlength=r * n).reshape(r, n).astype(float) / n  # the counts, exact as np.add.at's


def _jackknife(a: np.ndarray, b: np.ndarray, name: str) -> np.ndarray:
    """n_rep x k leave-one-replication-out statistics."""
    n = a.shape[0]
    rest = _leave_one_out(n)  # n x (n-1): the replications kept when each is left out
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.stack([_stat(name, a[r].mean(axis=0), b[r].mean(axis=0)) for r in rest])


@functools.lru_cache(maxsize=64)
def _leave_one_out(n: int) -> tuple:
    keep = ~np.eye(n, dtype=bool)
    return tuple(np.flatnonzero(keep[i]) for i in range(n))


def _bca_levels(boot: np.ndarray, est: np.ndarray, jack: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The BCa interval's two quantile levels per row (k x resamples bootstrap statistics)."""
    alpha = (1.0 - CONFIDENCE) / 2.0
    with np.errstate(divide="ignore", invalid="ignore"):
        e = np.asarray(est, float)[:, None]
        m = boot.shape[1]  # counts over m: the means of the booleans, exactly, without their float copies
        below = np.count_nonzero(boot < e, axis=1) / m + 0.5 * (np.count_nonzero(boot == e, axis=1) / m)
        z0 = _norm_ppf(np.clip(below, 1e-6, 1 - 1e-6))
        d = jack.mean(axis=0) - jack
        num, den = (d ** 3).sum(axis=0), 6.0 * ((d ** 2).sum(axis=0)) ** 1.5
        acc = np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)
        za, zb = _norm_ppf(alpha), _norm_ppf(1.0 - alpha)
        q_lo = _norm_cdf(z0 + (z0 + za) / (1.0 - acc * (z0 + za)))
        q_hi = _norm_cdf(z0 + (z0 + zb) / (1.0 - acc * (z0 + zb)))
    q = round(alpha, 12)
    return np.nan_to_num(q_lo, nan=q), np.nan_to_num(q_hi, nan=1.0 - q)


def _t_interval(a: np.ndarray, b: np.ndarray, name: str, est) -> tuple[np.ndarray, np.ndarray]:
    """Student's t of the per-replication values: paired differences, the delta method of a ratio of means,
    or the values of a mean."""
    n = a.shape[0]
    if n < 2:
        nan = np.full(a.shape[1], np.nan)
        return nan, nan
    with np.errstate(divide="ignore", invalid="ignore"):
        if name == "difference":
            u, scale = a - b, 1.0
        elif name == "ratio":
            mb = b.mean(axis=0)
            u, scale = a - est * b, np.where(mb != 0, 1.0 / np.where(mb != 0, mb, 1.0), np.nan)
        else:
            u, scale = a, 1.0
        half = t_quantile(n - 1) * u.std(axis=0, ddof=1) / math.sqrt(n) * scale
    return est - half, est + half


def intervals_many(a: np.ndarray, b: np.ndarray | None, name: str, idx: np.ndarray) -> dict:
    """The three intervals of each column, vectorised (for the nulls): a and b are n_rep x k
    per-replication values (b None: a's mean), idx the resamples x n_rep bootstrap indices.
    Returns method -> (lo[k], hi[k]); a column with a NaN statistic gets NaN."""
    a = np.asarray(a, float)
    b = a if b is None else np.asarray(b, float)
    n, k = a.shape
    q = round((1.0 - CONFIDENCE) / 2.0, 12)
    with np.errstate(divide="ignore", invalid="ignore"):
        est = _stat(name, a.mean(axis=0), b.mean(axis=0))
        w = _counts(idx, n).T  # n x resamples
        ma, mb = a.T @ w, b.T @ w  # k x resamples, contiguous per null
        if name == "difference":
            boot = np.subtract(ma, mb, out=ma)
        else:
            boot = ma if name == "mean" else np.divide(ma, mb, out=ma)
    if name == "ratio" and not (b > 0).all():  # a resample's mean may be 0: its ratio is not a number
        boot = np.where(np.isinf(boot), np.nan, boot)
        bad = np.isnan(boot).any(axis=1) | np.isnan(est)
        boot = np.where(np.isnan(boot), 0.0, boot)
    else:
        bad = ~np.isfinite(est) | ~np.isfinite(a).all(axis=0) | ~np.isfinite(b).all(axis=0)
    q_lo, q_hi = _bca_levels(boot, est, _jackknife(a, b, name))
    boot.sort(axis=1)
    srt = boot
    out = {"percentile": (_quantile_rows(srt, np.full(k, q)), _quantile_rows(srt, np.full(k, 1.0 - q))),
           "bca": (_quantile_rows(srt, q_lo), _quantile_rows(srt, q_hi)),
           "t": _t_interval(a, b, name, est)}
    nan = np.full(k, np.nan)
    return {m: (np.where(bad, nan, lo), np.where(bad, nan, hi)) for m, (lo, hi) in out.items()}


def intervals(a, b, name: str, key: str, resamples: int = BOOTSTRAP_RESAMPLES,
              seed: int = BOOTSTRAP_SEED) -> dict:
    """method -> (lo, hi) of one comparison (``_intervals``)."""
    return _intervals(a, b, name, key, resamples, seed)


def _intervals(a, b, name: str, key: str, resamples: int = BOOTSTRAP_RESAMPLES,
               seed: int = BOOTSTRAP_SEED, boot=None) -> dict:
    """method -> (lo, hi) of one comparison of per-replication values a (and b, None for a mean); the
    percentile interval is exactly ``paired_bootstrap``'s (the same seeded indices, means and quantiles).
    NaN with fewer than 2 replications."""
    a = np.asarray(a, float)
    b_ = a if b is None else np.asarray(b, float)
    n = len(a)
    nan = (float("nan"), float("nan"))
    if n < 2:
        return {m: nan for m in METHODS}
    idx = _indices(n, key, int(resamples), int(seed))
    with np.errstate(divide="ignore", invalid="ignore"):
        est = float(_stat(name, np.float64(a.mean()), np.float64(b_.mean())))
        if boot is None:  # else the caller's, of the same indices and values (comparisons.compare)
            boot = np.asarray(_stat(name, a[idx].mean(axis=1), b_[idx].mean(axis=1)), float)
    if np.isnan(boot).any() or math.isnan(est):
        return {m: nan for m in METHODS}
    q_lo, q_hi = _bca_levels(boot[None, :], np.array([est]), _jackknife(a[:, None], b_[:, None], name))
    b_lo, b_hi = np.quantile(boot, [float(q_lo[0]), float(q_hi[0])])
    t_lo, t_hi = _t_interval(a[:, None], b_[:, None], name, est)
    return {"percentile": percentile_ci(boot), "bca": (float(b_lo), float(b_hi)),
            "t": (float(t_lo[0]), float(t_hi[0]))}


def excludes(lo, hi, name: str):
    """Whether an interval excludes the null value (0 for a difference, 1 for a ratio)."""
    null = 1.0 if name == "ratio" else 0.0
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return (lo > null) | (hi < null)


def swap_nulls(ma: np.ndarray, mb: np.ndarray, key: str, nulls: int = NULLS, seed: int = NULL_SEED):
    """n_rep x nulls copies of the pairs (ma, mb) with the two swapped in a seeded random half of the
    replications (each replication independently with probability 1/2)."""
    rng = np.random.default_rng([int(seed), zlib.crc32(key.encode("utf-8"))])
    swap = rng.random((len(ma), int(nulls))) < 0.5
    a = np.where(swap, mb[:, None], ma[:, None])
    b = np.where(swap, ma[:, None], mb[:, None])
    return a, b


def null_rates(pairs: list, nulls: int = NULLS, resamples: int = BOOTSTRAP_RESAMPLES) -> dict:
    """Each method's false-difference rate over the swap nulls of ``pairs`` [(key, statistic, ma, mb)],
    with the count of nulls; pairs with fewer than 2 replications or a NaN are left out."""
    hits = {m: 0 for m in METHODS}
    total = 0
    used = 0
    for key, name, ma, mb in pairs:
        ma, mb = np.asarray(ma, float), np.asarray(mb, float)
        if len(ma) < 2 or np.isnan(ma).any() or np.isnan(mb).any() or name not in ("difference", "ratio"):
            continue
        a, b = swap_nulls(ma, mb, key, nulls)
        got = intervals_many(a, b, name, _indices(len(ma), key, int(resamples), BOOTSTRAP_SEED))
        for m in METHODS:
            lo, hi = got[m]
            ok = ~np.isnan(lo)
            hits[m] += int(excludes(lo[ok], hi[ok], name).sum())
        total += a.shape[1]
        used += 1
    return {"comparisons": used, "nulls": total,
            **{m: (hits[m] / total if total else float("nan")) for m in METHODS}}


def choose(rates: dict, bound: float = RATE_BOUND) -> tuple[str, str]:
    """D56's rule: (the deciding method, why in words)."""
    if not rates.get("nulls"):
        return "percentile", "no two-system comparison over replications to measure a rate on"
    if rates["percentile"] <= bound:
        return "percentile", f"the percentile bootstrap's rate {rates['percentile']:.3f} is within the bound {bound:g}"
    for m in PREFERENCE:
        if rates[m] <= bound:
            return m, (f"the percentile bootstrap's rate {rates['percentile']:.3f} is above the bound {bound:g}; "
                       f"{LABELS[m]}'s {rates[m]:.3f} is the first within it")
    best = min(METHODS, key=lambda m: rates[m])
    return best, f"no method's rate is within the bound {bound:g}; {LABELS[best]} has the lowest ({rates[best]:.3f})"


def skew_nulls(ma: np.ndarray, mb: np.ndarray | None, name: str, key: str, nulls: int = NULLS,
               seed: int = NULL_SEED) -> tuple:
    """D119's skew-keeping null: (a, b, null value) with a, b n_rep x nulls. The real per-replication values
    moved so that the true statistic is the null value, their shape kept (a difference: a - mean(a - b); a
    ratio of means R: a / R; a mean: the values, the null value their mean), then n pairs drawn with
    replacement per null (seeded by the key)."""
    ma = np.asarray(ma, float)
    n = len(ma)
    if name == "mean" or mb is None:
        a, b, null = ma, ma, float(ma.mean())
    else:
        mb = np.asarray(mb, float)
        if name == "ratio":
            r = ma.mean() / mb.mean()
            a, b, null = ma / r, mb, 1.0
        else:
            a, b, null = ma - (ma - mb).mean(), mb, 0.0
    rng = np.random.default_rng([int(seed), zlib.crc32(("skew " + key).encode("utf-8"))])
    idx = rng.integers(0, n, size=(n, int(nulls)))
    return a[idx], (None if name == "mean" or mb is None else b[idx]), null


def skew_null_rates(pairs: list, nulls: int = NULLS, resamples: int = BOOTSTRAP_RESAMPLES) -> dict:
    """Per comparison (key -> method -> rate) and pooled (method -> rate) false-difference rates on the
    skew-keeping nulls of ``pairs`` [(key, statistic, ma, mb or None)]: the share of nulls whose interval
    excludes the null value. Comparisons with fewer than 3 replications (a resample of 2 is often constant)
    or a NaN are left out."""
    per, hits, total = {}, {m: 0 for m in METHODS}, 0
    for key, name, ma, mb in pairs:
        ma = np.asarray(ma, float)
        name = "mean" if mb is None else name
        if len(ma) < 3 or np.isnan(ma).any() or (mb is not None and np.isnan(np.asarray(mb, float)).any()):
            continue
        if name == "ratio" and not (np.asarray(mb, float) > 0).all():
            continue
        a, b, null = skew_nulls(ma, mb, name, key, nulls)
        got = intervals_many(a, b, name, _indices(len(ma), key, int(resamples), BOOTSTRAP_SEED))
        per[key] = {}
        for m in METHODS:
            lo, hi = got[m]
            with np.errstate(invalid="ignore"):
                false = (lo > null) | (hi < null)  # a NaN interval (a constant resample) excludes nothing
            per[key][m] = float(false.mean())
            hits[m] += int(false.sum())
        total += a.shape[1]
    pooled = {m: (hits[m] / total if total else float("nan")) for m in METHODS}
    return {"per": per, "pooled": pooled, "nulls": total, "comparisons": len(per)}


def choose_skew(rates: dict, bound: float = RATE_BOUND) -> tuple[str, str]:
    """D119's rule on the skew-keeping nulls: (the deciding method, why in words)."""
    per, pooled = rates.get("per") or {}, rates.get("pooled") or {}
    if not per:
        return "t", "no comparison over three or more replications to measure a rate on: Student's t decides"
    worst = {m: max(r[m] for r in per.values()) for m in METHODS}
    if pooled["t"] <= bound:
        return "t", (f"Student's t's pooled rate on the skew-keeping nulls, {pooled['t']:.3f}, is within the bound "
                     f"{bound:g}")
    for m in ("bca", "percentile"):
        if pooled[m] <= bound and worst[m] <= worst["t"]:
            return m, (f"Student's t's pooled rate on the skew-keeping nulls, {pooled['t']:.3f}, is above the bound "
                       f"{bound:g}; {LABELS[m]}'s {pooled[m]:.3f} is within it, its worst comparison "
                       f"{worst[m]:.3f} no higher than t's {worst['t']:.3f}")
    if all(pooled[m] > bound for m in METHODS):
        return "t", f"no method's pooled rate on the skew-keeping nulls is within the bound {bound:g}: Student's t decides"
    return "t", (f"Student's t's pooled rate {pooled['t']:.3f} is above the bound {bound:g}, but no bootstrap "
                 "method within it has a worst comparison no higher than t's: Student's t decides")


LABELS = {"percentile": "the percentile bootstrap", "bca": "the BCa bootstrap", "t": "Student's t"}
