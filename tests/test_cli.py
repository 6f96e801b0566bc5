"""The CLI: a user's mistake costs one line, ``error: <key>: <what is wrong>``, and exit code 2,
and writes nothing (no results or reports directory appears).

Most checks go through typer's CliRunner (in-process, fast); a few run the installed
``sins`` command as a subprocess where the process boundary matters (usage errors
printed by the real entry point, the dask scheduler address).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from helpers import quick
from sins_cli.cli import app

LINE = re.compile(r"^error: \S.*?: .+$")
SMALL = quick(None, replications=None, max_steps=200)


def invoke(*args: str):
    return CliRunner().invoke(app, [str(a) for a in args])


def assert_one_line_error(result, key: str | None = None, contains: str | None = None):
    """Exit code 2, exactly one line on stderr of the form 'error: <key>: <what>', no traceback."""
    err = result.stderr.strip()
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    assert "Traceback" not in result.output
    lines = err.splitlines()
    assert len(lines) == 1, lines
    assert LINE.match(lines[0]), lines[0]
    if key is not None:
        assert lines[0].startswith(f"error: {key}: "), lines[0]
    if contains is not None:
        assert contains in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def dirs(tmp_path):
    results, reports = tmp_path / "results", tmp_path / "reports"
    return results, reports, [f"results_dir={results}", f"reports_dir={reports}"]


# --- every range, name, key and type --------------------------------------------------------------

BAD_VALUES = [
    # (override, key named in the message, a fragment of the message)
    ("world.clutter=0.95", "world.clutter", "<= 0.9"),
    ("world.clutter=-0.1", "world.clutter", ">= 0.0"),
    ("world.clutter=abc", "world.clutter", "finite number"),
    ("world.clutter=nan", "world.clutter", "finite number"),
    ("world.clutter=inf", "world.clutter", "finite number"),
    ("sins.max_cases=0", "sins.max_cases", ">= 1"),
    ("sins.max_cases=1001", "sins.max_cases", "<= 1000"),
    ("sins.max_cases=2.5", "sins.max_cases", "integer"),
    ("sins.max_cases=true", "sins.max_cases", "integer"),
    ("sins.max_size=0", "sins.max_size", ">= 1"),
    ("sins.control_interval=0", "sins.control_interval", ">= 1"),
    ("sins.control_interval=500", "sins.control_interval", "max_steps"),
    ("worlds=0", "worlds", ">= 1"),
    ("worlds=1e3", "worlds", "integer"),
    ("replications=0", "replications", ">= 1"),
    ("max_steps=0", "max_steps", ">= 1"),
    ("seed=-1", "seed", ">= 0"),
    ("sins.lam=1.5", "sins.lam", "<= 1.0"),
    ("sins.alpha=-1", "sins.alpha", ">= 0.0"),
    ("sins.good_motion=2", "sins.good_motion", "<= 1.0"),
    ("sins.rho_velocity=txt", "sins.rho_velocity", "did you mean text"),
    ("sins.learning=maybe", "sins.learning", "true or false"),
    ("sins.initial_system=random", "sins.initial_system", "static system"),
    ("params.goal_gain=[2.0,1.0]", "params.goal_gain", "min must be < max"),
    ("params.goal_gain=[1.0,1.0]", "params.goal_gain", "min must be < max"),
    ("params.goal_gain=[1.0]", "params.goal_gain", "[min, max]"),
    ("params.noise_gain=[-1.0,2.0]", "params.noise_gain", ">= 0"),
    ("params.noise_persistence=[0.5,15.0]", "params.noise_persistence", ">= 1"),
    ("systems.static15.goal_gain=9", "systems.static15.goal_gain", "must lie in params.goal_gain"),
    ("systems.static15.kind=fixed", "systems.static15.kind", "must be a system kind: static, random, sins, lm, bandit or policy"),
    ("world.radius_min=9", "world.radius_min", "<= world.radius_max"),
    ("world.radius_min=0.001", "world.radius_min", "too small"),
    ("world.width=0", "world.width", "> 0.0"),
    ("world.start_goal_distance=80", "world.start_goal_distance", "does not fit"),
    ("world.border=30", "world.border", "no room"),
    ("world.max_attempts=0", "world.max_attempts", ">= 1"),
    ("world.clutter_definition=area", "world.clutter_definition", "occupied_over_free"),
    ("executor.workers=-1", "executor.workers", ">= 0"),
    ("executor.workers=100000", "executor.workers", "<= 1024"),
    ("executor.address=tcp://host:1", "executor.address", "only used with executor=dask"),
    ("trace.worlds=[-1]", "trace.worlds[0]", ">= 0"),
    ("trace.worlds=5", "trace.worlds", "list"),
    ("results_dir=", "results_dir", "non-empty path"),
    ("overwrite=2", "overwrite", "true or false"),
    ("experiment.systems=[nope]", "experiment.systems[0]", "unknown system"),
    ("experiment.systems=[static15,static15]", "experiment.systems", "twice"),
    ("experiment.systems=[]", "experiment.systems", "nothing to run"),
    ("experiment.name=../x", "experiment.name", "name of letters"),
    ("experiment.name=.hidden", "experiment.name", "name of letters"),
    # unknown keys, with a suggestion when one is close
    ("sins.max_case=3", "sins.max_case", "did you mean sins.max_cases"),
    ("+foo=1", "foo", "unknown key"),
    ("++sins.foo=2", "sins.foo", "unknown key"),
    ("bogus.key=1", "bogus", "unknown key"),
    ("+seed=3", "seed", "without the '+'"),
    # wrong types of whole nodes
    ("sins=3", "sins", "mapping"),
    ("world={width:3}", "world", "unknown world"),
    ("experiment.sequences=3", "experiment.sequences", "mapping"),
    ("+experiment.sequences.a=[{clutter:0.1}]", "experiment.sequences.a[0].worlds", "missing"),
    ("experiment.sequences.a=[]", "experiment.sequences.a", "unknown key"),
    ("trace=[1]", "trace", ""),
    # unknown names of groups
    ("system=nope", "system", "unknown system 'nope'"),
    ("system=static1", "system", "did you mean static15"),
    ("experiment=set9", "experiment", "unknown experiment"),
    ("executor=slurm", "executor", "unknown executor"),
    ("world=huge", "world", "unknown world"),
    ("system=3", "system", "unknown system"),
    # override syntax
    ("sins.max_cases=[1", "sins.max_cases", "cannot parse"),
    ("=3", "=3", "no key"),
    ("~seed=0", "seed", "deleting"),
    ("hydra.run.dir=x", "hydra.run.dir", "Hydra"),
    ("sins.max_cases=10,20", "sins.max_cases", "sins run -m"),
    ("seed=${oc.env:SINS_TEST_NO_SUCH_VARIABLE}", "seed", "interpolation"),
    ("seed=${seed}", "seed", "interpolation"),
    ("a@b=1", "a", "package"),
]


@pytest.mark.parametrize("override,key,fragment", BAD_VALUES, ids=[b[0] for b in BAD_VALUES])
def test_bad_setting_is_one_line_and_writes_nothing(dirs, override, key, fragment):
    results, reports, where = dirs
    r = invoke("run", *SMALL, *where, override)
    assert_one_line_error(r, key, fragment)
    assert not results.exists() and not reports.exists()


@pytest.mark.parametrize("override,key,fragment", [b for b in BAD_VALUES[:20] + BAD_VALUES[-12:]
                                                    if "max_steps" not in b[2]])
def test_config_show_reports_the_same(override, key, fragment):
    assert_one_line_error(invoke("config", "show", override), key, fragment)


def test_staged_experiment_checks_every_stage_before_running(dirs, monkeypatch):
    """A grid point that only set2 reaches fails before set1 runs."""
    results, reports, where = dirs
    import sins_cli.run.stages

    ran = []
    monkeypatch.setattr(sins_cli.run.stages, "run_stage", lambda *a, **k: ran.append(a))
    r = invoke("run", "worlds=2", "replications=1", *where, "sins.max_steps_typo=1")
    assert_one_line_error(r, "sins.max_steps_typo")
    r = invoke("run", "worlds=2", "replications=1", *where, "max_steps=3")  # set3's control interval 8 > 3
    assert_one_line_error(r, "sins.control_interval", "max_steps")
    r = invoke("run", "worlds=2", "replications=1", *where, "experiment.name=mine")
    assert_one_line_error(r, "experiment.name", "stages keep their own")
    assert ran == [] and not results.exists() and not reports.exists()


def test_unknown_command_option_and_argument_errors_are_one_line():
    assert_one_line_error(invoke("cases", "show", "--bogus", "x"), "--bogus", "no such option")
    assert_one_line_error(invoke("nosuch"), "nosuch", "no such command")
    assert_one_line_error(invoke("world", "show", "--index", "-1"), "--index")
    assert_one_line_error(invoke("world", "show", "--index", "abc"), "--index")
    assert_one_line_error(invoke("world", "show", "--seed", "-5"), "--seed")
    assert_one_line_error(invoke("cases", "show"), "path", "missing")
    assert_one_line_error(invoke("cases", "plot", "x.parquet"), "--out", "missing")
    assert_one_line_error(invoke("run", "--bogus-option"), "--bogus-option", "unknown option")
    assert_one_line_error(invoke("run", "foo"), "foo", "not a key=value")
    assert_one_line_error(invoke("run", "=3"), "=3")
    assert_one_line_error(invoke("world", "show", "--experiment", "nope"), "--experiment", "unknown experiment")
    assert_one_line_error(invoke("world", "show", "--out", "w.txt"), "--out", ".png")
    assert_one_line_error(invoke("world", "show", "--sequence", "nope"), "--sequence")
    assert_one_line_error(invoke("world", "show", "--index", "100000"), "--index", "beyond")
    assert_one_line_error(invoke("world", "show", "--system", "nope"), "--system", "'nope'")  # with or without results


def test_help_still_works():
    r = invoke("--help")
    assert r.exit_code == 0 and "run" in r.stdout
    r = invoke("run", "--help")
    assert r.exit_code == 0 and "multirun" in r.stdout
    r = invoke()
    assert "Usage" in r.stdout and "Traceback" not in r.output


def test_real_entry_point_prints_one_line_for_usage_errors(tmp_path):
    sins = Path(sys.executable).parent / "sins"
    for args, key in ((["run", "sins.max_cases=[1"], "sins.max_cases"), (["run", "=3"], "=3"),
                      (["run", "foo"], "foo"), (["run", "--bogus-option"], "--bogus-option"),
                      (["cases", "show", "--bogus"], "--bogus")):
        p = subprocess.run([str(sins), *args, f"results_dir={tmp_path / 'r'}"], capture_output=True, text=True,
                           cwd=tmp_path, timeout=120)
        lines = p.stderr.strip().splitlines()
        assert p.returncode == 2 and len(lines) == 1 and lines[0].startswith(f"error: {key}: "), (args, p.stderr)
        assert "Traceback" not in p.stderr + p.stdout
    assert not (tmp_path / "r").exists()


def test_unreachable_dask_scheduler_is_one_line_and_quick(dirs):
    results, reports, where = dirs
    t0 = time.perf_counter()
    r = invoke("run", *SMALL, *where, "executor=dask", "executor.address=tcp://127.0.0.1:1")
    assert_one_line_error(r, "executor.address", "cannot reach the dask scheduler")
    assert time.perf_counter() - t0 < 15
    assert not results.exists() and not reports.exists()
    assert_one_line_error(invoke("run", *SMALL, *where, "executor=dask", "executor.address=not an address"),
                          "executor.address", "scheduler address")


# --- results_dir ------------------------------------------------------------------------------------

def test_results_dir_that_is_a_file(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    r = invoke("run", *SMALL, f"results_dir={f}")
    assert_one_line_error(r, "results_dir", "is a file")
    r = invoke("run", *SMALL, f"results_dir={f / 'sub'}")
    assert_one_line_error(r, "results_dir", "is a file")
    assert f.read_text() == "x"


def test_reports_dir_that_is_a_file(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    r = invoke("run", "experiment=set3", "worlds=1", "replications=1", "executor=serial",
               f"results_dir={tmp_path / 'results'}", f"reports_dir={f}")
    assert_one_line_error(r, "reports_dir", "is a file")
    assert not (tmp_path / "results").exists()


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root writes to read-only directories")
def test_results_dir_read_only(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        r = invoke("run", *SMALL, f"results_dir={ro / 'results'}")
        assert_one_line_error(r, "results_dir", "cannot write")
        assert not (ro / "results").exists()
    finally:
        ro.chmod(0o700)


def test_results_dir_not_writable_simulated(tmp_path, monkeypatch):
    """The same path as a read-only directory, for runs as root: the probe's write fails."""
    real = Path.write_text

    def deny(self, *a, **k):
        if self.name.startswith(".sins-write-probe"):
            raise PermissionError(13, "Permission denied", str(self))
        return real(self, *a, **k)

    monkeypatch.setattr(Path, "write_text", deny)
    r = invoke("run", *SMALL, f"results_dir={tmp_path / 'results'}")
    assert_one_line_error(r, "results_dir", "Permission denied")
    assert not (tmp_path / "results").exists()


