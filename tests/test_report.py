"""The report stage on a small synthetic results set (no simulation, no numba kernels run).

The synthetic results follow the store layout exactly (Parquet per task with the
``sins`` schema metadata, manifests with tasks and provenance, set-1 traces) and
are built so that every claim of the paper holds; tests then contradict claims
and check that the verdicts follow the data.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import shutil
import subprocess
import zlib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sins_cli.analysis import claims as C
from sins_cli.analysis import claims_set2
from sins_cli.analysis.bootstrap import paired_bootstrap
from sins_cli.analysis.verdicts import all_of, any_of, verdict
from sins_cli.run import store
from sins_cli.report import parallel
from sins_cli.report.paper import build_report, load_results
from sins_cli.model.seeding import world_seed
from sins_cli.model.simulate import world_of_seed

EXPERIMENTS = ["set1", "set2", "set3", "set4"]
REPS = 3
WORLDS = 12  # per sequence (set 2: SET2_WORLDS, enough for a learning curve)
SET2_WORLDS = 80
WORLD = {"allow_overlap": True, "border": 2.0, "clutter": 0.15, "clutter_definition": "occupied_over_free",
         "file": None, "height": 50.0, "max_attempts": 10000, "radius_max": 6.0, "radius_min": 2.0,
         "start_goal_clearance": 1.0, "start_goal_distance": 40.0, "width": 50.0}
PARAMS = {"obstacle_gain": [0.5, 5.0], "goal_gain": [0.1, 2.0], "noise_gain": [0.0, 2.0],
          "noise_persistence": [1.0, 15.0]}
STATIC = {"static15": {"kind": "static", "obstacle_gain": 1.0, "goal_gain": 1.0, "noise_gain": 0.3,
                       "noise_persistence": 2},
          "static50": {"kind": "static", "obstacle_gain": 1.0, "goal_gain": 0.6, "noise_gain": 0.8,
                       "noise_persistence": 8},
          "staticH": {"kind": "static", "obstacle_gain": 4.0, "goal_gain": 0.4, "noise_gain": 0.3,
                      "noise_persistence": 2}}

# clutter -> system -> (failure rate, steps, virtual collisions, distance, time ms); roughly Tables 2-3
LEVELS = {
    0.15: {"static15": (0.0, 70, 0.8, 50, 1.0), "static50": (0.0, 106, 1.5, 72, 1.0),
           "staticH": (0.17, 110, 4.0, 50, 1.0), "random": (0.0, 75, 2.7, 57, 1.2),
           "sins": (0.0, 69, 0.3, 51, 5.0)},
    0.5: {"static15": (0.17, 270, 24.0, 127, 1.0), "static50": (0.0, 143, 14.0, 104, 1.0),
          "staticH": (0.25, 315, 48.0, 126, 1.0), "random": (0.0, 141, 14.5, 114, 1.2),
          "sins": (0.0, 142, 10.0, 107, 5.0)},
}
SEQUENCES = {"set1": {"c15": [(0.15, WORLDS)], "c50": [(0.5, WORLDS)]},
             "set2": {"c15": [(0.15, SET2_WORLDS)], "c50": [(0.5, SET2_WORLDS)]},
             "set3": {"c50": [(0.5, WORLDS)]},
             "set4": {"c15_c50": [(0.15, WORLDS), (0.5, WORLDS)]}}
GRIDS = {"set1": [(10, 10, 4)], "set2": [(mc, ms, 4) for mc in (10, 20, 30, 40) for ms in (5, 15)],
         "set3": [(20, 15, ci) for ci in (2, 4, 6, 8)], "set4": [(mc, 15, 4) for mc in (10, 20, 30, 40)]}
CI_FAILURES = {2: 0.1, 4: 0.0, 6: 0.1, 8: 0.25}  # set 3: ci4 best, ci8 worst in solved worlds


def _sins_steps(experiment, grid, clutter, base, n):
    """SINS steps per world: a learning curve (set 2: slower with more cases; size 5 best at 15%, 15 at 50%)."""
    mc, ms, _ = grid
    i = np.arange(n)
    if experiment != "set2":
        return base * (1 + 0.3 * np.exp(-i / 3.0))
    best = 5 if clutter == 0.15 else 15
    final = base * (1.0 if ms == best else 1.25)
    tau = 4.0 if mc <= 20 else 14.0
    return final * (1 + 2.0 * np.exp(-i / tau))


def _rows(experiment, sequence, point, system, grid, rep):
    rng = np.random.default_rng([zlib_key(experiment), zlib_key(point), zlib_key(sequence), rep])
    frames, index = [], 0
    for clutter, n in SEQUENCES[experiment][sequence]:
        fail, steps, vc, dist, ms = LEVELS[clutter][system]
        if experiment == "set3" and system == "sins":
            fail = CI_FAILURES[grid[2]]
        idx = np.arange(index, index + n)
        solved = np.ones(n, dtype=bool)
        solved[rng.permutation(n)[: int(round(fail * n))]] = False
        st = _sins_steps(experiment, grid, clutter, steps, n) if system == "sins" else np.full(n, float(steps))
        st = np.maximum(1, np.round(st * rng.uniform(0.97, 1.03, n))).astype(int)
        distance = dist * rng.uniform(0.97, 1.03, n)
        frames.append(pd.DataFrame({
            "point": point, "sequence": sequence, "config_hash": "", "replication": rep,
            "clutter": clutter, "achieved_clutter": clutter, "n_obstacles": 8, "world_index": idx,
            "world_seed": [world_seed(0, experiment, sequence, rep, int(k)) for k in idx],
            "solved": solved, "steps": st, "distance": distance, "optimal_distance": 40.0,
            "actual_optimal_ratio": distance / 40.0,
            "virtual_collisions": np.round(vc * rng.uniform(0.9, 1.1, n)).astype(int),
            "time_ms": ms * rng.uniform(0.95, 1.05, n), "retrievals": 0, "created": 0, "reinforced": 0,
            "explored": 0, "extended": 0, "n_cases": 0, "mean_case_length": 0.0,
            "max_cases": grid[0] if system == "sins" else 0, "max_size": grid[1] if system == "sins" else 0,
            "control_interval": grid[2]}))
        index += n
    return pd.concat(frames, ignore_index=True)


def zlib_key(text: str) -> int:
    return zlib.crc32(text.encode())


def _trace(rows: pd.DataFrame, world_index: int, point: str, rep: int) -> pd.DataFrame:
    """A straight path from the regenerated world's start to its goal, with drifting parameters."""
    r = rows[rows["world_index"] == world_index].iloc[0]
    w = world_of_seed(WORLD, int(r["world_seed"]), float(r["clutter"]))
    n = 30
    t = np.linspace(0, 1, n + 1)
    return pd.DataFrame({"point": point, "replication": rep, "world_index": world_index, "step": np.arange(n + 1),
                         "x": w.start[0] + t * (w.goal[0] - w.start[0]), "y": w.start[1] + t * (w.goal[1] - w.start[1]),
                         "obstacle_gain": 1.0 + t, "goal_gain": 1.0 - 0.5 * t, "noise_gain": 0.3 + 0 * t,
                         "noise_persistence": 2.0 + 5 * t})


