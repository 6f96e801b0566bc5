"""Why our numbers differ from the paper's (D143, D144): synthetic cells whose answers are worked out by hand."""

from __future__ import annotations

import math

import pandas as pd
import pytest
from scipy import stats

from sins_cli.analysis import attribution as A

T1 = 12.706204736174698  # Student's t, 97.5%, 1 degree of freedom (tables)

# a paper of our own: Table 2 only, the systems' printed values
PAPER = pd.DataFrame([
    {"table": 2, "clutter": 0.15, "estimator": "percent_solved", "static15": 99.5, "static50": 100.0,
     "staticH": 98.5, "random": 99.0, "sins": 99.5},
    {"table": 2, "clutter": 0.15, "estimator": "avg_steps", "static15": 69.1, "static50": 106.4,
     "staticH": 108.5, "random": 73.8, "sins": 68.9},
    {"table": 2, "clutter": 0.15, "estimator": "avg_distance", "static15": 49.9, "static50": 71.8,
     "staticH": 49.8, "random": 56.5, "sins": 51.5},
    {"table": 2, "clutter": 0.15, "estimator": "avg_virtual_collisions", "static15": 0.85, "static50": 1.53,
     "staticH": 3.99, "random": 2.66, "sins": 0.62},
    {"table": 2, "clutter": 0.15, "estimator": "avg_time_ms", "static15": 57.0, "static50": 90.0,
     "staticH": 210.0, "random": 94.0, "sins": 513.0},
])
KINDS = {"baseline": "baseline", "seed-1": "seed", "good_motion_0.5": "reading", "far": "reading",
         "no_overlap": "reading"}
OVERRIDES = {"good_motion_0.5": ["sins.good_motion=0.5"], "far": ["sins.replacement=least_used"],
             "no_overlap": ["world.allow_overlap=false"]}


def rows(estimator, system, **by_condition):
    """Long rows of one cell: condition -> its values by replication 0, 1, ..."""
    return [{"table": 2, "clutter": 0.15, "estimator": estimator, "system": system,
             "condition": c.replace("gm05", "good_motion_0.5"), "replication": r, "value": v}
            for c, vs in by_condition.items() for r, v in enumerate(vs)]


def attribute(*cells):
    values = pd.DataFrame([r for c in cells for r in c])
    got, conds = A.attribute(values, PAPER, KINDS, OVERRIDES)
    return got.set_index(["estimator", "system"]), conds


def test_a_reading_that_moves_the_cell_exactly_to_the_paper_is_chosen_and_named():
    # SINS's steps: ours 91 (90, 92) against 68.9 -> 1.3208, outside; good_motion_0.5 gives 68.9 exactly
    cells, _ = attribute(rows("avg_steps", "sins", baseline=[90, 92], gm05=[68.0, 69.8], far=[80, 82],
                              **{"seed-1": [100, 101]}),
                         rows("avg_steps", "static15", baseline=[69, 69.2], gm05=[69, 69.2]))
    r = cells.loc[("avg_steps", "sins")]
    assert r["ours"] == pytest.approx(91.0)
    assert r["ratio"] == pytest.approx(91 / 68.9)
    assert bool(r["outside"])
    assert r["best_condition"] == "good_motion_0.5"
    assert r["best_value"] == pytest.approx(68.9)
    assert r["left"] == pytest.approx(1.0)
    # paired differences -22.0 and -22.2: mean -22.1, sd 0.1414, se 0.1, t(1) 12.706
    assert r["best_effect"] == pytest.approx(-22.1)
    assert r["effect_lo"] == pytest.approx(-22.1 - T1 * 0.1)
    assert r["effect_hi"] == pytest.approx(-22.1 + T1 * 0.1)
    assert r["best_ci_method"] == "paired t"
    assert r["cause"] == "reading good_motion_0.5" and r["cause_kind"] == "reading"
    assert r["cause_effect"] == pytest.approx(68.9 / 91)
    assert r["cause_left"] == pytest.approx(1.0)


