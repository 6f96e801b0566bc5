"""Simulated controls (D120): the claim tests' verdict rates under fresh noise around known effects."""

from types import SimpleNamespace

import numpy as np
import pytest

from sins_cli.analysis import controls_simulated as S
from sins_cli.analysis.verdicts import HOLDS, all_of


def _comp(label, statistic="difference", criterion="CI lower bound > -2", n=10, seed=0, sd=3.0):
    rng = np.random.default_rng(seed)
    b = rng.normal(50, 5, n)
    a = b + rng.normal(0, sd, n) if statistic != "ratio" else b * 1.05 + rng.normal(0, sd, n)
    return SimpleNamespace(label=label, statistic=statistic, criterion=criterion,
                           values=(a, None if statistic == "mean" else b))


def _by_level(rows):
    return {r["level"]: r for r in rows}


def test_one_comparison_detects_four_se_as_t_at_nine_degrees_of_freedom_does():
    """Known answer: a one-sided 2.5% t test at 9 df detects 4 SE with power 0.944 (noncentral t), and says
    either verdict at the margin in 5% (2.5% each side)."""
    got = _by_level(S.rates("C1", [_comp("x")], all_of, "t", draws=1000))
    assert got[S.PLUS]["holds"] == pytest.approx(0.944, abs=0.03) and got[S.PLUS]["fails"] < 0.01
    assert got[S.MINUS]["fails"] == pytest.approx(0.944, abs=0.03) and got[S.MINUS]["holds"] < 0.01
    margin = got[S.MARGIN]
    assert margin["holds"] + margin["fails"] == pytest.approx(0.05, abs=0.025)
    assert all(got[lv]["passed"] == "yes" for lv in (S.MARGIN, S.PLUS, S.MINUS))
    assert got[S.ZERO]["passed"] == "reported"


@pytest.mark.parametrize("statistic, criterion", [("ratio", "CI upper bound < 1.1"), ("mean", "CI lower bound > 40")])
def test_ratios_and_means_are_sized_by_their_own_standard_error(statistic, criterion):
    got = _by_level(S.rates("C1", [_comp("x", statistic, criterion)], all_of, "t", draws=600))
    assert got[S.PLUS]["holds"] == pytest.approx(0.944, abs=0.04)
    assert got[S.MINUS]["fails"] == pytest.approx(0.944, abs=0.04)


def test_a_claim_of_twelve_comparisons_has_the_power_of_all_twelve():
    comps = [_comp(f"x{i}", seed=i) for i in range(12)]
    got = _by_level(S.rates("C9", comps, all_of, "t", draws=500))
    assert got[S.PLUS]["holds"] == pytest.approx(0.944 ** 12, abs=0.08)  # about 0.50
    # Holm over 12: the margin's false "does not hold" is at most 2.5%, the intersection-union "holds" ~ 0
    assert got[S.MARGIN]["holds"] < 0.01 and got[S.MARGIN]["fails"] <= 0.04


def test_a_test_hard_wired_to_one_answer_fails_them():
    always = lambda verdicts: HOLDS  # noqa: E731
    got = _by_level(S.rates("C1", [_comp("x")], always, "t", draws=100))
    assert got[S.MARGIN]["passed"] == "no" and got[S.MINUS]["passed"] == "no" and got[S.PLUS]["passed"] == "yes"


def test_the_bootstrap_methods_run_and_no_noise_is_not_run():
    got = _by_level(S.rates("C1", [_comp("x")], all_of, "percentile", draws=100))
    assert got[S.PLUS]["holds"] > 0.8
    flat = SimpleNamespace(label="y", statistic="difference", criterion="CI lower bound > 0",
                           values=(np.full(10, 3.0), np.full(10, 1.0)))
    rows = S.rates("C1", [flat], all_of, "t", draws=10)
    assert {r["passed"] for r in rows} == {"not run"} and "no noise" in rows[0]["note"]
    t = S.table([SimpleNamespace(id="C1", comparisons=[_comp("x")])], "t", draws=400)
    assert list(t.columns) == S.COLUMNS and len(t) == 4 and "C1 passed every level" in S.summary(t)


def _level_rows(cid, rates, note=""):
    """Rows of one claim: rates = {level: (holds, fails)}, or None for a claim that was not run."""
    out = []
    for lv in S.LEVELS:
        h, f = rates[lv] if rates else (np.nan, np.nan)
        out.append({"claim": cid, "level": lv, "draws": 100 if rates else 0, "comparisons": 2, "holds": h,
                    "fails": f, "inconclusive": 1 - h - f, "criterion": S.PASS[lv],
                    "passed": S.passed(lv, h, f) if rates else "not run", "note": note})
    return out


def test_the_report_counts_the_passing_claims_from_the_table():
    import pandas as pd

    from sins_cli.report.simulated_section import sentence

    good = {S.MARGIN: (0.01, 0.02), S.PLUS: (0.9, 0.0), S.MINUS: (0.0, 0.95), S.ZERO: (0.0, 1.0)}
    weak = {**good, S.PLUS: (0.3, 0.0)}
    loose = {**good, S.MARGIN: (0.06, 0.04)}
    t = pd.DataFrame(_level_rows("C1", good) + _level_rows("C2", weak) + _level_rows("C3", loose)
                     + _level_rows("C4", None, "x has no noise over replications"), columns=S.COLUMNS)
    text = sentence(t)
    assert text.startswith("**1 of the 3 claims simulated pass all 3 levels** (C1).")
    assert "C2 does not: at +4 SE it says 'holds' in only 30.0% (at least 50%): its test is too weak" in text
    assert "C3 does not: at the margin it says a verdict in 10.0% (bound 7.5%)" in text
    assert "Not simulated: C4 (x has no noise over replications)." in text
    assert text.endswith("The highest false-verdict rate at the margin is 10.0% (C3).")
    t2 = pd.DataFrame(_level_rows("C1", good), columns=S.COLUMNS)
    assert sentence(t2).startswith("**1 of the 1 claims simulated pass all 3 levels** (C1).")
    assert "does not" not in sentence(t2)