def write_results(root: Path, experiments=EXPERIMENTS) -> Path:
    """Synthetic results of the given experiments in the store layout under root."""
    import pyarrow as pa

    for k, exp in enumerate(experiments):
        tasks = {}
        points = [(s, s, (0, 0, 4)) for s in ("static15", "static50", "staticH", "random")]
        points += [(f"sins-mc{g[0]}-ms{g[1]}-ci{g[2]}", "sins", g) for g in GRIDS[exp]]
        for sequence in sorted(SEQUENCES[exp]):
            for point, system, grid in points:
                for rep in range(REPS):
                    tid = f"{sequence}__{point}__r{rep:03d}"
                    rows = _rows(exp, sequence, point, system, grid, rep)
                    chash = hashlib.sha256(f"{exp}{tid}".encode()).hexdigest()[:16]
                    rows["config_hash"] = chash
                    settings = {"world": WORLD, "params": PARAMS, "seed": 0, "systems": STATIC}
                    meta = {"task": tid, "config_hash": chash, "settings": settings, "segments": []}
                    f = f"system={system}/{tid}.parquet"
                    store.write_table(store.rows_table(rows, meta), store.experiment_dir(root, exp) / f)
                    tasks[tid] = {"config_hash": chash, "file": f, "rows": len(rows), "system": system,
                                  "point": point, "sequence": sequence, "replication": rep, "wall_s": 0.1}
                    if exp == "set1" and rep == 0:
                        tr = pd.concat([_trace(rows, w, point, rep) for w in (0, WORLDS - 1)], ignore_index=True)
                        store.write_table(pa.Table.from_pandas(tr, preserve_index=False),
                                          root / "traces" / f"experiment={exp}" / f)
        prov = {"git": {"commit": "0123456789abcdef0123456789abcdef01234567", "dirty": False},
                "packages": {"python": "3.11.0", "sins": "0.1.0", "numpy": "2.0"}, "seed": 0,
                "config": {"systems": STATIC, "replications": REPS},
                "created": f"2026-01-0{k + 1}T12:00:00+00:00"}
        store.save_manifest(root, exp, {"experiment": exp, "provenance": prov, "tasks": tasks})
    return root


