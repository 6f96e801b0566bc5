"""The evidence behind a claim that does not hold (sins_cli/evidence.py), on frames of known answer."""

import pandas as pd

from sins_cli.analysis import claims as C
from sins_cli.analysis import verdicts as V
from sins_cli.analysis.comparisons import Comparison
from sins_cli.analysis import evidence as E
from sins_cli.analysis.controls import Control


def _set2_rows():
    rows = []
    # max-cases 2 fills at world 1 in replication 0 and at world 2 in replication 1; max-cases 4 never fills
    sizes = {("sins-mc2-ms5-ci4", 0): [1, 2, 2, 2], ("sins-mc2-ms5-ci4", 1): [1, 1, 2, 2],
             ("sins-mc4-ms5-ci4", 0): [1, 2, 3, 3], ("sins-mc4-ms5-ci4", 1): [2, 2, 3, 3]}
    for (point, rep), size in sizes.items():
        for w, n in enumerate(size):
            rows.append({"point": point, "sequence": "c15", "replication": rep, "world_index": w, "clutter": 0.15,
                         "n_cases": n, "created": n - (size[w - 1] if w else 0), "steps": 10, "solved": True})
    return pd.DataFrame(rows)


def test_library_fill_finds_the_first_full_world():
    fill = E.library_fill(_set2_rows()).set_index("max_cases")
    assert fill.loc[2, "full_at"] == 1.5 and fill.loc[2, "fills"] == 1.0
    assert fill.loc[4, "fills"] == 0.0 and pd.isna(fill.loc[4, "full_at"])
    assert fill.loc[2, "created_after_20"] == 0.0


def test_why_names_failed_parts_and_the_controls():
    comp_ok = Comparison("a", "difference", 1.0, 0.5, 1.5, "CI lower bound > 0", V.HOLDS, "u")
    comp_bad = Comparison("b", "difference", -1.0, -1.5, -0.5, "CI lower bound > 0", V.FAILS, "u")
    claim = C.Claim("C1", "text", "set1", "q", "t", verdict=V.FAILS, comparisons=[comp_ok, comp_bad])
    held = C.Claim("C2", "text", "set1", "q", "t", verdict=V.HOLDS, comparisons=[comp_ok])
    controls = [Control("C1", "x", V.HOLDS, V.HOLDS), Control("C1", "y", V.FAILS, V.HOLDS)]
    items = E.why([claim, held], controls, {})
    assert [i[0] for i in items] == ["C1"]
    text = " ".join(items[0][2])
    assert "1 of its 2 controls" in text and "not trustworthy" in text
    assert "b: " in text and "a: " not in text
