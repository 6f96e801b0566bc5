"""The seeded paired percentile bootstrap behind every confidence interval of a comparison.

One resampling rule serves the claims of the paper (sections 3.2-3.4), their controls and
the report beyond the paper:

- the generator of a comparison is ``default_rng([seed, crc32(key)])``, where key is the
  comparison's label, so two reports of the same results agree and no comparison's
  draws depend on another's;
- with two or more replications the replications are resampled (within a replication all
  systems see the same worlds, so resampling replications keeps the pairing);
- with a single replication the worlds are resampled, the same indices for both systems;
- the CI is the percentile interval at ``CONFIDENCE``.

Cost: ``resamples`` x n draws and means per comparison (2000 x n, microseconds).
"""

from __future__ import annotations

import zlib

import numpy as np

BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 1993
CONFIDENCE = 0.95
# below this many replications the bootstrap over replications is coarse (2 replications: 3 distinct resamples)
FEW_REPLICATIONS = 5

STATISTICS = ("difference", "ratio", "mean")


def generator(key: str, seed: int = BOOTSTRAP_SEED) -> np.random.Generator:
    """The comparison's own generator: seeded by (seed, crc32 of its label)."""
    return np.random.default_rng([int(seed), zlib.crc32(key.encode("utf-8"))])


def resample(n: int, key: str, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED) -> np.ndarray:
    """resamples x n indices drawn with replacement from range(n)."""
    return generator(key, seed).integers(0, n, size=(int(resamples), n))


def statistic(name: str, ma, mb):
    """The compared statistic of two means: ma - mb, ma / mb (NaN where mb = 0) or ma alone."""
    if name == "difference":
        return ma - mb
    if name == "ratio":
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(mb != 0, ma / np.where(mb != 0, mb, 1.0), np.nan)
    if name == "mean":
        return ma
    raise ValueError(f"statistic: one of {', '.join(STATISTICS)}, got {name!r}")


def percentile_ci(stats: np.ndarray, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The central percentile interval of bootstrap statistics (NaN if any statistic is NaN)."""
    stats = np.asarray(stats, dtype=float)
    if len(stats) == 0 or np.isnan(stats).any():
        return float("nan"), float("nan")
    q = round((1.0 - confidence) / 2.0, 12)  # 0.025 exactly, not 0.025000000000000022
    lo, hi = np.quantile(stats, [q, 1.0 - q])
    return float(lo), float(hi)


def paired_bootstrap(a, b=None, statistic_name: str = "difference", key: str = "",
                     resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED):
    """(estimate, lo, hi, unit) of mean(a) - mean(b), mean(a) / mean(b) or mean(a) (b None).

    a and b are replications x worlds arrays over the same worlds, or 1-D arrays of one
    value per replication. With two or more replications the replications are resampled;
    with one (2-D only) its worlds are; a 1-D array of one value has no CI. unit says which.
    """
    a = np.asarray(a, dtype=float)
    b = a if b is None else np.asarray(b, dtype=float)
    if a.ndim == 1:
        a, b = a[:, None], b[:, None]
    n_rep, n_world = a.shape
    est = float(statistic(statistic_name, np.float64(a.mean()), np.float64(b.mean())))
    if n_rep >= 2:
        ma, mb = a.mean(axis=1), b.mean(axis=1)
        idx = resample(n_rep, key, resamples, seed)
        stats = statistic(statistic_name, ma[idx].mean(axis=1), mb[idx].mean(axis=1))
        unit = f"replications (n={n_rep})"
    elif n_world >= 2:
        idx = resample(n_world, key, resamples, seed)
        stats = statistic(statistic_name, a[0][idx].mean(axis=1), b[0][idx].mean(axis=1))
        unit = f"worlds (n={n_world}, 1 replication)"
    else:
        return est, float("nan"), float("nan"), f"replications (n={n_rep})"
    lo, hi = percentile_ci(stats)
    return est, lo, hi, unit