FIGURES = ("claims_forest", "fig2_sample_runs", "fig5_sample_runs", "fig6_c15", "fig6_c50", "fig7_set2_c15", "fig8_set2_c50",
           "fig9_set3", "fig10_set4", "library_growth", "calibration_tradeoff")
TABLES = ("table2.csv", "table3.csv", "claims.csv", "claim_comparisons.csv") + tuple(
    f"final_{e}.csv" for e in EXPERIMENTS) + tuple(f"tasks_{e}.csv" for e in EXPERIMENTS)


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    return write_results(tmp_path_factory.mktemp("results"))


@pytest.fixture(scope="module")
def report(results, tmp_path_factory) -> Path:
    md = build_report(results, EXPERIMENTS, "paper", reports_dir=tmp_path_factory.mktemp("reports"),
                      formats=("png", "svg"))
    return Path(md).parent


def _verdicts(report_dir: Path) -> dict:
    df = pd.read_csv(report_dir / "tables" / "claims.csv")
    return dict(zip(df["claim"], df["verdict"]))


def _data(results: Path, experiments=EXPERIMENTS) -> dict:
    return {e: store.read_metrics(results, e) for e in experiments}


# --- files ---------------------------------------------------------------------------------------

def test_every_table_and_figure_is_written(report):
    assert (report / "report.md").is_file() and (report / "report.html").is_file()
    for stem in FIGURES:
        png = (report / "figures" / f"{stem}.png").read_bytes()
        svg = (report / "figures" / f"{stem}.svg").read_text()
        assert png.startswith(b"\x89PNG") and len(png) > 5000, stem
        assert "<svg" in svg, stem
    for t in TABLES:
        assert len(pd.read_csv(report / "tables" / t)) > 0, t
    md = (report / "report.md").read_text()
    for stem in FIGURES:
        assert f"](figures/{stem}.png)" in md
    html = (report / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(FIGURES)
    assert not re.search(r'(src|href)="(https?:|file:|/)', html), "the html must load nothing from outside"
    for bad in ("<script", "http://", "https://"):
        assert bad not in html


def test_header_carries_provenance(report, results):
    md = (report / "report.md").read_text()
    assert "0123456789ab" in md and "(dirty)" not in md
    assert "report date 2026-01-04T12:00:00+00:00" in md  # the newest manifest date, never "now"
    manifest = store.load_manifest(results, "set2")
    lines = sorted(f"{k} {v['config_hash']}" for k, v in manifest["tasks"].items())
    digest = hashlib.sha256("\n".join(lines).encode()).hexdigest()[:16]
    assert f"| set2 | {len(manifest['tasks'])} | `{digest}` |" in md
    assert f"c15: {SET2_WORLDS}, c50: {SET2_WORLDS}" in md
    assert "numpy 2.0" in md and "python 3.11.0" in md
    assert "](../../docs/calibration.md)" in md and "](../../docs/decisions.md)" in md
    assert str(results) not in md and str(report) not in md


# --- tables ----------------------------------------------------------------------------------------

def _per_rep(results: Path, experiment: str, system: str, sequence: str) -> pd.DataFrame:
    files = sorted((store.experiment_dir(results, experiment) / f"system={system}").glob(f"{sequence}__*.parquet"))
    return pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)


