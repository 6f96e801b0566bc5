"""Progress that tells the truth: a cold kernel cache is read from numba's own index and said before the
kernels compile; the plan's time counts compilation and the fixed costs and is checked against the
measured wall time; ``sins robustness`` shows its conditions and tasks; ``--format json|csv`` prints the
estimators of every experiment a run wrote."""

from __future__ import annotations

import io
import json
import os
import re
import subprocess
import sys
import textwrap
import time
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from helpers import SINS
from sins_cli.cli import app
from sins_cli.run import costs

# --- a cold cache, read from numba's index -----------------------------------------------------------

_COLD = textwrap.dedent("""
    import json, sys
    from sins_cli.run import costs
    from sins_cli.run.tasks import warm_up
    from sins_cli.kernels import worldgen
    before = costs.cold_groups()
    if sys.argv[1] == "compile":
        warm_up(("worlds",))
    else:  # a fresh process on the same cache: numba's own counters say whether it loaded or compiled
        warm_up(("worlds",))
        s = worldgen.generate_worlds.stats
        print(json.dumps({"hits": sum(s.cache_hits.values()), "misses": sum(s.cache_misses.values())}))
    print(json.dumps({"before": before, "after": costs.cold_groups()}))
""")


def _cold(cache, step):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    env.pop("NUMBA_DISABLE_JIT", None)
    res = subprocess.run([sys.executable, "-c", _COLD, step], capture_output=True, text=True, env=env, timeout=900)
    assert res.returncode == 0, res.stderr[-2000:]
    return [json.loads(line) for line in res.stdout.strip().splitlines()]


def test_a_cold_cache_is_read_from_numbas_index_and_warms_by_group(tmp_path):
    (first,) = _cold(tmp_path, "compile")
    assert first["before"] == ["navigate", "shortest", "worlds", "timing"]  # an empty cache: every group compiles
    assert first["after"] == ["navigate", "shortest", "timing"]  # the worlds' kernels are cached now, the others not
    counts, second = _cold(tmp_path, "load")
    assert second["before"] == ["navigate", "shortest", "timing"]
    assert counts["hits"] >= 1 and counts["misses"] == 0  # what was read as warm, numba loaded, compiling nothing


def test_the_compile_lines_say_it_starts_and_when_it_is_done(monkeypatch, tmp_path):
    index = tmp_path / "batch.navigate_worlds-19.py311.nbi"  # numba writes it once the kernel is compiled
    monkeypatch.setattr(costs, "index_files", lambda groups: [str(index)])
    lines = []
    with costs.CompileWatch(["navigate"], 100.0, lines.append, poll_s=0.01) as watch:
        assert costs.compiling() and lines == ["compiling kernels (first run only, about 2 min)"]  # 100 s
        time.sleep(0.1)
        assert not watch.done.is_set()
        index.write_bytes(b"index")
        assert watch.done.wait(5)
    assert re.fullmatch(r"kernels compiled \(\d+ s\)", lines[1]) and not costs.compiling()
    assert costs.compiled_at() >= watch.t0
    quiet = []
    with costs.CompileWatch([], 100.0, quiet.append):  # a warm cache says nothing
        assert not costs.compiling()
    assert quiet == []


def test_the_stage_bar_says_compiling_in_place_of_its_rate(monkeypatch, tmp_path):
    from sins_cli.run.stages import _rate_column

    column, task = _rate_column(), SimpleNamespace(fields={"rate": "1,234"})
    monkeypatch.setattr(costs, "index_files", lambda groups: [str(tmp_path / "never-written.nbi")])
    with costs.CompileWatch(["navigate"], 60.0, lambda line: None, poll_s=0.01):
        assert column.render(task).plain == "compiling kernels"
    assert column.render(task).plain == "1,234 worlds/s"