def test_a_cell_inside_the_band_gets_no_cause():
    cells, _ = attribute(rows("percent_solved", "sins", baseline=[99, 100], gm05=[90, 91]))
    r = cells.loc[("percent_solved", "sins")]
    assert r["ratio"] == pytest.approx(1.0)
    assert not bool(r["outside"])
    assert r["cause"] == "" and r["cause_kind"] == ""
    assert r["best_condition"] == "none"  # 90.5 is farther from 99.5


def test_a_static_cells_ratio_is_its_calibration_residual():
    # static15's virtual collisions: ours 3.85 against 0.85; no reading moves it
    cells, _ = attribute(rows("avg_virtual_collisions", "static15", baseline=[3.8, 3.9], gm05=[3.8, 3.9]))
    r = cells.loc[("avg_virtual_collisions", "static15")]
    assert r["cause"] == "the calibration"
    assert r["cause_effect"] == pytest.approx(3.85 / 0.85)
    assert r["cause_effect"] == pytest.approx(r["ratio"])
    assert math.isnan(r["cause_left"])


def test_a_sins_cell_whose_static_is_off_by_about_the_same_factor_is_the_calibration():
    # static15 4.5294x the paper's collisions, SINS 4.0x (2.48 / 0.62): 4.0 / 4.5294 = 0.8831 is left
    cells, _ = attribute(rows("avg_virtual_collisions", "static15", baseline=[3.8, 3.9]),
                         rows("avg_virtual_collisions", "sins", baseline=[2.40, 2.56], far=[2.40, 2.56]))
    r = cells.loc[("avg_virtual_collisions", "sins")]
    assert r["ratio"] == pytest.approx(4.0)
    assert r["cause"] == "the calibration (static15)"
    assert r["cause_condition"] == "static15"
    assert r["cause_effect"] == pytest.approx(3.85 / 0.85)
    assert r["cause_left"] == pytest.approx(4.0 * 0.85 / 3.85)


def test_a_static_off_the_other_way_or_by_too_little_explains_nothing():
    # SINS 1.3786x the paper's distance (71 / 51.5); static15 at 50.0 / 49.9, a residual of 0.2%
    cells, _ = attribute(rows("avg_distance", "static15", baseline=[50, 50]),
                         rows("avg_distance", "sins", baseline=[70, 72], **{"seed-1": [51, 52]}))
    r = cells.loc[("avg_distance", "sins")]
    assert r["cause"] == "unexplained"
    assert r["cause_left"] == pytest.approx(71 / 51.5)
    # another root seed moves it to 51.5 (1.0): the best condition, never a cause
    assert r["best_condition"] == "seed-1"
    assert r["left"] == pytest.approx(51.5 / 51.5)
    assert r["best_ci_method"] == "Welch t"
    # Welch: variances 2 and 0.5 over 2 each: se^2 = 1 + 0.25; df = 1.25^2 / (1 + 0.0625) = 1.470588
    half = stats.t.ppf(0.975, 1.5625 / 1.0625) * math.sqrt(1.25)
    assert r["best_effect"] == pytest.approx(-19.5)
    assert r["effect_lo"] == pytest.approx(-19.5 - half)
    assert r["effect_hi"] == pytest.approx(-19.5 + half)


def test_a_reading_inside_the_band_whose_interval_covers_zero_is_no_cause():
    # good_motion_0.5 averages 55 (1.068x the paper's 51.5) but its differences are -50 and +18: mean -16
    cells, _ = attribute(rows("avg_distance", "static15", baseline=[50, 50]),
                         rows("avg_distance", "sins", baseline=[70, 72], gm05=[20, 90]))
    r = cells.loc[("avg_distance", "sins")]
    assert r["best_condition"] == "good_motion_0.5"
    assert r["effect_lo"] == pytest.approx(-16 - T1 * 34) and r["effect_hi"] == pytest.approx(-16 + T1 * 34)
    assert r["cause"] == "unexplained"


