"""The shared statistics of every report: the seeded paired bootstrap, the verdict rule and the number formatter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sins_cli.analysis import formatting as F
from sins_cli.analysis import verdicts as V
from sins_cli.analysis.bootstrap import FEW_REPLICATIONS, paired_bootstrap, percentile_ci, resample, statistic


def test_percentile_ci_is_the_central_95_percent():
    # 2001 equally spaced values 0..2000: the 2.5% and 97.5% quantiles are 50 and 1950 exactly
    assert percentile_ci(np.arange(2001.0)) == (50.0, 1950.0)
    assert all(math.isnan(x) for x in percentile_ci(np.array([1.0, float("nan")])))


def test_resample_is_seeded_by_the_label():
    a, b = resample(5, "c15 steps"), resample(5, "c15 steps")
    assert a.shape == (2000, 5) and np.array_equal(a, b)
    assert not np.array_equal(a, resample(5, "c50 steps"))
    assert not np.array_equal(a, resample(5, "c15 steps", seed=7))
    assert a.min() == 0 and a.max() == 4


def test_paired_bootstrap_resamples_replications_or_worlds():
    a = np.array([[1.0, 3.0], [2.0, 4.0], [6.0, 8.0]])  # 3 replications x 2 worlds
    est, lo, hi, unit = paired_bootstrap(a, a - 2.0, "difference", "k")
    assert est == 2.0 and unit == "replications (n=3)"
    assert lo == pytest.approx(2.0, abs=1e-12) and hi == pytest.approx(2.0, abs=1e-12)  # paired: 2 in every resample
    est, lo, hi, unit = paired_bootstrap(a[:1], None, "mean", "k")
    assert est == 2.0 and unit == "worlds (n=2, 1 replication)" and 1.0 <= lo <= hi <= 3.0
    # a per-replication vector gives the same as its replications x 1 matrix
    v = np.array([2.0, 3.0, 1.0, 4.0])
    assert paired_bootstrap(v, None, "mean", "k") == paired_bootstrap(v[:, None], None, "mean", "k")
    est, lo, hi, _ = paired_bootstrap(v, None, "mean", "k")
    assert est == 2.5 and 1.0 <= lo < est < hi <= 4.0
    one = paired_bootstrap(v[:1], None, "mean", "k")
    assert one[0] == 2.0 and math.isnan(one[1]) and math.isnan(one[2])


def test_statistics():
    assert statistic("difference", 3.0, 1.0) == 2.0 and statistic("ratio", 3.0, 2.0) == 1.5
    assert math.isnan(statistic("ratio", 3.0, 0.0)) and statistic("mean", 3.0, 9.0) == 3.0
    with pytest.raises(ValueError):
        statistic("median", 1.0, 1.0)
    assert FEW_REPLICATIONS == 5


def test_one_verdict_rule_for_both_reports():
    assert V.verdict(0.1, 1.0, 0.0, "above") == V.HOLDS and V.verdict(-1.0, 0.0, 0.0, "above") == V.FAILS
    assert V.verdict(-1.0, 0.5, 0.0, "below") == V.INCONCLUSIVE
    assert V.criterion(-2.0, "above") == "CI lower bound > -2" and V.criterion(1.1, "below") == "CI upper bound < 1.1"
    # the two-sided verdict of a difference: 'better' only when the CI excludes 0 on the favourable side
    assert V.direction_verdict(0.5, 2.0, +1) == V.BETTER and V.direction_verdict(0.5, 2.0, -1) == V.WORSE
    assert V.direction_verdict(-3.0, -1.0, -1) == V.BETTER and V.direction_verdict(-1.0, 2.0, +1) == V.UNCLEAR
    assert V.direction_verdict(0.0, 2.0, +1) == V.UNCLEAR  # touching 0 is not a clear difference
    assert V.direction_verdict(float("nan"), 1.0, +1) == V.NA
    assert V.verdict_counts([V.HOLDS, V.HOLDS, V.FAILS]) == {V.HOLDS: 2, V.FAILS: 1, V.INCONCLUSIVE: 0, V.NOT_RUN: 0}


def test_number_formatter():
    assert F.number(float("nan")) == "n/a" and F.number(None) == "n/a"
    assert F.number(1.25, 1) == "1.2" and F.number(0.5, 2, signed=True) == "+0.50"
    assert F.estimator(68.94, "avg_steps") == "68.9" and F.estimator(0.123, "avg_time_ms") == "0.123"
    assert F.mean_ci(68.94, 1.26, 1) == "68.9 ± 1.3" and F.mean_ci(68.94, float("nan"), 1) == "68.9"
    assert F.mean_ci(float("nan"), 1.0, 1) == "n/a"
    assert F.interval(1.0, -0.5, 2.0, 1) == "+1.0 [-0.5, +2.0]"
    assert F.of_kind(0.97512, "ratio") == "0.975" and F.of_kind(-1.5, "pp") == "-1.50"
    assert F.of_kind(12.0, "worlds") == "12" and F.of_kind(123.45, "n") == "123.5"
    assert F.of_kind(12.345, "n") == "12.35" and F.of_kind(0.12345, "n") == "0.123"