def test_the_time_left_counts_from_when_the_kernels_were_compiled(monkeypatch, capsys):
    from sins_cli.run.stages import _Progress

    progress = _Progress("set1", 10, 40, quiet=False)  # not a terminal: plain lines
    progress.t0 -= 100.0  # the stage started 100 s ago, and its kernels compiled until 2 s ago
    monkeypatch.setattr(costs, "_COMPILED_AT", [time.perf_counter() - 2.0])
    progress.advance(4)
    line = capsys.readouterr().err.strip()
    eta = int(re.search(r"eta (\d+) s", line).group(1))
    assert 9 <= eta <= 30, line  # 9 tasks left at about 2 s each, not at 100 s each


def test_a_cold_run_says_so_before_its_first_task(no_run, monkeypatch):
    monkeypatch.setattr(costs, "cold_groups", lambda groups=None: list(groups or costs.COMPILE_S))
    monkeypatch.setattr(costs, "host_speed", lambda: 1.0)
    res = CliRunner().invoke(app, ["run", "experiment=single", "worlds=2", "executor=serial",
                                   f"results_dir={no_run / 'r'}", f"reports_dir={no_run / 'p'}"])
    lines = res.output.splitlines()
    # one process compiles all three groups: 69.0 + 20.2 + 6.3 = 95.5 s (2 min), measured on the reference host
    assert lines[0].startswith("plan: 1 tasks to run") and "compiling the kernels 2 min" in lines[0], lines
    assert lines[1] == "compiling kernels (first run only, about 2 min)", lines


def test_a_pool_compiles_groups_at_once():
    assert costs.compile_seconds(["navigate", "shortest", "worlds"], 1) == pytest.approx(95.5)
    assert costs.compile_seconds(["navigate", "shortest", "worlds"], 2) == pytest.approx(69.0)  # the longest
    assert costs.compile_seconds([], 2) == 0.0


# --- the estimate against the measured time ----------------------------------------------------------

def _seconds(line: str) -> float:
    m = re.search(r"results, (?:about )?(under a second|[\d.,]+ (?:s|min|h))", line)
    assert m, line
    text = m.group(1)
    if text == "under a second":
        return 0.5
    value, unit = text.split()
    return float(value.replace(",", "")) * {"s": 1, "min": 60, "h": 3600}[unit]


def _timed_run(tmp_path, *overrides):
    args = [str(SINS), "run", *overrides, f"results_dir={tmp_path / 'results'}", f"reports_dir={tmp_path / 'rep'}"]
    t0 = time.perf_counter()
    res = subprocess.run(args, capture_output=True, text=True, timeout=1800)
    wall = time.perf_counter() - t0
    assert res.returncode == 0, res.stderr[-2000:]
    plan = [ln for ln in res.stderr.splitlines() if ln.startswith("plan: ")]
    assert plan, res.stderr
    return _seconds(plan[0]), wall


def test_the_estimate_of_a_small_run_is_within_3x_of_its_wall_time(tmp_path):
    """Whatever the cache: a cold one's compilation is in the estimate as it is in the wall time."""
    est, wall = _timed_run(tmp_path, "experiment=single", "system=static15", "worlds=20", "max_steps=300")
    assert wall / 3 <= est <= 3 * wall, (est, wall)


def _dense_suite(where, n_maps=3, side=60, fill=0.25):
    """World files like BARN's: occupancy maps of a few hundred border cells, each cell a circle."""
    from sins_cli.model.importers import import_maps

    maps = where / "maps"
    maps.mkdir()
    rng = np.random.default_rng(7)
    for i in range(n_maps):
        grid = (rng.random((side, side)) < fill).astype(np.uint8)
        for a in (slice(0, 4), slice(-4, None)):
            for b in (slice(0, 4), slice(-4, None)):
                grid[a, b] = 0
        np.save(maps / f"m{i}.npy", grid)
        (maps / f"m{i}.json").write_text(json.dumps({"resolution": 0.15, "start": [0.3, 0.3],
                                                     "goal": [side * 0.15 - 0.3] * 2}))
    out = where / "suite"
    worlds = list(import_maps(maps, out, None, None, None, 5.0, None))
    return out, [len(w.obs_x) for _t, w in worlds]


