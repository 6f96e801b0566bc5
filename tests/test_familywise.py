"""The family-wise rule of a claim (D118): Holm's adjustment, the t p-values, and the verdicts they give."""

import math

import numpy as np
import pytest

from sins_cli.analysis.familywise import holm, holm_many, p_values, t_statistic, verdicts
from sins_cli.analysis.verdicts import FAILS, HOLDS, INCONCLUSIVE


def test_holm_by_hand_and_against_statsmodels():
    # sorted 0.01, 0.03, 0.04: 3 x 0.01 = 0.03, 2 x 0.03 = 0.06, max(0.06, 1 x 0.04) = 0.06
    assert holm(np.array([0.01, 0.04, 0.03])) == pytest.approx([0.03, 0.06, 0.06])
    from statsmodels.stats.multitest import multipletests

    rng = np.random.default_rng(3)
    p = rng.random((20, 7)) ** 2
    for row in p:
        assert holm(row) == pytest.approx(multipletests(row, method="holm")[1])
    assert holm_many(p) == pytest.approx(holm(p))
    # NaN is left out of the family
    got = holm(np.array([0.01, np.nan, 0.04]))
    assert got[0] == pytest.approx(0.02) and math.isnan(got[1]) and got[2] == pytest.approx(0.04)


def test_t_statistic_by_hand():
    est, se, df = t_statistic([1, 2, 3, 4], [0, 0, 0, 0], "difference")
    assert (est, df) == (2.5, 3) and se == pytest.approx(np.std([1, 2, 3, 4], ddof=1) / 2)
    est, se, _ = t_statistic([2, 4], [1, 2], "ratio")  # R = 2, a - 2b = 0: no noise
    assert est == 2.0 and se == 0.0
    est, se, _ = t_statistic([1.0, 3.0], None, "ratio")  # a mean of per-replication values
    assert est == 2.0 and se == pytest.approx(1.0)


def test_p_values_at_the_t_quantile():
    from scipy.stats import t

    q = t.ppf(0.975, 9)
    ph, pf = p_values(1.0 + q * 0.5, 0.5, 9, 1.0, "above")
    assert ph == pytest.approx(0.025) and pf == pytest.approx(0.975)
    ph, pf = p_values(1.0 + q * 0.5, 0.5, 9, 1.0, "below")
    assert ph == pytest.approx(0.975) and pf == pytest.approx(0.025)
    assert p_values(1.0, 0.0, 9, 1.0, "above") == (1.0, 0.0)  # at the margin, no noise: failing, as the interval


def test_holm_turns_single_failures_inconclusive_and_keeps_a_strong_one():
    fails = [FAILS, FAILS, FAILS]
    nan = [float("nan")] * 3
    assert verdicts("C3", fails, nan, [0.01, 0.02, 0.03]) == [INCONCLUSIVE] * 3  # adjusted 0.03, 0.04, 0.04
    assert verdicts("C3", fails, nan, [0.001, 0.02, 0.03]) == [FAILS, INCONCLUSIVE, INCONCLUSIVE]
    # no p-value (one replication's worlds): the interval's verdict stands
    assert verdicts("C3", [FAILS, HOLDS], nan[:2], nan[:2]) == [FAILS, HOLDS]


def test_an_any_of_group_is_adjusted_on_the_holding_side():
    # C5: (solved, steps) per clutter; one holding at p 0.02 in a group of two is 0.04 after Holm: not enough
    iv = [HOLDS, INCONCLUSIVE, HOLDS, INCONCLUSIVE]
    pf = [0.9] * 4
    assert verdicts("C5", iv, [0.02, 0.5, 0.001, 0.5], pf) == [INCONCLUSIVE, INCONCLUSIVE, HOLDS, INCONCLUSIVE]
    # the same p-values outside a group are not adjusted
    assert verdicts("C1", iv, [0.02, 0.5, 0.001, 0.5], pf)[0] == HOLDS