@pytest.mark.parametrize("table,sequence,system,estimator,column", [
    (3, "c50", "sins", "avg_steps", "steps"),
    (2, "c15", "staticH", "percent_solved", "solved"),
    (3, "c50", "random", "avg_virtual_collisions", "virtual_collisions"),
])
def test_table_cells_are_pandas_aggregates(report, results, table, sequence, system, estimator, column):
    rows = _per_rep(results, "set1", system, sequence)
    per_rep = rows.groupby("replication")[column].mean() * (100.0 if column == "solved" else 1.0)
    mean = per_rep.mean()
    half = 4.302652729911275 * per_rep.std(ddof=1) / math.sqrt(REPS)  # Student's t 97.5%, 2 degrees of freedom
    t = pd.read_csv(report / "tables" / f"table{table}.csv")
    cell = t[(t["estimator"] == estimator) & (t["system"] == system)].iloc[0]
    assert cell["mean"] == pytest.approx(mean, rel=1e-9)
    assert cell["ci95"] == pytest.approx(half, rel=1e-6, abs=1e-12)
    assert cell["replications"] == REPS
    paper = pd.read_csv(Path(__file__).parents[1] / "sins_cli" / "data" / "paper_tables.csv")
    assert cell["paper"] == paper[(paper["table"] == table) & (paper["estimator"] == estimator)][system].iloc[0]
    md = (report / "report.md").read_text()
    d = {"avg_steps": 1, "percent_solved": 1, "avg_virtual_collisions": 2}[estimator]
    text = f"{mean:.{d}f} ± {half:.{d}f}" if half > 0 else f"{mean:.{d}f} ± {0:.{d}f}"
    assert text in md


def test_actual_optimal_is_over_all_worlds_by_default(report, results):
    rows = _per_rep(results, "set1", "staticH", "c50")
    per_rep = rows.groupby("replication")["actual_optimal_ratio"].mean()
    t = pd.read_csv(report / "tables" / "table3.csv")
    cell = t[(t["estimator"] == "avg_actual_optimal") & (t["system"] == "staticH")].iloc[0]
    assert cell["mean"] == pytest.approx(per_rep.mean(), rel=1e-9)


def test_ratio_over_solved_averages_the_solved_worlds_only():
    from sins_cli.analysis import estimators as E

    rows = pd.DataFrame({"solved": [True, False, True], "steps": [10, 1000, 30], "distance": [8.0, 400.0, 24.0],
                         "actual_optimal_ratio": [1.0, 50.0, 3.0], "virtual_collisions": [0, 5, 1],
                         "time_ms": [1.0, 2.0, 3.0]})
    solved = E.EstimatorSettings(ratio_over="solved")
    assert E.estimators_of(rows, settings=solved)["avg_actual_optimal"] == pytest.approx(2.0)
    assert E.estimators_of(rows, settings=E.EstimatorSettings(ratio_over="all"))["avg_actual_optimal"] == \
        pytest.approx(18.0)
    # with the ratio over all worlds (the default), distance / ratio is the mean optimal distance (8 / 1 = 8 here)
    est = E.estimators_of(rows)
    assert est["avg_distance"] / est["avg_actual_optimal"] == pytest.approx(8.0)
    with pytest.raises(ValueError, match="estimators.ratio_over"):
        E.EstimatorSettings(ratio_over="some")