@pytest.mark.slow
def test_the_estimate_of_a_dense_suite_counts_its_shortest_paths(tmp_path):
    """Worlds of hundreds of obstacles: their shortest paths take most of the run, and the estimate says so
    (the old rate of worlds per second said under a second)."""
    suite, obstacles = _dense_suite(tmp_path)
    assert min(obstacles) > 300
    est, wall = _timed_run(tmp_path, "experiment=single", "system=static15", f"world.suite={suite}", "worlds=60",
                           "replications=2", "executor=serial")
    assert wall / 3 <= est <= 3 * wall, (est, wall)


# --- the robustness grid's progress -------------------------------------------------------------------

def _conditions():
    from sins_cli.run.robustness import Condition

    return [Condition("baseline", "baseline"), Condition("seed-1", "seed", ["seed=1"])]


def test_the_grid_bar_shows_conditions_and_tasks_on_a_terminal_only():
    from rich.console import Console

    from sins_cli.run.grid_progress import GridProgress

    out = io.StringIO()
    bar = GridProgress(2, quiet=False, console=Console(file=out, force_terminal=True, width=150))
    for cond in _conditions():
        bar.start(cond, 3)
        bar.advance(2)
        bar.advance(1)
        bar.end()
    bar.close()
    text = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", out.getvalue())
    assert "conditions" in text and "2/2" in text and "seed-1: tasks" in text and "3/3" in text
    for quiet, terminal in ((True, True), (False, False)):
        off = GridProgress(2, quiet=quiet, console=Console(file=io.StringIO(), force_terminal=terminal))
        assert off.bar is None


def test_each_condition_says_what_it_runs_before_it_runs(monkeypatch):
    import pipelines.robustness as P
    import sins_cli.run.reuse as reuse
    import sins_cli.run.stages as stages

    tasks = [SimpleNamespace(config_hash=h) for h in ("a", "b", "c")]
    seen = []

    def fake_run(cfg, ts, quiet, on_task=None):
        seen.append(("ran", len(ts)))
        todo = [t for t in ts if t.config_hash != "a"]  # "a" was done before
        for t in todo:
            on_task(t)
        return SimpleNamespace(ran=len(todo), skipped=len(ts) - len(todo), worlds=4 * len(todo))

    monkeypatch.setattr(stages, "run_planned", fake_run)
    monkeypatch.setattr(reuse, "adopt_shared", lambda *a: 0)
    monkeypatch.setattr(reuse, "add_to_index", lambda *a: None)
    monkeypatch.setattr(P, "_stage_cfg", lambda *a: None)
    lines, advanced = [], []
    progress = SimpleNamespace(start=lambda c, n: advanced.append(("start", n)), advance=advanced.append,
                               end=lambda: advanced.append("end"))
    base = _conditions()[0]
    P._run_condition(SimpleNamespace(results_dir="r"), base, [("set1", "set1", tasks)], {"a": "set1"}, None,
                     False, lines.append, progress)
    assert lines[0] == ("[robustness] baseline (the paper's own run, sets 1-4 as the paper report reads them, "
                        "which every condition is compared with): 3 tasks, 2 to run")
    assert lines[1].startswith("[robustness] baseline: 3 tasks (2 run, 0 reused), 8 worlds run")
    assert advanced == [("start", 3), 1, 1, 1, "end"]  # each task as it finishes, the one done before at once


# --- every run's estimators for scripts ---------------------------------------------------------------

