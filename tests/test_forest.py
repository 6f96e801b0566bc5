"""The claims at a glance: the forest plot's scale (each row's own, centred on its margin), the
criterion read back into its margin, the one-line verdicts and their colours in the HTML."""

from __future__ import annotations

import math

import pytest

from sins_cli.analysis.claims import Claim
from sins_cli.analysis.comparisons import Comparison
from sins_cli.analysis.verdicts import criterion, margin_of


def test_oriented_puts_the_margin_at_zero_and_the_holding_side_right():
    from sins_cli.report.forest import oriented

    # above 0: estimate 1.5 [1.0, 2.0]; the farthest end (2.0) at +1
    assert oriented(1.5, 1.0, 2.0, 0.0, "above") == pytest.approx((0.75, 0.5, 1.0))
    # below 1.1: ratio 0.9 [0.8, 1.0] holds, so it lies right: distances 0.2, 0.3 and 0.1
    assert oriented(0.9, 0.8, 1.0, 1.1, "below") == pytest.approx((2 / 3, 1 / 3, 1.0))
    # a CI straddling the margin -2: -2.15 [-2.7, -1.55] -> -0.15, -0.7, +0.45 over 0.7
    assert oriented(-2.15, -2.7, -1.55, -2.0, "above") == pytest.approx((-0.15 / 0.7, -1.0, 0.45 / 0.7))
    assert oriented(1.0, 1.0, 1.0, 1.0, "below") == (0.0, 0.0, 0.0)
    e, a, b = oriented(math.nan, math.nan, math.nan, 0.0, "above")
    assert math.isnan(e) and math.isnan(a) and math.isnan(b)


@pytest.mark.parametrize("margin, side", [(-2.0, "above"), (1.1, "below"), (0.0, "above"), (0.1, "below")])
def test_margin_of_reads_back_the_criterion(margin, side):
    assert margin_of(criterion(margin, side)) == (margin, side)


def test_margin_of_refuses_other_text():
    with pytest.raises(ValueError, match="criterion"):
        margin_of("CI is fine")


def _claims():
    holds = Comparison("c15 solved, sins - static15", "difference", 0.7, 0.4, 1.0, criterion(-2, "above"),
                       "holds", "replications (n=10)")
    fails = Comparison("c15 steps, sins / staticH", "ratio", 1.25, 1.2, 1.3, criterion(1.1, "below"),
                       "does not hold", "replications (n=10)", kind="ratio")
    return [Claim("C1", "SINS solves as many.", "set1", "q", "t", "does not hold", comparisons=[holds, fails]),
            Claim("C9", "Not tested here.", "set4", "q", "t", "not run", note="no set4 results")]


def test_forest_has_a_row_per_comparison_under_its_claim(tmp_path):
    from sins_cli.report.figures import FigureDir
    from sins_cli.report.forest import fig_claims_forest, rows_of

    claims = _claims()
    assert [k for k, _ in rows_of(claims)] == ["claim", "comparison", "comparison", "claim"]
    f = fig_claims_forest(claims, FigureDir(tmp_path, ("png", "svg")))
    assert f.stem == "claims_forest"
    assert (tmp_path / "claims_forest.png").read_bytes().startswith(b"\x89PNG")
    assert "<svg" in (tmp_path / "claims_forest.svg").read_text()
    assert "the 2 comparisons" in f.caption and "1 comparisons hold, 1 do not and 0 are inconclusive" in f.caption


def test_one_line_per_claim():
    from sins_cli.report.claims_section import verdict_lines

    assert verdict_lines(_claims()) == [
        "**C1** **does not hold**: SINS solves as many. (1 of 2 comparisons hold)",
        "**C9** **not run**: Not tested here. (no set4 results)"]


def test_verdicts_are_coloured_in_the_html(tmp_path):
    from sins_cli.report.document import Document

    doc = Document("t")
    doc.ul(["**C1** **holds**: a", "**C2** **does not hold**: b", "**C3** **inconclusive**: c"])
    html = doc.html(tmp_path)
    assert '<strong class="v-holds">holds</strong>' in html
    assert '<strong class="v-fails">does not hold</strong>' in html
    assert '<strong class="v-inconclusive">inconclusive</strong>' in html
    assert "<strong>C1</strong>" in html  # other bold text keeps no class
    assert "strong.v-fails{color:#c62828}" in html
    assert doc.markdown().count("**holds**") == 1  # the Markdown itself is unchanged
