"""The search for a reading that brings the paper's SINS rows back (D149): its space, draws, distance and rule,
its report section, and (slow) the stage end to end on a tiny budget."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from sins_cli.analysis import reachability as RA
from sins_cli.report.document import Document


def test_the_space_is_d149s():
    # 6 good_motion values, eight settings of two values, sensor range and density norm of three each
    assert RA.space_size() == 6 * 2 ** 8 * 3 * 3 == 13824
    for i in (0, 1, 777, 13823):
        assert RA.index_of(RA.reading_of(i)) == i
    assert RA.changes(RA.DEFAULTS) == []


def test_the_draws_are_the_defaults_then_distinct_others_from_their_own_seed():
    got = RA.draws()
    assert got[0] == RA.DEFAULTS and len(got) == 1 + RA.BUDGET
    idx = [RA.index_of(r) for r in got]
    assert len(set(idx)) == len(idx)  # without replacement, the defaults once
    assert RA.draws() == got and RA.draws(seed=RA.SEARCH_SEED + 1) != got


def test_the_distance_is_the_mean_absolute_log_ratio():
    paper = {(0.15, "avg_steps"): 100.0, (0.5, "avg_steps"): 50.0}
    ours = {(0.15, "avg_steps"): 200.0, (0.5, "avg_steps"): 25.0}
    assert RA.distance(ours, paper) == pytest.approx(math.log(2))
    assert RA.distance({(0.15, "avg_steps"): 0.0, (0.5, "avg_steps"): 50.0}, paper) == pytest.approx(
        abs(math.log(RA.FLOOR)) / 2)
    assert math.isnan(RA.distance({(0.15, "avg_steps"): 1.0}, paper))


def _search(d0, s0, d1, s1, d2=None):
    rows = [{"draw": 0, "changes": "(the defaults)", "n_changes": 0, "distance": d0, "spread": s0},
            {"draw": 1, "changes": "a=1 b=2", "n_changes": 2, "distance": d1, "spread": s1}]
    if d2 is not None:
        rows.append({"draw": 2, "changes": "a=1", "n_changes": 1, "distance": d2, "spread": s1})
    return pd.DataFrame(rows)


def test_the_winner_and_whether_the_paper_comes_back():
    best, back = RA.winner(_search(0.40, 0.05, 0.20, 0.10))
    assert int(best["draw"]) == 1 and back  # 0.40 - 0.20 = 0.20 > max(0.05, 0.10)
    best, back = RA.winner(_search(0.40, 0.05, 0.32, 0.10))
    assert int(best["draw"]) == 1 and not back  # 0.08 is inside the larger range, 0.10
    best, back = RA.winner(_search(0.40, 0.05, 0.20, 0.10, d2=0.20))
    assert int(best["draw"]) == 2  # a tie: the fewest changes from the defaults
    best, back = RA.winner(_search(0.10, 0.05, 0.20, 0.10))
    assert int(best["draw"]) == 0 and not back  # the defaults are closest: nothing comes back


def test_the_section_without_and_with_the_searchs_files(tmp_path):
    from sins_cli.report.reachability import reachability_section

    doc = Document("t")
    assert not reachability_section(doc, tmp_path / "results", tmp_path)
    assert "Not computed" in doc.markdown() and "0." not in doc.markdown()
    root = tmp_path / "results" / "reachability"
    root.mkdir(parents=True)
    search = _search(0.40, 0.05, 0.20, 0.10).assign(winner=[False, True], paper_back=[True, True])
    cells = pd.DataFrame([{"draw": d, "clutter": 0.15, "estimator": "avg_steps", "ours": v, "paper": 68.9,
                           "ratio": v / 68.9} for d, v in ((0, 120.0), (1, 80.0))])
    claims = pd.DataFrame([{"claim": "C1", "default_verdict": "holds", "fitted_verdict": "does not hold"},
                           {"claim": "C3", "default_verdict": "holds", "fitted_verdict": "holds"}])
    for name, df in (("search", search), ("cells", cells), ("claims", claims)):
        df.to_parquet(root / f"{name}.parquet")
    doc = Document("t")
    assert reachability_section(doc, tmp_path / "results", tmp_path)
    text = doc.markdown()
    assert "the paper comes back" in text and "draw 1 (a=1 b=2), is 0.200" in text
    assert "1 of 2 take another verdict than under the defaults (C1 holds -> does not hold)" in text
    assert "| 1.74 | 1.16 |" in text  # 120 / 68.9 and 80 / 68.9
    assert (tmp_path / "reachability_claims.csv").is_file()


@pytest.mark.slow
def test_the_stage_runs_a_tiny_search_and_the_winner(tmp_path):
    from pipelines import reachability as R

    ov = ["worlds=4", "replications=2", f"results_dir={tmp_path / 'r'}", f"reports_dir={tmp_path / 'p'}"]
    R.run(ov, quiet=True, budget=1, worlds=3, replications=2)
    root = tmp_path / "r" / "reachability"
    search = pd.read_parquet(root / "search.parquet")
    assert list(search["draw"]) == [0, 1] and search["winner"].sum() == 1
    cells = pd.read_parquet(root / "cells.parquet")
    assert len(cells) == 2 * 10  # two readings x ten SINS cells
    claims = pd.read_parquet(root / "claims.parquet")
    assert set(claims["claim"]) >= {"C1", "C3", "C5"} and (claims["label"] == RA.FITTED).all()


def test_the_paper_reports_cache_reads_the_searchs_and_the_grids_files(tmp_path):
    """A new or changed file of results/reachability/ or results/robustness/ changes what the paper report's
    cache keys on, so the report is rebuilt (it reads them)."""
    from types import SimpleNamespace

    from pipelines.report import _beside_digests

    cfg = SimpleNamespace(results_dir=tmp_path)
    before = _beside_digests(cfg)
    (tmp_path / "reachability").mkdir()
    (tmp_path / "reachability" / "search.parquet").write_bytes(b"one")
    after = _beside_digests(cfg)
    assert "reachability/search.parquet" in after and after != before
    (tmp_path / "reachability" / "search.parquet").write_bytes(b"two")
    assert _beside_digests(cfg) != after
    (tmp_path / "robustness").mkdir()
    (tmp_path / "robustness" / "attribution.parquet").write_bytes(b"x")
    assert "robustness/attribution.parquet" in _beside_digests(cfg)


def test_the_readmes_sentences_on_the_attribution_and_the_search_count_their_tables():
    from sins_cli.report.findings_short import attribution_sentence, reachability_sentence

    cells = pd.DataFrame({"ratio": [1.0, 1.5, 0.5, 1.3, float("nan")],
                          "outside": [False, True, True, True, False],
                          "cause": [None, "the calibration", None, "the calibration", None]})
    got = attribution_sentence(cells)
    assert "3 of the 4 cells" in got and "the calibration 2, unexplained 1" in got
    search = _search(0.40, 0.05, 0.32, 0.10).assign(winner=[False, True], paper_back=[False, False])
    got = reachability_sentence(search)
    assert "2 readings" in got and "distance 0.320 against the defaults' 0.400" in got and "does not come back" in got
    assert "the paper comes back" in reachability_sentence(search.assign(paper_back=[True, True]))
    assert attribution_sentence(None) is None and reachability_sentence(None) is None