# --- a good run still works ---------------------------------------------------------------------------

def test_single_run_then_rerun_skips(dirs):
    results, reports, where = dirs
    r = invoke("run", *SMALL, *where, "quiet=false")
    assert r.exit_code == 0, r.output
    assert "1 tasks (1 run, 0 already done)" in r.stderr
    r = invoke("run", *SMALL, *where, "quiet=false")
    assert r.exit_code == 0 and "1 tasks (0 run, 1 already done)" in r.stderr
    assert not reports.exists()  # a single run prints its table, it writes no report


def test_multirun_points_are_checked_before_the_first_runs(dirs):
    results, reports, where = dirs
    r = invoke("run", "-m", *SMALL, *where, "sins.max_cases=10,0")
    assert_one_line_error(r, "sins.max_cases", ">= 1")
    assert not results.exists()
    r = invoke("run", "-m", *SMALL, *where, "sins.max_cases=choice(5,6)", "sins.max_size=range(3,5)")
    assert r.exit_code == 0, r.output
    names = sorted(p.name for p in (results / "metrics").iterdir())
    assert names == ["experiment=single__max_cases-5__max_size-3", "experiment=single__max_cases-5__max_size-4",
                     "experiment=single__max_cases-6__max_size-3", "experiment=single__max_cases-6__max_size-4"]