def test_final_table_of_set2_matches_pandas(report, results):
    rows = _per_rep(results, "set2", "sins", "c15")
    rows = rows[rows["point"] == "sins-mc30-ms5-ci4"]
    mean = rows.groupby("replication")["steps"].mean().mean()
    t = pd.read_csv(report / "tables" / "final_set2.csv")
    cell = t[(t["sequence"] == "c15") & (t["point"] == "sins-mc30-ms5-ci4")].iloc[0]
    assert cell["avg_steps"] == pytest.approx(mean, rel=1e-9)
    assert len(t) == 2 * (4 + len(GRIDS["set2"]))


# --- claims ----------------------------------------------------------------------------------------

def test_the_claims_forest_is_the_first_figure(report):
    md = (report / "report.md").read_text()
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert images[0] == "figures/claims_forest.png"
    # the forest and one verdict line per claim come before the claims table
    table = md.index("| claim | statement |")
    assert md.index("figures/claims_forest.png") < table
    for cid, v in _verdicts(report).items():
        assert f"- **{cid}** **{v}**: " in md[:table], cid
    html = (report / "report.html").read_text()
    assert '<strong class="v-holds">holds</strong>' in html and "strong.v-holds{color:" in html


def test_every_claim_holds_on_supporting_data(report):
    v = _verdicts(report)
    assert v == {**{f"C{i}": "holds" for i in range(1, 12)}, "C12": v["C12"]}
    md = (report / "report.md").read_text()
    assert "Of the 12 claims, " in md and "(C1, C2, C3, C4, C5, C6, C7, C8, C9, C10, C11" in md
    controls = pd.read_csv(report / "tables" / "null_controls.csv")
    assert list(controls.columns[:4]) == ["claim", "control", "expected", "verdict"]
    assert "### Controls of the claim tests" in md


def test_claim_numbers_are_computed(report, results):
    comp = pd.read_csv(report / "tables" / "claim_comparisons.csv")
    row = comp[comp["comparison"] == "c50 virtual collisions, sins - static50"].iloc[0]
    a = _per_rep(results, "set1", "sins", "c50").groupby("replication")["virtual_collisions"].mean()
    b = _per_rep(results, "set1", "static50", "c50").groupby("replication")["virtual_collisions"].mean()
    diff = (a - b)
    assert row["estimate"] == pytest.approx(diff.mean(), rel=1e-9)
    # the percentile bootstrap over 3 replications lies within the range of the per-replication differences
    assert diff.min() - 1e-9 <= row["percentile_lo"] <= row["percentile_hi"] <= diff.max() + 1e-9
    # Student's t is the mean -+ t(n-1) x the standard error of the paired differences
    from scipy import stats

    half = stats.t.ppf(0.975, len(diff) - 1) * diff.std(ddof=1) / len(diff) ** 0.5
    assert (row["t_lo"], row["t_hi"]) == pytest.approx((diff.mean() - half, diff.mean() + half), rel=1e-9, abs=1e-12)
    # the deciding method's interval is the one the verdict reads (ci_lo, ci_hi)
    assert (row["ci_lo"], row["ci_hi"]) == (row[f"{row['method']}_lo"], row[f"{row['method']}_hi"])
    assert row["unit"] == f"replications (n={REPS})"