def test_a_reading_of_the_world_is_the_world_reconstruction_and_comes_before_the_calibration():
    # static15's steps 100 / 69.1 = 1.4472, outside; no_overlap brings it to 70 / 69.1 = 1.0130
    cells, _ = attribute(rows("avg_steps", "static15", baseline=[99, 101], no_overlap=[69, 71]))
    r = cells.loc[("avg_steps", "static15")]
    assert r["cause"] == "the world reconstruction (no_overlap)" and r["cause_kind"] == "world"
    assert r["cause_effect"] == pytest.approx(70 / 100)
    assert r["cause_left"] == pytest.approx(70 / 69.1)


def test_the_time_row_is_never_attributed():
    cells, conds = attribute(rows("avg_time_ms", "sins", baseline=[5, 6], gm05=[513, 513]))
    r = cells.loc[("avg_time_ms", "sins")]
    assert r["cause"] == "n/a" and r["best_condition"] == "n/a"
    assert not bool(r["outside"]) and math.isnan(r["ratio"])
    assert r["ours"] == pytest.approx(5.5) and r["paper"] == pytest.approx(513.0)
    assert conds["effect"].isna().all()


def test_claims_name_the_causes_of_the_outside_cells_they_read():
    cells, _ = attribute(rows("avg_virtual_collisions", "static15", baseline=[3.8, 3.9]),
                         rows("avg_virtual_collisions", "sins", baseline=[2.40, 2.56]),
                         rows("percent_solved", "sins", baseline=[99, 100]),
                         rows("percent_solved", "static15", baseline=[99, 100]))

    class Comp:
        def __init__(self, label):
            self.label = label

    class Claim:
        def __init__(self, id_, labels):
            self.id, self.comparisons = id_, [Comp(x) for x in labels]

    claims = [Claim("C3", ["c15 virtual collisions, sins - static15"]), Claim("C1", ["c15 solved, sins - static15"]),
              Claim("C6", ["c15 10-20 cases learns: gain over the reference, worlds 40-199"])]
    reads = A.claim_reads(claims)
    assert reads["C3"] == [(0.15, "avg_virtual_collisions", "sins"), (0.15, "avg_virtual_collisions", "static15")]
    assert "C6" not in reads
    got = A.claim_causes(cells.reset_index(), reads)
    assert got == {"C3": "the calibration (static15); the calibration"}


# --- the paper report's section ---------------------------------------------------------------------------

SINS = "sins-mc10-ms5-ci4"


def set1_frame(sins_steps=(130.0, 150.0)):
    """Set 1 of 2 replications x 1 world per system and clutter: every estimator the paper's, but SINS's
    steps at 15% (140 on average against 68.9: 2.03x)."""
    paper = pd.read_csv(__import__("io").StringIO(
        (__import__("importlib").resources.files("sins_cli") / "data" / "paper_tables.csv").read_text()))
    rows = []
    for clutter, seq in ((0.15, "c15"), (0.5, "c50")):
        p = paper[paper["clutter"] == clutter].set_index("estimator")
        for system in ("static15", "static50", "staticH", "random", "sins"):
            for rep in (0, 1):
                steps = float(p.loc["avg_steps", system])
                if system == "sins" and clutter == 0.15:
                    steps = sins_steps[rep]
                rows.append({"point": SINS if system == "sins" else system, "sequence": seq, "replication": rep,
                             "world_index": 0, "clutter": clutter, "solved": True, "steps": steps,
                             "distance": float(p.loc["avg_distance", system]),
                             "actual_optimal_ratio": float(p.loc["avg_actual_optimal", system]),
                             "virtual_collisions": float(p.loc["avg_virtual_collisions", system]),
                             "time_ms": 1.0})
    return pd.DataFrame(rows)


def report_parts(tmp_path, frames):
    from sins_cli.report.document import Document
    from sins_cli.report.figures import FigureDir
    from sins_cli.report.results import Results

    res = Results(tmp_path / "results", list(frames), frames=frames, manifests={e: {} for e in frames})
    tables, figures = tmp_path / "tables", FigureDir(tmp_path / "figures")
    tables.mkdir(parents=True)
    figures.path.mkdir(parents=True)
    return Document("t"), res, tables, figures