def test_world_show_and_save_roundtrip(tmp_path):
    r = invoke("world", "show", "--experiment", "set1", "--index", "3", "--save", tmp_path / "w.json",
               "--out", tmp_path / "w.png")
    assert r.exit_code == 0, r.output
    r2 = invoke("world", "show", "--file", tmp_path / "w.json", "--system", "static15")
    assert r2.exit_code == 0, r2.output
    assert r.stdout.splitlines()[0].split(" ", 1)[1] == r2.stdout.splitlines()[0].split(" ", 1)[1]


def test_report_needs_results_and_a_writable_reports_dir(tmp_path):
    assert_one_line_error(invoke("report", f"results_dir={tmp_path / 'none'}", f"reports_dir={tmp_path / 'rep'}"),
                          "results_dir", "no results")
    assert not (tmp_path / "rep").exists()
    assert_one_line_error(invoke("report", "--experiment", "../x"), "--experiment")
    results = tmp_path / "results"
    r = invoke("run", "experiment=single", "worlds=1", "executor=serial", "max_steps=50", f"results_dir={results}")
    assert r.exit_code == 0, r.output
    (tmp_path / "file").write_text("")
    assert_one_line_error(invoke("report", "--experiment", "single", f"results_dir={results}",
                                 f"reports_dir={tmp_path / 'file'}"), "reports_dir", "is a file")