def test_verdicts_follow_contradicting_data(results, tmp_path):
    """SINS colliding far more than static50 flips C2 and C3; missing set2 and set3 are 'not run'."""
    bad = tmp_path / "results"
    shutil.copytree(results, bad, ignore=shutil.ignore_patterns("experiment=set2", "experiment=set3"))
    for f in sorted((store.experiment_dir(bad, "set1") / "system=sins").glob("c50__*.parquet")):
        import pyarrow.parquet as pq

        table = pq.read_table(f)
        df = table.to_pandas()
        df["virtual_collisions"] = df["virtual_collisions"] * 10
        meta = json.loads(table.schema.metadata[b"sins"])
        store.write_table(store.rows_table(df, meta), f)
    out = Path(build_report(bad, ["set1", "set2", "set3"], "paper", reports_dir=tmp_path / "reports")).parent
    v = _verdicts(out)
    # C11 too: at 50% SINS now collides more than random and does not take fewer steps
    assert v["C2"] == "does not hold" and v["C3"] == "does not hold" and v["C11"] == "does not hold"
    assert v["C6"] == v["C7"] == v["C8"] == v["C9"] == "not run"  # set 4 is on disk but not in this report
    assert v["C1"] == v["C4"] == v["C5"] == v["C10"] == "holds"
    md = (out / "report.md").read_text()
    assert "| set3 | not run |" in md and "| set2 | not run |" in md
    assert "fig9_set3" not in md and "fig6_c50" in md
    assert "do not hold (C2, C3, C11" in md and "4 not run (C6, C7, C8, C9)" in md
    assert not (out / "figures" / "fig9_set3.png").exists()
    assert not list((out / "figures").glob("*.svg")) and "[SVG]" not in md  # report.formats' default: png only


def test_more_contradictions_in_memory(results):
    data = _data(results)
    base = {c.id: c.verdict for c in C.evaluate(data)}
    d = {k: v.copy() for k, v in data.items()}
    s1 = d["set1"]
    s1.loc[s1["system"] == "sins", "time_ms"] = 0.01  # SINS faster than the static systems
    s3 = d["set3"]
    ci4, ci8 = s3["point"] == "sins-mc20-ms15-ci4", s3["point"] == "sins-mc20-ms15-ci8"
    solved4 = s3.loc[ci4, "solved"].to_numpy()
    s3.loc[ci4, "solved"] = s3.loc[ci8, "solved"].to_numpy()
    s3.loc[ci8, "solved"] = solved4
    s4 = d["set4"]
    after = (s4["system"] == "sins") & (s4["world_index"] >= WORLDS) & (s4["world_index"] % 2 == 0)
    s4.loc[after, "solved"] = False  # SINS fails half the worlds after the switch
    s2 = d["set2"]
    slow = s2["point"].str.contains("-mc30-|-mc40-")
    s2.loc[slow, "steps"] = (s2.loc[slow, "steps"] * 0.5).astype(int)  # many cases end far better
    v = {c.id: c.verdict for c in C.evaluate(d)}
    assert base["C10"] == base["C8"] == base["C9"] == base["C6"] == "holds"
    assert v["C10"] == "does not hold" and v["C8"] == "does not hold" and v["C9"] == "does not hold"
    assert v["C6"] == "does not hold"
    assert v["C1"] == v["C2"] == "holds"


def test_missing_experiment_is_not_run(results):
    data = _data(results, ["set1", "set4"])
    v = {c.id: c for c in C.evaluate(data)}
    assert [v[k].verdict for k in ("C6", "C7", "C8")] == ["not run"] * 3
    assert v["C6"].note == "set2 has no results in this report"
    assert v["C9"].verdict == "holds"
    assert {c.verdict for c in C.evaluate({})} == {"not run"}


def test_one_replication_falls_back_to_worlds(results):
    data = {k: v[v["replication"] == 0] for k, v in _data(results).items()}
    v = {c.id: c for c in C.evaluate(data)}
    assert v["C2"].comparisons[1].unit == f"worlds (n={WORLDS}, 1 replication)"
    assert v["C2"].verdict == "holds"
    assert v["C6"].verdict == "inconclusive"


# --- the statistics ------------------------------------------------------------------------------------

def test_bootstrap_is_seeded_and_paired():
    rng = np.random.default_rng(3)
    a = rng.normal(10, 1, size=(6, 40))
    b = a - 1.0  # paired: the difference is exactly 1 in every replication
    est, lo, hi, unit = paired_bootstrap(a, b, "difference", "k")
    assert est == pytest.approx(1.0) and lo == pytest.approx(1.0) and hi == pytest.approx(1.0)
    assert unit == "replications (n=6)"
    r1 = paired_bootstrap(a, a[::-1], "ratio", "k")
    assert r1 == paired_bootstrap(a, a[::-1], "ratio", "k")
    assert r1[1] < 1.0 < r1[2]


