"""The calibration's score and orderings on hand-made stats with known answers, and a tiny
smoke run of its search (pipelines/calibrate.py)."""

import copy
import math

import numpy as np
import pytest

from pipelines import calibrate as cal


def paper_stats():
    return copy.deepcopy(cal.PAPER)


def failed(stats):
    return [d for d, ok, _ in cal.orderings(stats) if not ok]


def test_the_papers_own_rows_score_zero_and_pass_every_ordering():
    stats = paper_stats()
    assert failed(stats) == []
    assert cal.total_score(stats) == pytest.approx(0.0)
    for name in cal.SYSTEMS:
        assert cal.system_score(stats, name) == pytest.approx(0.0)


def test_cell_errors_are_scale_free_with_known_values():
    assert cal.cell_error("steps", 200.0, 100.0) == pytest.approx(math.log(2))
    assert cal.cell_error("distance", 50.0, 100.0) == pytest.approx(-math.log(2))
    assert cal.cell_error("solved", 94.0, 100.0) == pytest.approx(math.log(8 / 2))
    assert cal.cell_error("solved", 100.0, 100.0) == 0.0
    assert cal.cell_error("collisions", 0.0, 3.99) == pytest.approx(math.log(0.5 / 4.49))
    # one cell off by a factor e, weight 1: the score is 1; a distance cell weighs 0.5
    stats = paper_stats()
    stats[(0.15, "static15")]["steps"] *= math.e
    assert cal.system_score(stats, "static15") == pytest.approx(1.0)
    stats = paper_stats()
    stats[(0.5, "staticH")]["distance"] *= math.e
    assert cal.total_score(stats) == pytest.approx(0.5)


@pytest.mark.parametrize("change, broken", [
    ({(0.15, "staticH"): {"collisions": 1.0}}, "staticH the most virtual collisions at 15%"),
    ({(0.5, "static15"): {"collisions": 60.0}}, "staticH the most virtual collisions at 50%"),
    ({(0.5, "static50"): {"solved": 96.0}}, "static50 >= 97% solved at 50%"),
    ({(0.5, "static15"): {"solved": 96.0}}, "static15 at least 5 points below static50 solved at 50%"),
    ({(0.5, "staticH"): {"solved": 95.5}}, "staticH at least 5 points below static50 solved at 50%"),
    ({(0.15, "staticH"): {"steps": 60.0}}, "static15 the fewest steps at 15%"),
    ({(0.5, "staticH"): {"steps": 140.0}}, "static50 the fewest steps at 50%"),
    ({(0.15, "static50"): {"steps": 75.0}}, "static50 1.3-1.8x static15's steps at 15% (paper 1.54x)"),
    ({(0.15, "static50"): {"steps": 130.0}}, "static50 1.3-1.8x static15's steps at 15% (paper 1.54x)"),
])
def test_each_ordering_fails_alone(change, broken):
    stats = paper_stats()
    for key, cells in change.items():
        stats[key].update(cells)
    assert failed(stats) == [broken]
    cells_only = sum(cal.system_score(stats, n) for n in cal.SYSTEMS)
    assert cal.total_score(stats) == pytest.approx(cells_only + cal.ORDER_PENALTY)


def test_choose_picks_each_systems_own_point():
    # three points, each exactly one system's paper rows: choose must assign them
    res = {c: np.array([[cal.PAPER[(c, n)][k] for k in cal.CELLS] for n in cal.SYSTEMS]) for c in cal.CLUTTERS}
    idx, stats, score = cal.choose(res, top_k=3)
    assert idx == {"static15": 0, "static50": 1, "staticH": 2}
    assert score == pytest.approx(0.0)


def test_a_tiny_search_runs_and_writes_its_report(tmp_path):
    budget = {"geometries": 1, "worlds": 2, "points": 4, "stage2_geometries": 1, "stage2_worlds": 2,
              "stage2_seeds": 1, "stage2_local": 1, "stage3_geometries": 1, "stage3_keep": 2, "stage3_worlds": 2,
              "stage3_seeds": 2, "verify_worlds": 2, "verify_seeds": 2}
    out = tmp_path / "calibration.md"
    best, stats = cal.main(workers=1, out=str(out), budget=budget)
    assert set(best["params"]) == set(cal.SYSTEMS)
    assert set(stats) == {(c, n) for c in cal.CLUTTERS for n in cal.SYSTEMS}
    text = out.read_text()
    assert "## The paper's orderings" in text and "## Score" in text
    assert out.with_suffix(".json").exists()
