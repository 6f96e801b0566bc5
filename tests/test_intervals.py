"""The three interval methods of the claims, their measured false-difference rates, and D56's rule."""

import numpy as np
import pytest
from scipy import stats

from sins_cli.analysis.bootstrap import paired_bootstrap
from sins_cli.analysis.comparisons import compare, decided_by
from sins_cli.analysis.intervals import METHODS, RATE_BOUND, choose, intervals, null_rates


def _pairs(k, n=10, shift=5.0, seed=0):
    rng = np.random.default_rng(seed)
    return [(f"c{i}", "difference" if i % 2 else "ratio", rng.normal(10, 1, n) + shift, rng.normal(10, 1, n))
            for i in range(k)]


@pytest.mark.parametrize("statistic", ["difference", "ratio", "mean"])
def test_the_percentile_interval_is_the_claims_bootstrap_bit_for_bit(statistic):
    rng = np.random.default_rng(3)
    a, b = rng.normal(10, 2, 10), rng.normal(9, 2, 10)
    b_ = None if statistic == "mean" else b
    got = intervals(a, b_, statistic, "some label")["percentile"]
    _, lo, hi, _ = paired_bootstrap(a, b_, statistic, "some label")
    assert got == (lo, hi)


def test_student_t_of_a_difference_is_scipys_interval_of_the_paired_differences():
    rng = np.random.default_rng(4)
    a, b = rng.normal(10, 2, 10), rng.normal(9, 2, 10)
    d = a - b
    want = stats.t.interval(0.95, len(d) - 1, loc=d.mean(), scale=stats.sem(d))
    assert intervals(a, b, "difference", "k")["t"] == pytest.approx(want, rel=1e-12)


def test_bca_without_skew_or_bias_is_close_to_the_percentile_interval():
    rng = np.random.default_rng(5)
    a, b = rng.normal(10, 1, 200), rng.normal(10, 1, 200)
    got = intervals(a, b, "difference", "k")
    assert got["bca"] == pytest.approx(got["percentile"], abs=0.05)


def test_fewer_than_two_replications_have_no_interval_over_replications():
    got = intervals(np.array([1.0]), np.array([2.0]), "difference", "k")
    assert all(np.isnan(got[m]).all() for m in METHODS)


def test_rates_on_normal_nulls_t_is_nominal_and_the_percentile_bootstrap_liberal_at_ten_replications():
    """A known answer: Student's t is exact for normal paired differences (5%); the percentile bootstrap
    at n = 10 is known to exclude the null more often (it ignores the n-1 and the t quantile)."""
    rates = null_rates(_pairs(16, shift=0.0), nulls=500)
    assert rates["nulls"] == 16 * 500
    se = np.sqrt(0.05 * 0.95 / rates["nulls"])
    assert abs(rates["t"] - 0.05) < 4 * se
    assert rates["percentile"] > rates["t"] + 4 * se


def test_rates_grow_with_replications_towards_nominal_for_the_bootstrap():
    few = null_rates(_pairs(8, n=6, shift=0.0), nulls=400)["percentile"]
    many = null_rates(_pairs(8, n=40, shift=0.0), nulls=400)["percentile"]
    assert many < few


def test_a_real_difference_is_not_a_null_the_swap_keeps_the_spread():
    """The nulls swap the two systems in a random half of the replications: a system far better than the
    other still gives exchangeable pairs, so the rate stays near nominal for t."""
    rates = null_rates(_pairs(16, shift=5.0), nulls=500)
    assert rates["t"] < RATE_BOUND


@pytest.mark.parametrize("rates,want", [
    ({"nulls": 10, "percentile": 0.05, "bca": 0.2, "t": 0.2}, "percentile"),
    ({"nulls": 10, "percentile": 0.075, "bca": 0.2, "t": 0.2}, "percentile"),
    ({"nulls": 10, "percentile": 0.09, "bca": 0.06, "t": 0.07}, "t"),
    ({"nulls": 10, "percentile": 0.09, "bca": 0.06, "t": 0.08}, "bca"),
    ({"nulls": 10, "percentile": 0.09, "bca": 0.10, "t": 0.08}, "t"),
    ({"nulls": 10, "percentile": 0.12, "bca": 0.09, "t": 0.10}, "bca"),
    ({"nulls": 0}, "percentile"),
])
def test_the_rule_of_d56(rates, want):
    assert choose(rates)[0] == want