def test_unwritable_output_files_are_one_line(tmp_path):
    assert_one_line_error(invoke("world", "show", "--save", tmp_path / "no" / "such" / "dir" / "w.json"))
    (tmp_path / "d.png").mkdir()
    assert_one_line_error(invoke("world", "show", "--out", tmp_path / "d.png"), "--out", "directory")


def test_cached_composition_equals_hydra_compose():
    """compose_config composes each group choice once and applies the other overrides with
    Hydra's own code: the result must be Hydra's compose, errors included."""
    from omegaconf import OmegaConf

    from sins_cli.config import compose as C

    cases = [[], ["experiment=set2", "sins.max_cases=30"], ["system=static50", "experiment=single", "world.clutter=0.5"],
             ["+foo=1"], ["sins.max_case=3"], ["sins=3"], ["++seed=4"], ["+seed=3"], ["trace=[1]"],
             ["experiment=set1", "system=sins", "system=static15"], ["+systems.x={kind:static}"],
             ["experiment=paper", "executor=dask", "executor.address=tcp://h:1"]]
    systems, executors = C.group_options("system"), C.group_options("executor")
    cases += [[f"experiment={e}", f"system={systems[i % len(systems)]}", f"executor={executors[i % len(executors)]}",
               "world=default", "robot=default"] for i, e in enumerate(C.group_options("experiment"))]
    for ov in cases:
        got = []
        for compose in (C._compose_raw, C._hydra_compose):
            try:
                cfg = compose(ov)
                got.append((OmegaConf.to_yaml(cfg), OmegaConf.is_struct(cfg)))
            except Exception as exc:  # noqa: BLE001 - the same error either way
                got.append((type(exc).__name__, str(exc)))
        assert got[0] == got[1], ov


@pytest.mark.slow  # about 90 s: it compiles every kernel twice in fresh caches (compile_s, compile_2_workers_s)
def test_bench_quick_writes_every_key(tmp_path):
    """`sins bench --quick` runs and writes bench.json with the keys the performance section lists (its
    numbers are measurements, so only their presence and sign are checked here)."""
    import json

    out = tmp_path / "bench.json"
    res = subprocess.run([sys.executable, "-m", "sins_cli.cli", "bench", "--quick", "--out", str(out)],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    data = json.loads(out.read_text())
    for key in ("static_steps_per_s_15", "static_steps_per_s_50", "sins_steps_per_s_15", "sins_steps_per_s_50",
                "sins_static_time_ratio_15", "sins_static_time_ratio_50", "jit_speedup", "compile_s",
                "retrieval_us_15", "retrieval_us_50"):
        assert data[key] > 0, key
    assert data["quick"] is True and "paper_wall_s" not in data
    assert "sins_static_time_ratio_15" in res.stdout
