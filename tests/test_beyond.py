"""The beyond stage: its own settings, the static-best search, the bootstrap verdicts,
the transfer runs and a small end-to-end run of every part with its report."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from pipelines import beyond
from sins_cli.analysis import replications as R
from sins_cli.analysis import verdicts as V
from sins_cli.kernels.learning import explore_schemas, reject_value
from sins_cli.model.seeding import world_seed
from sins_cli.run.store import load_manifest, read_metrics

TINY_SEARCH = ["beyond.search.points=4", "beyond.search.refine_rounds=1", "beyond.search.refine_points=2",
               "beyond.search.worlds=4", "beyond.search.finalists=2", "beyond.search.select_worlds=4"]


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("beyond")
    overrides = ["worlds=5", "replications=2", "executor=serial", "quiet=true", "max_steps=300",
                 f"results_dir={root / 'results'}", f"reports_dir={root / 'reports'}"] + TINY_SEARCH
    path = beyond.run(overrides)
    return root, overrides, path


def test_own_settings_take_beyond_overrides():
    hydra, own = beyond.split_overrides(["worlds=7", "beyond.search.points=12", "beyond.bootstrap.seed=5",
                                         "experiment=set1"])
    assert hydra == ["worlds=7"]
    assert own["search"]["points"] == 12 and own["bootstrap"]["seed"] == 5
    assert own["search"]["worlds"] == beyond.DEFAULTS["search"]["worlds"]
    with pytest.raises(ValueError, match="beyond.search.pointz: unknown key"):
        beyond.split_overrides(["beyond.search.pointz=3"])


def test_training_and_test_worlds_come_from_different_streams():
    train = {world_seed(0, beyond.TRAIN_STREAM, f"search-c15", 0, i) for i in range(50)}
    test = {world_seed(0, beyond.TEST_STREAM, "c15", r, i) for r in range(3) for i in range(50)}
    assert not train & test


def test_paired_bootstrap_and_verdicts():
    a = pd.Series([10.0, 12.0, 11.0, 13.0], index=[0, 1, 2, 3])
    b = pd.Series([8.0, 9.0, 10.0, 9.0], index=[0, 1, 2, 3])
    est, lo, hi, n = R.paired_difference(a, b, "k")
    assert est == pytest.approx(2.5) and n == 4
    # the differences are 2, 3, 1, 4: every resampled mean lies in [1, 4]
    assert 1.0 <= lo < est < hi <= 4.0
    assert R.paired_difference(a, b, "k") == (est, lo, hi, n)  # seeded
    assert V.direction_verdict(lo, hi, +1) == V.BETTER and V.direction_verdict(lo, hi, -1) == V.WORSE
    assert V.direction_verdict(-1.0, 2.0, +1) == V.UNCLEAR
    assert V.direction_verdict(-3.0, -1.0, -1) == V.BETTER
    one = R.paired_difference(a.iloc[:1], b.iloc[:1], "k")
    assert one[0] == 2.0 and math.isnan(one[1]) and V.direction_verdict(one[1], one[2], 1) == V.NA
    # only replications both have are paired
    est2, *_ = R.paired_difference(a, b.iloc[:2], "k")
    assert est2 == pytest.approx(2.5)


def test_rep_stats_by_hand():
    rows = pd.DataFrame({
        "replication": [0, 0, 0, 0, 1, 1],
        "solved": [True, True, False, False, True, False],
        "steps": [10, 20, 300, 300, 40, 300],
        "virtual_collisions": [0, 2, 4, 0, 1, 1],
        "actual_optimal_ratio": [1.2, 1.4, 3.0, 3.0, 1.5, 2.0],
        "shortest_distance": [40.0, 41.0, 42.0, math.inf, 40.0, 45.0],
        "actual_shortest_ratio": [1.1, 1.3, 2.0, math.nan, 1.45, 1.8],
    })
    s = R.rep_stats(rows)
    assert s.loc[0, "solved"] == 50.0 and s.loc[1, "solved"] == 50.0
    assert s.loc[0, "solvable_solved"] == pytest.approx(200.0 / 3)  # the unsolvable world is left out
    assert s.loc[0, "steps"] == 157.5 and s.loc[0, "collisions"] == 1.5
    assert s.loc[0, "ratio_euclid"] == pytest.approx(1.3) and s.loc[0, "ratio_shortest"] == pytest.approx(1.2)
    assert s.loc[1, "ratio_shortest"] == pytest.approx(1.45)


def test_no_explore_emulation_is_exact():
    # alpha = beta = 0: rho = 0 whatever the outcome, and explore then leaves the case as it was
    for collisions, velocity in ((0, 0.0), (3, 0.1), (1, 1.0)):
        for mode in (0, 1):
            assert reject_value(collisions, velocity, 1.0, 0.0, 0.0, mode) == 0.0
    cases = np.random.default_rng(3).random((2, 4, 8))
    lengths = np.array([4, 2], dtype=np.int64)
    before = cases.copy()
    state = np.array([12345], dtype=np.int64)
    explore_schemas(cases, lengths, 0, 1, 0.0, state, False)
    assert np.array_equal(cases, before)
    assert state[0] != 12345  # it still draws its random numbers


def test_static_best_search_is_seeded_and_picks_the_best_finalist():
    from sins_cli.config import compose_config, settings_of

    settings = settings_of(compose_config(["experiment=beyond_main", "system=static15", "max_steps=300"]))
    spec = dict(beyond.DEFAULTS["search"], points=3, refine_rounds=1, refine_points=2, worlds=3, finalists=2,
                select_worlds=3)
    a = beyond.search_static_best(settings, spec)
    b = beyond.search_static_best(settings, spec)
    for seq in ("c15", "c50"):
        ra, rb = a[seq], b[seq]
        assert ra["params"] == rb["params"] and ra["select"] == rb["select"]
        assert ra["evaluations"] == 2 + 3 + 2
        p = ra["params"]
        for name, (lo, hi) in settings["params"].items():
            assert lo <= p[name] <= hi
        assert p["noise_persistence"] == int(p["noise_persistence"])
        objectives = [f["select_objective"] for f in ra["finalists"]]
        objectives += [c["objective"] for c in ra["calibrated_select"].values()]
        assert ra["select"]["objective"] == min(objectives)
        assert ra["winner"].startswith(("finalist", "calibrated"))
        assert ra["select"]["objective"] == pytest.approx(ra["select"]["steps"] + ra["select"]["collisions"])
        # the search objective of the winner is the best seen unless the selection worlds disagreed
        assert ra["history"][-1]["best"] <= ra["search_objective"]


def test_end_to_end_writes_every_section(small_run):
    root, _, path = small_run
    text = path.read_text()
    for title in ("## 1. The true shortest path", "## 2. SINS against static-best",
                  "## 3. Transfer of a learned case library", "## 4. Ablations", "## 5. Unseen worlds"):
        assert title in text
    for fig in ("shortest_examples.png", "shortest_ratio.png", "static_best.png", "transfer.png", "ablations.png",
                "unseen.png"):
        assert (path.parent / fig).is_file() and f"]({fig})" in text
    assert str(root) not in text  # no machine paths in the report
    html = (path.parent / "report.html").read_text()  # the same document, figures embedded
    assert html.count("data:image/png;base64,") == 6 and "<h2 id=\"5-unseen-worlds\">" in html
    summary = json.loads((path.parent / "summary.json").read_text())
    assert summary["replications"] == 2 and summary["worlds_per_sequence"] == 5
    # the report's numbers are the results' numbers
    main = read_metrics(root / "results", "beyond_main")
    sins = main[(main["system"] == "sins") & (main["sequence"] == "c15")]
    assert summary["sins_vs_static_best"]["c15"]["sins_steps"] == pytest.approx(sins["steps"].mean())
    best = read_metrics(root / "results", "beyond_best")
    b15 = best[(best["point"] == "static15") & (best["sequence"] == "c15")]
    assert summary["sins_vs_static_best"]["c15"]["best_steps"] == pytest.approx(b15["steps"].mean())
    # static-best really ran with the searched parameters
    search = json.loads((root / "results" / "beyond" / "static_best.json").read_text())
    cfg = load_manifest(root / "results", "beyond_best")["provenance"]["config"]
    for name, value in search["per_clutter"]["c50"]["params"].items():
        assert cfg["systems"]["static50"][name] == pytest.approx(value)
    # every run has the true shortest distance, never below the Euclidean one
    assert (main["shortest_distance"] >= main["optimal_distance"] - 1e-9).all()


def test_frozen_transfer_uses_replication_r_library_unchanged(small_run):
    root, _, _ = small_run
    learned = read_metrics(root / "results", "beyond_learn")
    frozen = read_metrics(root / "results", "beyond_frozen_from15")
    warm = read_metrics(root / "results", "beyond_warm_from15")
    for rep in (0, 1):
        lib_cases = learned[(learned["sequence"] == "c15") & (learned["replication"] == rep)] \
            .sort_values("world_index")["n_cases"].iloc[-1]
        f = frozen[frozen["replication"] == rep]
        assert (f["n_cases"] == lib_cases).all() and (f["created"] == 0).all() and (f["reinforced"] == 0).all()
        w = warm[(warm["replication"] == rep)].sort_values(["sequence", "world_index"])
        assert (w["n_cases"] >= lib_cases).all()
    # frozen SINS on the same worlds as scratch SINS
    main = read_metrics(root / "results", "beyond_main")
    scratch = main[main["system"] == "sins"].sort_values(["sequence", "replication", "world_index"])
    f = frozen.sort_values(["sequence", "replication", "world_index"])
    assert scratch["world_seed"].tolist() == f["world_seed"].tolist()


def test_a_second_run_resumes_without_recomputing(small_run):
    root, overrides, path = small_run
    files = sorted((root / "results" / "metrics").rglob("*.parquet"))
    stamps = [f.stat().st_mtime_ns for f in files]
    before = (path.parent / "summary.json").read_text()
    beyond.run(overrides)
    assert [f.stat().st_mtime_ns for f in files] == stamps
    assert (path.parent / "summary.json").read_text() == before