def test_a_comparison_decided_by_another_method_takes_that_methods_interval_and_verdict():
    import pandas as pd

    rng = np.random.default_rng(11)
    # 10 replications x 5 worlds; a difference near the margin so the methods may disagree
    a = pd.DataFrame(rng.normal(1.0, 1.0, (10, 5)))
    b = pd.DataFrame(rng.normal(0.0, 1.0, (10, 5)))
    c = compare("x", a, b, "difference", "above", 0.0, "n")
    assert c.method == "percentile" and {m for m, *_ in c.intervals} == set(METHODS)
    for m in METHODS:
        d = decided_by(c, m)
        assert (d.lo, d.hi) == c.interval(m) and d.method == m
        lo, hi = c.interval(m)
        assert d.verdict == ("holds" if lo > 0 else "does not hold" if hi <= 0 else "inconclusive")


def test_the_twin_runs_on_set_1s_worlds_on_its_own_stream_and_changes_no_stored_hash():
    """A labelled regression reference: set 1's c15__static15__r000 keeps the hash its stored results have
    (123aa99b56fd12e2) with the twin and the claims' settings added."""
    from sins_cli.config import compose_config
    from sins_cli.run.tasks import plan_tasks

    cfg = compose_config(["experiment=set1"])
    t = {t.task_id: t for t in plan_tasks(cfg, ["experiment=set1"])}
    assert t["c15__static15__r000"].config_hash == "123aa99b56fd12e2"
    assert "set1_twin" in compose_config([]).experiment.stages
    twin_cfg = compose_config(["experiment=set1_twin"])
    twins = plan_tasks(twin_cfg, ["experiment=set1_twin"])
    assert {x.stream for x in twins} == {"set1"} and {x.point for x in twins} == {"sins_twin-mc10-ms10-ci4"}
    assert twins[0].settings["sins"] == t["c15__sins-mc10-ms10-ci4__r000"].settings["sins"]


def test_the_skew_keeping_null_is_centred_and_keeps_the_shape():
    from sins_cli.analysis.intervals import skew_nulls

    rng = np.random.default_rng(8)
    a, b = rng.lognormal(0, 1, 10) + 3, rng.normal(2, 0.1, 10)
    x, y, null = skew_nulls(a, b, "difference", "k", nulls=50)
    assert null == 0.0 and x.shape == (10, 50)
    # every value of a null is one of the centred pairs: the population's mean difference is exactly 0
    centred = a - (a - b).mean()
    assert np.isin(x, centred).all() and np.isin(y, b).all()
    x, _, null = skew_nulls(a, b, "ratio", "k", nulls=5)
    assert null == 1.0 and np.isin(x, a / (a.mean() / b.mean())).all()


def test_skew_keeping_rates_t_near_nominal_on_normal_pairs_and_liberal_on_skewed_ones():
    """Known answers: resampled from 40 normal pairs, t is near 5%; from 10 lognormal (sigma 1.5) values,
    whose mean is dominated by a few, every interval misses far more often than 5%."""
    from sins_cli.analysis.intervals import skew_null_rates

    rng = np.random.default_rng(1)
    normal = skew_null_rates([(f"n{i}", "difference", rng.normal(10, 1, 40), rng.normal(10, 1, 40))
                              for i in range(8)], nulls=400)
    assert abs(normal["pooled"]["t"] - 0.05) < 0.02 and normal["comparisons"] == 8
    skewed = skew_null_rates([(f"l{i}", "difference", rng.lognormal(0, 1.5, 10), np.zeros(10))
                              for i in range(8)], nulls=400)
    assert all(skewed["pooled"][m] > 0.10 for m in METHODS)
    assert set(skewed["per"]) == {f"l{i}" for i in range(8)}


def _rates(t, bca, pct, worst):
    per = {"x": dict(zip(METHODS, worst)), "y": {m: 0.0 for m in METHODS}}
    return {"per": per, "pooled": {"percentile": pct, "bca": bca, "t": t}}


@pytest.mark.parametrize("rates, want", [
    (_rates(0.06, 0.05, 0.05, (0.1, 0.1, 0.2)), "t"),      # t within the bound: t, whatever the others
    (_rates(0.09, 0.07, 0.07, (0.1, 0.1, 0.2)), "bca"),    # t above, BCa within with a lower worst
    (_rates(0.09, 0.07, 0.07, (0.1, 0.3, 0.2)), "percentile"),  # BCa's worst above t's: the percentile's
    (_rates(0.09, 0.07, 0.07, (0.3, 0.3, 0.2)), "t"),      # neither's worst is as low as t's
    (_rates(0.09, 0.08, 0.08, (0.1, 0.1, 0.2)), "t"),      # none within the bound
])
def test_the_rule_of_d119(rates, want):
    from sins_cli.analysis.intervals import choose_skew

    assert choose_skew(rates)[0] == want
