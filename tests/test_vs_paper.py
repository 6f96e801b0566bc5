"""The claims against the paper's printed static and random values (D124), on values computed by hand."""

from types import SimpleNamespace

import numpy as np
import pytest
from scipy import stats

from sins_cli.analysis import vs_paper as V


def _comp(label, criterion, a, b, statistic="difference", verdict="inconclusive"):
    return SimpleNamespace(label=label, criterion=criterion, statistic=statistic, verdict=verdict,
                           values=(np.asarray(a, float), np.asarray(b, float)))


def test_a_difference_against_the_papers_static15():
    # ours 99, 100, 98, 99: mean 99, SE sd / 2; the paper's static15 solves 99.5% at 15% clutter
    sins = [99.0, 100.0, 98.0, 99.0]
    c = _comp("c15 solved, sins - static15", "CI lower bound > -2", sins, [0, 0, 0, 0])
    got = V.against_paper(c, V.paper_tables())
    se = np.std(sins, ddof=1) / 2
    half = stats.t.ppf(0.975, 3) * se
    assert got["vs_paper_estimate"] == pytest.approx(-0.5)
    assert (got["vs_paper_lo"], got["vs_paper_hi"]) == pytest.approx((-0.5 - half, -0.5 + half))
    assert got["vs_paper_verdict"] == "holds"  # -0.5 - 1.30 > -2
    worse = V.against_paper(_comp("c15 solved, sins - static15", "CI lower bound > -2", [90, 91, 92, 93],
                                  [0] * 4), V.paper_tables())
    assert worse["vs_paper_verdict"] == "does not hold"


def test_a_ratio_a_scaled_constant_and_two_constants():
    t = V.paper_tables()
    steps = [150.0, 160.0, 140.0]
    got = V.against_paper(_comp("c50 steps, sins / static50", "CI upper bound < 1.1", steps, [1, 1, 1], "ratio"), t)
    assert got["vs_paper_estimate"] == pytest.approx(150.0 / 143.6)
    assert got["vs_paper_hi"] - got["vs_paper_estimate"] == pytest.approx(
        stats.t.ppf(0.975, 2) * np.std(steps, ddof=1) / np.sqrt(3) / 143.6)
    coll = V.against_paper(_comp("c15 virtual collisions, sins - 1.1 x staticH", "CI upper bound < 0.1",
                                 [0.5, 0.6, 0.7], [0, 0, 0]), t)
    assert coll["vs_paper_estimate"] == pytest.approx(0.6 - 1.1 * 3.99)
    # both sides the paper's: random (99 + 100) / 2 - staticH (98.5 + 82) / 2 = 9.25, exact
    both = V.against_paper(_comp("c15+c50 solved, random - staticH", "CI lower bound > 0", [1, 2], [1, 2]), t)
    assert both["vs_paper_estimate"] == pytest.approx(9.25) and both["vs_paper_lo"] == both["vs_paper_hi"]
    assert both["vs_paper_verdict"] == "holds"


def test_claims_without_a_static_or_random_row_and_time_say_so():
    t = V.paper_tables()
    assert V.against_paper(_comp("c15 steps, ms5 - ms10", "CI upper bound < 0", [1, 2], [2, 3]), t) is None
    c7 = SimpleNamespace(id="C7", verdict="holds", comparisons=[_comp("c15 steps, ms5 - ms10", "CI upper bound < 0",
                                                                      [1, 2], [2, 3])])
    assert V.claim_vs_paper(c7, t) == V.NO_ROW
    c10 = SimpleNamespace(id="C10", verdict="holds", comparisons=[
        _comp("c15 CPU time (timing run), sins / static15", "CI lower bound > 1", [2, 3], [1, 1], "ratio")])
    assert V.claim_vs_paper(c10, t) == V.NO_TIME


def test_a_claim_is_decided_by_its_rule_against_the_constants():
    t = V.paper_tables()
    c1 = SimpleNamespace(id="C1", verdict="inconclusive", comparisons=[
        _comp("c15 solved, sins - static15", "CI lower bound > -2", [99, 100, 98, 99], [0] * 4),
        _comp("c15 steps, sins / static15", "CI upper bound < 1.1", [70, 72, 68, 70], [1] * 4, "ratio")])
    assert V.verdicts_vs_paper([c1]) == {"C1": "holds"}  # 70 / 69.1 = 1.013 [0.97, 1.06]
    c1.comparisons[1] = _comp("c15 steps, sins / static15", "CI upper bound < 1.1", [90, 92, 88, 90], [1] * 4, "ratio")
    assert V.verdicts_vs_paper([c1]) == {"C1": "does not hold"}