def test_without_the_grid_the_section_says_to_run_it_and_writes_no_number(tmp_path):
    from sins_cli.report.attribution import attribution_section

    doc, res, tables, figures = report_parts(tmp_path, {"set1": set1_frame()})
    assert attribution_section(doc, res, tables, figures) == {}
    text = doc.markdown()
    assert "## Why our numbers differ from the paper's" in text and "run `sins robustness`" in text
    assert not any(ch.isdigit() for ch in text.split("paper's", 1)[1].replace("Tables 2-3", ""))
    assert not list(tables.iterdir()) and not list(figures.path.iterdir())


def test_the_section_counts_its_sentences_from_the_table_and_a_stale_store_says_so(tmp_path):
    from sins_cli.report import attribution as R
    from sins_cli.report.document import Document
    from sins_cli.report.results import Results

    set1 = set1_frame()
    base = R.cell_values(set1).assign(condition="baseline")
    # a reading that brings SINS's steps at 15% to 80 (1.161x the paper's), paired differences -60 and -60
    reading = R.cell_values(set1_frame(sins_steps=(70.0, 90.0))).assign(condition="good_motion_0.5")
    cells, conds = A.attribute(pd.concat([base, reading]), R.paper_tables(), {"good_motion_0.5": "reading"},
                               {"good_motion_0.5": ["sins.good_motion=0.5"]})
    R.store_attribution(tmp_path / "results", cells, conds)
    doc, res, tables, figures = report_parts(tmp_path, {"set1": set1})
    R.attribution_section(doc, res, tables, figures)
    text = doc.markdown()
    # 50 cells but time; 1 outside (SINS's steps at 15%), the reading its cause
    assert "1 of the 50 cells of Tables 2-3 lie outside [0.8, 1.25]" in text
    assert "Their causes by D144's rule: reading good_motion_0.5 1." in text
    assert "1 of the 1 outside cells move toward the paper under some condition; 1 of them into the band." in text
    assert ("| 2 | steps | sins | 140 | 68.9 | **2.03** | good_motion_0.5 | -60 [-60, -60] (paired t) | 1.16 | "
            "reading good_motion_0.5, x0.571, 1.16 left |") in text
    got = pd.read_csv(tables / "attribution.csv")
    assert len(got) == 60 and int(got["outside"].sum()) == 1
    assert (figures.path / "attribution.png").is_file()
    # the same store beside other results (SINS at the paper's steps): stale, no number
    doc2, res2, tables2, figures2 = report_parts(tmp_path / "other", {"set1": set1_frame(sins_steps=(68.9, 68.9))})
    res2.results_dir = tmp_path / "results"
    assert R.attribution_section(doc2, res2, tables2, figures2) == {}
    assert "stale" in doc2.markdown() and not list(tables2.iterdir())
    # and a stale section beside the first report's files removes them
    R.attribution_section(Document("t"), Results(tmp_path / "results", ["set1"], frames={"set1": set1_frame((1.0, 1.0))},
                                                 manifests={"set1": {}}), tables, figures)
    assert not (tables / "attribution.csv").exists() and not (figures.path / "attribution.png").exists()


def test_a_condition_reads_the_estimators_with_its_own_settings():
    from sins_cli.analysis.estimators import DEFAULT_SETTINGS
    from sins_cli.report.attribution import settings_of

    assert settings_of(DEFAULT_SETTINGS, ["estimators.ratio_over=solved"]).ratio_over == "solved"
    assert settings_of(DEFAULT_SETTINGS, ["sins.good_motion=0.5"]) is DEFAULT_SETTINGS


def test_a_subset_of_the_configured_grid_says_so():
    from sins_cli.report.attribution import partial_sentence

    conds = pd.DataFrame({"condition": ["baseline", "baseline", "seed-1", "good_motion_0.5", "ratio_over_solved"],
                          "kind": ["baseline", "baseline", "seed", "reading", "check"]})
    assert partial_sentence(conds, {"seeds": 4, "readings": 15}) == [
        "A partial grid: 2 of 4 root seeds and 1 of 15 readings (run `sins robustness` for the rest)."]
    assert partial_sentence(conds, {"seeds": 2, "readings": 1}) == []
    assert partial_sentence(conds, None) == []