def test_margin_tests():
    assert verdict(0.5, 2.0, 0.0, "above") == "holds" and verdict(-1.0, 0.0, 0.0, "above") == "does not hold"
    assert verdict(-1.0, 1.0, 0.0, "above") == "inconclusive"
    assert verdict(float("nan"), 1.0, 0.0, "above") == "inconclusive"
    assert verdict(-2.0, -0.1, 0.0, "below") == "holds" and verdict(0.0, 0.0, 0.0, "below") == "does not hold"
    assert all_of(["holds", "inconclusive"]) == "inconclusive" and all_of(["holds", "does not hold"]) == \
        "does not hold"
    assert any_of(["does not hold", "holds"]) == "holds"
    with pytest.raises(ValueError):
        verdict(0.0, 1.0, 0.0, "beside")


def test_learning_windows():
    steps = np.r_[np.full(20, 200.0), np.full(180, 100.0)][None, :].repeat(2, axis=0)
    assert claims_set2.learning_gain(steps).tolist() == [2.0, 2.0]  # median of worlds 0-19 / of 40-199
    assert claims_set2.later_gain(steps).tolist() == [1.0, 1.0]
    assert claims_set2.start_excess(steps).tolist() == [1.5, 1.5]  # median of 20 x 200 and 20 x 100
    windows = claims_set2.learn_windows(200)
    assert windows["mid"] == (40, 120) and windows["late"] == (120, 200)


# --- stability and rendering -----------------------------------------------------------------------------

def test_two_builds_are_byte_identical(report, results, tmp_path, monkeypatch):
    monkeypatch.setattr(parallel, "WORKERS", 1)  # the figures drawn here, in order, not by two workers
    again = Path(build_report(results, EXPERIMENTS, "paper", reports_dir=tmp_path, formats=("png", "svg"))).parent
    files = sorted(p.relative_to(report) for p in report.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(again) for p in again.rglob("*") if p.is_file())
    for rel in files:
        assert (report / rel).read_bytes() == (again / rel).read_bytes(), rel


def test_load_results_reads_only_manifest_tasks(results):
    res = load_results(results, ["set3", "nosuch"])
    assert res.present() == ["set3"]
    assert len(res.frames["set3"]) == REPS * WORLDS * (4 + len(GRIDS["set3"]))


CHROMIUM = "/usr/bin/chromium"


