"""Every conclusion of the evidence (sins_cli/analysis/evidence.py, D66) is printed only when its condition
on the numbers holds: each line builder is fed numbers on both sides of each condition."""

import pandas as pd

from sins_cli.analysis import claims as C
from sins_cli.analysis import evidence as E
from sins_cli.analysis import verdicts as V
from sins_cli.analysis.comparisons import Comparison
from sins_cli.analysis.controls import Control


def _ratio(lo, hi, label="r"):
    est = (lo + hi) / 2
    return Comparison(label, "ratio", est, lo, hi, "CI lower bound > 1", V.verdict(lo, hi, 1.0, "above"), "u",
                      "ratio")


def _diff(lo, hi, label="d"):
    return Comparison(label, "difference", (lo + hi) / 2, lo, hi, "CI lower bound > -2",
                      V.verdict(lo, hi, -2.0, "above"), "u")


def _fill(fills=1.0, full_by=6.0, late=0.0):
    return pd.DataFrame([{"max_cases": 10, "runs": 20, "fills": 1.0, "full_at": 2.0, "full_by": 5.0,
                          "created_after_20": 0.0},
                         {"max_cases": 30, "runs": 20, "fills": fills, "full_at": 7.0, "full_by": full_by,
                          "created_after_20": late}])


def test_controls_line_concludes_only_when_every_control_passed():
    assert "not an artefact of the test" in E.controls_line(3, 0, 3)
    some_failed = E.controls_line(2, 1, 3)
    assert "not trustworthy" in some_failed and "artefact" not in some_failed
    unrun = E.controls_line(2, 0, 3)
    assert "could not run" in unrun and "artefact" not in unrun and "not trustworthy" not in unrun


def test_the_library_conclusion_needs_every_library_full_before_world_20_and_no_late_case():
    full_early = " ".join(E.library_lines(_fill()))
    assert "has ended before the first 20-world window closes" in full_early
    for fill in (_fill(full_by=27.0), _fill(fills=0.9), _fill(late=0.2)):
        text = " ".join(E.library_lines(fill))
        assert "has ended" not in text and "cannot come from creating cases" not in text
        assert "Case library: max-cases 10" in text  # the numbers, stated alone
    assert "still created after world 20 (max-cases 30)" in " ".join(E.library_lines(_fill(late=0.2)))


def test_frozen_line_says_learning_pays_only_when_the_ratio_ci_is_above_1():
    pays = E.frozen_line("c15", 89.0, 124.6, "sins_frozen", _ratio(1.3, 1.5), _ratio(1.1, 1.3))
    assert "learning pays, already in worlds 0-19" in pays
    late = E.frozen_line("c15", 89.0, 124.6, "sins_frozen", _ratio(1.3, 1.5), _ratio(0.9, 1.3))
    assert "learning pays" in late and "already" not in late
    unclear = E.frozen_line("c15", 89.0, 92.0, "sins_frozen", _ratio(0.95, 1.08), _ratio(1.1, 1.3))
    assert "learning pays" not in unclear and "no clear difference" in unclear
    worse = E.frozen_line("c15", 120.0, 100.0, "sins_frozen", _ratio(0.7, 0.9))
    assert "learning pays" not in worse and "more steps than the frozen robot" in worse
    assert "89.0 steps per world against 124.6" in pays


def test_switch_line_blames_the_level_only_when_every_difference_is_within_the_margin():
    same = " ".join(E.switch_lines(95.3, 97.5, [("a", 94.6, _diff(-1.7, 0.1)), ("b", 94.8, _diff(-1.5, 0.4))]))
    assert "not a failure to adapt to the switch" in same
    wide = " ".join(E.switch_lines(95.3, 97.5, [("a", 94.6, _diff(-2.5, 0.1)), ("b", 94.8, _diff(-1.5, 0.4))]))
    assert "not a failure to adapt" not in wide and "costs SINS worlds" not in wide
    lower = " ".join(E.switch_lines(95.3, 97.5, [("a", 90.0, _diff(-6.0, -3.0))]))
    assert "the switch itself costs SINS worlds" in lower and "not a failure to adapt" not in lower
    alone = " ".join(E.switch_lines(95.3, 97.5, []))
    assert "95.3%" in alone and "switch" in alone and "not a failure" not in alone and "costs" not in alone


def test_c10_line_names_set1s_wall_time_only_when_c10_read_it():
    wall = C.Claim("C10", "t", "set1", "q", "t", verdict=V.INCONCLUSIVE,
                   comparisons=[_ratio(0.9, 2.0, "c15 wall time (set 1; no timing run), sins / static15")])
    cpu = C.Claim("C10", "t", "set1", "q", "t", verdict=V.INCONCLUSIVE,
                  comparisons=[_ratio(0.9, 2.0, "c15 CPU time (timing run), sins / static15")])
    assert "machine's load" in " ".join(E.c10_lines(wall))
    assert E.c10_lines(cpu) == []


def test_why_uses_the_conditional_controls_line():
    bad = C.Claim("C1", "t", "set1", "q", "t", verdict=V.FAILS, comparisons=[_ratio(0.5, 0.9, "x")])
    passed = [Control("C1", "a", V.FAILS, V.FAILS), Control("C1", "b", V.HOLDS, V.HOLDS)]
    unrun = [Control("C1", "a", V.FAILS, V.FAILS), Control("C1", "b", V.HOLDS)]
    assert "not an artefact" in " ".join(E.why([bad], passed, {})[0][2])
    text = " ".join(E.why([bad], unrun, {})[0][2])
    assert "could not run" in text and "not an artefact" not in text
