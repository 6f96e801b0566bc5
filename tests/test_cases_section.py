"""The paper report's section on what the cases hold (sins_cli/report/cases_section.py), on hand-built
libraries: its numbers are the libraries' own, and the like-case share finds like cases and only them."""

from __future__ import annotations

import numpy as np

from test_cases_explain import DENSE, OPEN, library_of, steady
from sins_cli.report import cases_section as cs
from sins_cli.report.document import Document


def test_the_like_share_counts_rows_with_a_near_row_in_the_other_set():
    a = np.array([[0.1] * 8, [0.9] * 8])
    assert cs._like_share(a, a, 0.15) == 1.0
    assert cs._like_share(a, a + 0.5, 0.15) == 0.0           # every row far from every other
    assert cs._like_share(a, np.array([[0.15] * 8]), 0.15) == 0.5  # only the first is near


def test_the_table_and_the_paper_beside_ours_are_the_libraries_own_numbers(tmp_path):
    short = library_of(DENSE[:2], OPEN[:4], max_size=5)              # lengths 2 and 4
    long_ = library_of(steady(DENSE[0], 12), steady([0.5] * 8, 6), max_size=15)  # 12 and 6
    found = [("15%", "c15", "sins-mc20-ms5-ci4", short), ("50%", "c50", "sins-mc20-ms15-ci4", long_)]
    per, beside = cs.summary(found)
    assert [r["mean_length"] for r in per] == [3.0, 9.0]
    assert [r["cases"] for r in per] == [2, 2]
    assert "mean case length 3.0 of 5 at 15%, 9.0 of 15 at 50%" in beside[0][1]
    # the dense case is in both libraries; the open one only in the first, the medium one only in the second
    assert "50% of the 15% library's cases have a like case in the 50% library, 50% of the 50% library's" \
        in beside[1][1]
    doc = Document("t")
    cs.cases_section(doc, found, tmp_path)
    assert (tmp_path / "cases_explained.csv").is_file() and "| 15% | sins-mc20-ms5-ci4 | 2 |" in doc.markdown()


def test_without_the_libraries_the_section_says_so(tmp_path):
    doc = Document("t")
    cs.cases_section(doc, [], tmp_path)
    assert "Not shown" in doc.markdown() and not (tmp_path / "cases_explained.csv").exists()