def test_json_and_csv_hold_every_experiments_estimators(tmp_path, monkeypatch):
    """set1 writes a report (not drawn here) and has two sequences: its estimators are printed all the same,
    and equal those computed by hand from its rows."""
    import pipelines.report as report

    monkeypatch.setattr(report, "run", lambda *a, **k: str(tmp_path / "report.md"))
    grid = ["run", "experiment=set1", "worlds=3", "replications=1", "max_steps=200", "executor=serial",
            "quiet=true", f"results_dir={tmp_path / 'r'}", f"reports_dir={tmp_path / 'p'}"]
    res = CliRunner().invoke(app, grid + ["--format", "json"])
    assert res.exit_code == 0, (res.output, res.exception)
    records = pd.DataFrame(json.loads(res.stdout))
    assert set(records["experiment"]) == {"set1"} and set(records["sequence"]) == {"c15", "c50"}
    rows = pd.concat([pd.read_parquet(p) for p in sorted((tmp_path / "r" / "metrics" / "experiment=set1")
                                                           .rglob("*.parquet"))])
    by_hand = rows.groupby(["sequence", "point"]).agg(solved=("solved", "mean"), steps=("steps", "mean"))
    assert len(records) == len(by_hand)
    for _, rec in records.iterrows():
        want = by_hand.loc[(rec["sequence"], rec["system"])]
        assert rec["percent_solved"] == pytest.approx(100 * want["solved"])
        assert rec["avg_steps"] == pytest.approx(want["steps"])
    res = CliRunner().invoke(app, grid + ["--format", "csv"])  # a rerun: nothing to run, the same estimators
    got = pd.read_csv(io.StringIO(res.stdout))
    pd.testing.assert_frame_equal(got, records, check_dtype=False)


@pytest.mark.slow
def test_the_robustness_estimate_is_within_3x_of_its_wall_time(tmp_path):
    args = [str(SINS), "robustness", "worlds=4", "replications=1", "robustness.conditions=[seed-1]",
            "robustness.peers=false", f"results_dir={tmp_path / 'results'}", f"reports_dir={tmp_path / 'rep'}"]
    t0 = time.perf_counter()
    res = subprocess.run(args, capture_output=True, text=True, timeout=3600)
    wall = time.perf_counter() - t0
    assert res.returncode == 0, res.stderr[-2000:]
    lines = res.stderr.splitlines()
    m = re.search(r"; (?:about )?(under a second|[\d.,]+ (?:s|min|h))", lines[0])
    assert m, lines[0]
    est = _seconds("results, " + m.group(1))
    assert wall / 3 <= est <= 3 * wall, (est, wall)
    assert lines[1].startswith("[robustness] baseline (the paper's own run") and lines[1].endswith("74 to run")


def test_the_timing_runs_estimators_count_each_world_once_at_its_fastest_cpu_time(tmp_path, monkeypatch):
    import pipelines.report as report

    monkeypatch.setattr(report, "run", lambda *a, **k: str(tmp_path / "report.md"))
    grid = ["run", "experiment=timing", "experiment.systems=[static15,sins]", "max_steps=100", "executor=serial",
            "quiet=true", f"results_dir={tmp_path / 'r'}", f"reports_dir={tmp_path / 'p'}", "--format", "json"]
    res = CliRunner().invoke(app, grid)
    assert res.exit_code == 0, (res.output, res.exception)
    records = pd.DataFrame(json.loads(res.stdout)).set_index(["sequence", "system"])
    rows = pd.concat([pd.read_parquet(p) for p in sorted((tmp_path / "r" / "metrics").rglob("*.parquet"))])
    assert rows["repeat"].nunique() > 1
    world = ["point", "sequence", "replication", "world_index"]
    fastest = rows.groupby(world)["cpu_ms"].min().reset_index()  # each world's fastest repeat
    per_rep = fastest.groupby(["sequence", "point", "replication"])["cpu_ms"].mean()
    by_hand = per_rep.groupby(["sequence", "point"]).mean()
    assert set(records.index) == set(by_hand.index)
    for key, want in by_hand.items():
        assert records.loc[key, "avg_time_ms"] == pytest.approx(want)
    once = rows[rows["repeat"] == 0].groupby(["sequence", "point"])["steps"].mean()
    for key, want in once.items():
        assert records.loc[key, "avg_steps"] == pytest.approx(want)