@pytest.mark.skipif(not os.path.exists(CHROMIUM), reason="headless Chromium (/usr/bin/chromium) is not installed")
def test_html_renders_in_headless_chromium(report, tmp_path):
    args = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            f"--user-data-dir={tmp_path / 'profile'}", "--enable-logging=stderr", "--v=0"]
    url = (report / "report.html").resolve().as_uri()
    dom = subprocess.run(args + ["--dump-dom", url], capture_output=True, text=True, timeout=120)
    assert dom.returncode == 0, dom.stderr[-2000:]
    assert dom.stdout.count("<img") == len(FIGURES)
    assert dom.stdout.count("<table") >= 6 and "Verdict summary." in dom.stdout
    console = [ln for ln in dom.stderr.splitlines() if "CONSOLE" in ln or "Uncaught" in ln]
    assert console == [], console
    shot = tmp_path / "shot.png"
    run = subprocess.run(args + [f"--screenshot={shot}", "--window-size=1200,2000", url], capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0 and shot.read_bytes().startswith(b"\x89PNG"), run.stderr[-2000:]
    console = [ln for ln in run.stderr.splitlines() if "CONSOLE" in ln or "Uncaught" in ln]
    assert console == [], console


def test_library_growth_averages_size_and_cumulative_creations():
    from sins_cli.report.paper import library_growth

    rows = []
    for point, created in (("sins-mc2-ms5-ci4", [1, 1, 0]), ("sins-mc2-ms15-ci4", [2, 0, 0]),
                           ("sins-mc4-ms5-ci4", [3, 0, 1])):
        size = np.minimum(np.cumsum(created), int(point.split("-mc")[1].split("-")[0]))
        for w in range(3):
            rows.append({"point": point, "sequence": "c15", "replication": 0, "world_index": w, "clutter": 0.15,
                         "created": created[w], "n_cases": int(size[w])})
    rows.append({"point": "static15", "sequence": "c15", "replication": 0, "world_index": 0, "clutter": 0.15,
                 "created": 0, "n_cases": 0})
    g = library_growth(pd.DataFrame(rows))
    mc2 = g[g["max_cases"] == 2].sort_values("world_index")
    assert mc2["n_cases"].tolist() == [1.5, 2.0, 2.0]
    assert mc2["created_cum"].tolist() == [1.5, 2.0, 2.0]
    mc4 = g[g["max_cases"] == 4].sort_values("world_index")
    assert mc4["created_cum"].tolist() == [3.0, 3.0, 4.0]


def test_report_draws_the_library_growth(report):
    assert (report / "figures" / "library_growth.png").is_file()
    assert "library_growth" in (report / "report.md").read_text()


def test_student_t_quantiles_are_exact():
    from sins_cli.analysis.estimators import t_quantile

    # two-sided 95% critical values from printed tables (df 9, 22, 24: no longer rounded to df 25)
    assert t_quantile(9) == pytest.approx(2.262, abs=5e-4)
    assert t_quantile(22) == pytest.approx(2.074, abs=5e-4)
    assert t_quantile(24) == pytest.approx(2.064, abs=5e-4)
    assert t_quantile(1000) == pytest.approx(1.962, abs=5e-4)


def test_the_simulated_controls_table_has_every_claim_that_ran_and_every_level(report):
    """D120: claim_controls_simulated.csv carries each claim with comparisons, at each of the four levels, and
    the report's count of passing claims is the table's."""
    from sins_cli.analysis import controls_simulated as S

    sim = pd.read_csv(report / "tables" / "claim_controls_simulated.csv", keep_default_na=False)
    claims = pd.read_csv(report / "tables" / "claim_comparisons.csv")
    ran = sorted(set(claims["claim"]), key=lambda c: int(c[1:]))
    assert list(dict.fromkeys(sim["claim"])) == ran and {"C6", "C8", "C9", "C12"} <= set(ran)
    assert all(list(sim[sim["claim"] == c]["level"]) == list(S.LEVELS) for c in ran)
    assert list(sim.columns) == S.COLUMNS
    judged = sim[sim["level"] != S.ZERO]
    passing = [c for c in ran if set(judged[judged["claim"] == c]["passed"]) == {"yes"}]
    simulated = [c for c in ran if set(judged[judged["claim"] == c]["passed"]) <= {"yes", "no"}]
    md = (report / "report.md").read_text()
    assert "### Simulated controls of the claim tests" in md
    assert f"**{len(passing)} of the {len(simulated)} claims simulated pass all 3 levels**" in md


def test_the_interval_section_shows_the_skew_keeping_nulls_that_decide(report):
    """D119: the rates that decide are the skew-keeping nulls'; each comparison's rates are in
    claim_comparisons.csv, and the count of those above the bound in the report is the table's."""
    comp = pd.read_csv(report / "tables" / "claim_comparisons.csv")
    rates = pd.read_csv(report / "tables" / "interval_rates.csv")
    method = rates.loc[rates["decides"], "method"].iloc[0]
    measured = comp.dropna(subset=[f"null_rate_{method}"]).drop_duplicates("comparison")
    assert len(measured) == int(rates["skew_comparisons"].iloc[0]) > 0
    over = measured[f"null_rate_{method}"] > 0.075
    assert (measured["null_rate_exceeds_bound"] == over).all()
    md = (report / "report.md").read_text()
    section = md[md.index("### Which interval decides"):md.index("### Controls of the claim tests")]
    assert "the rule (D56" not in section and "skew-keeping nulls: pooled rate" in section
    assert f"With it, {int(over.sum())} of the {len(measured)} comparisons have a rate above 7.5%" in section
