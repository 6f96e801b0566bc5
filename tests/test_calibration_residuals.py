"""The calibration's residuals (D145-D147): the 20% band, reachable alone, cannot be reached, which cells pull
against which, on a hand-made calibration whose answers are worked out here; and the paper report's section
written from the committed docs/calibration.json."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd
import pytest

from sins_cli.analysis import calibration_residuals as CR
from sins_cli.report import calibration_residuals as section
from sins_cli.report.document import Document
from sins_cli.report.figures import FigureDir
from sins_cli.report.paper import calibration_section

ROOT = Path(__file__).resolve().parents[1]
CALIBRATION = ROOT / "docs" / "calibration.json"

SYSTEMS = ("static15", "static50", "staticH")
CLUTTERS = (0.15, 0.5)
NAMES = ("solved", "steps", "distance", "ratio", "collisions")
PAPER = {(s, c, k): 10.0 for s in SYSTEMS for c in CLUTTERS for k in NAMES}  # every paper cell 10

A = ("static15", 0.15, "steps")  # reachable alone, at no cost elsewhere
X = ("static50", 0.5, "solved")  # X and Y pull against each other
Y = ("staticH", 0.15, "distance")
Z = ("static15", 0.5, "ratio")
U = ("staticH", 0.5, "collisions")  # no candidate reaches it


def stats(ratios: dict) -> dict:
    """The calibration's stored form: every cell at the paper's value (ratio 1) but the ``ratios`` given."""
    out = {}
    for s in SYSTEMS:
        for c in CLUTTERS:
            out[f"{c}|{s}"] = {k: 10.0 * ratios.get((s, c, k), 1.0) for k in NAMES}
    return out


CHOSEN = {A: 2.0, X: 1.5, Y: 1.5, U: 3.0}  # the verification: 26 cells within 20%


def calibration() -> dict:
    def entry(ratios, score):
        return {"geometry": {}, "params": {}, "stats": stats({**CHOSEN, **ratios}), "score": score, "failures": []}

    return {
        "verification": stats(CHOSEN),
        "stage1": [entry({X: 1.1, Y: 3.0}, 5.0),              # c1: reaches X, Y 2 x farther
                   entry({X: 3.0, Y: 1.0, U: 2.5}, 6.0),      # c2: reaches Y, X 2 x farther; U closest here
                   entry({X: 1.0, Z: 4.0}, 7.0)],             # c4: closest on X, but Z 4 x off
        "stage2": [entry({A: 1.0}, 3.0)],                     # c3: reaches A, nothing else moves
        "stage3": [entry({}, 2.0), entry({}, 1.0)],           # the chosen: the lower score, stage3[1]
        "budget": {"worlds": 30, "stage2_worlds": 200, "stage3_worlds": 300},
    }


def row(df: pd.DataFrame, cell) -> pd.Series:
    return df[df["cell"] == CR.cell_label(cell)].iloc[0]


def test_cells_are_placed_within_reachable_alone_or_unreached():
    df = CR.residuals(calibration(), PAPER)
    assert len(df) == 30 and int(df["within"].sum()) == 26
    assert CR.chosen_name(calibration()) == "stage3[1]"
    assert set(df.loc[~df["within"], "cell"]) == {CR.cell_label(c) for c in (A, X, Y, U)}
    a = row(df, A)
    assert a["status"] == CR.ALONE and a["ratio"] == pytest.approx(2.0)
    assert a["reaching_candidate"] == "stage2[0]" and a["reaching_ratio"] == pytest.approx(1.0)
    assert a["reaching_cost"] == pytest.approx(0.0) and a["pulls_against"] == ""
    u = row(df, U)
    assert u["status"] == CR.UNREACHED and not u["reachable_alone"] and u["reaching_candidate"] == ""
    assert u["closest_candidate"] == "stage1[1]" and u["closest_ratio"] == pytest.approx(2.5)


def test_two_cells_pull_against_each_other():
    df = CR.residuals(calibration(), PAPER)
    x, y = row(df, X), row(df, Y)
    # X: c4 (stage1[2]) is closest on it, but costs Z log 4; c1 (stage1[0]) costs Y only log 3 - log 1.5 = log 2
    assert x["closest_candidate"] == "stage1[2]"
    assert x["reaching_candidate"] == "stage1[0]" and x["reaching_ratio"] == pytest.approx(1.1)
    assert x["reaching_cost"] == pytest.approx(math.log(2))
    assert x["pulls_against"] == f"{CR.cell_label(Y)} (+{math.log(2):.2f})"
    # Y: c2 (stage1[1]) moves X from 1.5 to 3 (log 2 farther) and brings U nearer (not a cost)
    assert y["reaching_candidate"] == "stage1[1]" and y["reaching_cost"] == pytest.approx(math.log(2))
    assert y["pulls_against"] == f"{CR.cell_label(X)} (+{math.log(2):.2f})"


def test_the_band_is_symmetric_in_log():
    ratios = {A: 1.2, X: 1.21, Y: 0.84, Z: 0.83, U: 0.8}
    cal = calibration()
    cal["verification"] = stats(ratios)
    df = CR.residuals(cal, PAPER)
    assert [bool(row(df, c)["within"]) for c in (A, X, Y, Z, U)] == [True, False, True, False, False]


def test_the_most_cells_together():
    # the chosen has A, X, Y, U outside (26 within); c1 brings X in and leaves A, Y, U out (27), c2 brings Y in
    # (A, X, U out: 27), c3 brings A in (X, Y, U out: 27), c4 brings X in and puts Z out (A, Y, Z, U: 26)
    assert CR.most_together(calibration(), PAPER) == (27, ["stage1[0]", "stage1[1]", "stage2[0]"])


def test_the_tradeoff_matrix_orders_candidates_by_score():
    rows, columns, values, chosen = CR.tradeoff_matrix(calibration(), PAPER)
    assert columns == ["verification", "stage3[1]", "stage3[0]", "stage2[0]", "stage1[0]", "stage1[1]", "stage1[2]"]
    assert chosen == "stage3[1]" and values.shape == (30, 7)
    assert values[rows.index(CR.cell_label(Z)), columns.index("stage1[2]")] == pytest.approx(math.log(4))


def test_paper_cells_from_the_long_tables():
    tables = pd.DataFrame([{"table": 2 if c == 0.15 else 3, "clutter": c, "estimator": CR.ESTIMATOR[k],
                            **{s: 10.0 * (1 + SYSTEMS.index(s)) for s in SYSTEMS}} for c in CLUTTERS for k in NAMES])
    got = CR.paper_cells(tables)
    assert got[("staticH", 0.5, "collisions")] == 30.0 and len(got) == 30
    with pytest.raises(ValueError, match="avg_steps row of static15 at 15%"):
        CR.paper_cells(tables[tables["estimator"] != "avg_steps"])


def test_a_broken_calibration_names_what_is_missing():
    cal = calibration()
    del cal["verification"]
    with pytest.raises(ValueError, match="no verification"):
        CR.residuals(cal, PAPER)
    cal = calibration()
    del cal["stage1"][1]["stats"]["0.5|staticH"]
    with pytest.raises(ValueError, match=r"stage1\[1\]: no solved of staticH at 50%"):
        CR.residuals(cal, PAPER)


def test_the_section_from_a_hand_made_calibration(tmp_path):
    path = tmp_path / "calibration.json"
    path.write_text(json.dumps(calibration()))
    doc = Document("t")
    assert section.residuals_section(doc, tmp_path / "tables", FigureDir(tmp_path / "figures"), path, PAPER)
    md = doc.markdown()
    assert "26 of the 30 static cells lie within 20%" in md
    assert "3 more can each be reached alone" in md
    assert f"1 cannot be reached within the searched space (no stored candidate has them within 20%): " \
           f"{CR.cell_label(U)}." in md
    assert "stage1[0]: 30 worlds per clutter, no ordering failed" in md
    assert (tmp_path / "figures" / "calibration_tradeoff.png").is_file()
    assert len(pd.read_csv(tmp_path / "tables" / "calibration_residuals.csv")) == 30


def test_without_the_calibration_the_section_says_so_and_writes_no_table(tmp_path):
    (tmp_path / "tables").mkdir()
    stale = tmp_path / "tables" / "calibration_residuals.csv"
    stale.write_text("old\n")
    doc = Document("t")
    assert not section.residuals_section(doc, tmp_path / "tables", FigureDir(tmp_path / "figures"),
                                         tmp_path / "none.json")
    assert "no calibration output" in doc.markdown() and not stale.exists()


class _NoResults:
    manifests: dict = {}

    def present(self):
        return []


def test_the_paper_reports_section_from_the_committed_calibration(tmp_path):
    doc = Document("t")
    calibration_section(doc, _NoResults(), tmp_path / "tables", FigureDir(tmp_path / "figures"), CALIBRATION)
    md = doc.markdown()
    df = pd.read_csv(tmp_path / "tables" / "calibration_residuals.csv")
    assert len(df) == 30 and (tmp_path / "figures" / "calibration_tradeoff.png").is_file()
    # one cell by hand: static15's steps at 15% is the verification's over the paper's 69.1
    stored = json.loads(CALIBRATION.read_text())
    ours = stored["verification"]["0.15|static15"]["steps"]
    got = df[df["cell"] == "static15 15% steps"].iloc[0]
    assert got["ratio"] == pytest.approx(ours / 69.1)
    # the sentences' counts are the table's, recounted here from its ratios
    within = int((df["ratio"].map(lambda r: abs(math.log(r))) <= math.log(1.2)).sum())
    assert f"{within} of the 30 static cells lie within 20%" in md
    alone = df[~df["within"] & df["reachable_alone"]]
    assert f"{len(alone)} more can each be reached alone" in md
    assert set(df["status"]) <= {CR.WITHIN, CR.ALONE, CR.UNREACHED}
