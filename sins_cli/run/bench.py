"""``sins bench``: a fixed, seeded workload that measures the kernels and the pipeline.

Steps per second are kernel steps divided by the summed wall time of the worlds
(one process: per core). The SINS / static ratio compares the mean time per
world of SINS at the recommended setting (max-cases 20, max-size 15,
control-interval 4) with static15 at 15% and static50 at 50% on the same worlds,
in the same run. ``retrieval_us`` times retrieve_best_case alone on the library
SINS learned there (a new random association and one changed case per call).
``env_steps_per_s`` and ``vector_env_steps_per_s`` are the Gymnasium environments'
control intervals per second (``sins_cli.run.env.env_rates``). ``memory_curve`` gives, for libraries of
20 to 1,000 cases, the flat, indexed, approximate and columnar memory's ms per world and retrieval
microseconds (and the approximate memory's error, D94) (``sins_cli.run.bench_memory``).
``phases_sets`` and ``phases_report`` say where a run's time goes (``sins_cli.run.phases``): the
seconds of each phase of its stages, summed over the processes and threads where they happen (busy
time: a pool's workers run at once), and of each section of its report; ``--quick`` times set 1 at
one replication and its report, the full bench the paper at 10 replications. ``scaling_*`` runs the sets
alone (no report) at 1, 2 and 4 times the worlds, each in a fresh process: their time must grow linearly
and the peak memory of the command's process and of its largest worker stay flat.
The jit speedup compares the same small workload with numba
disabled (``NUMBA_DISABLE_JIT=1``, in a subprocess). Compile time is measured in
a subprocess with an empty kernel cache, apart from every run time: one process compiling every
kernel (``compile_s``), and two starting together on one empty cache, as a cold run's two
workers do (``compile_2_workers_s``).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from numba import njit

from sins_cli.kernels.retrieval import retrieve_best_case
from sins_cli.kernels.rng import next_uniform
from sins_cli.model.files import write_text


def _kernel_rate(system: str, clutter: float, worlds: int, extra: list[str], repeats: int = 5) -> dict:
    """Steps per second of one system on a fixed sequence of worlds: the fastest of
    ``repeats`` identical runs (the results are deterministic; the fastest run is
    the one least disturbed by the rest of the machine)."""
    from sins_cli.config import compose_config, settings_of
    from sins_cli.model.simulate import run_sequence
    from sins_cli.run.tasks import warm_up

    warm_up()
    settings = settings_of(compose_config(["experiment=single", f"system={system}", "world.shortest_path=false"]
                                          + extra))
    best = None
    for _ in range(repeats):
        rows, library, _ = run_sequence(settings, "bench", f"c{clutter}", [{"clutter": clutter, "worlds": worlds}],
                                        0, system)
        ms = sum(r["time_ms"] for r in rows)
        best = ms if best is None else min(best, ms)
    steps = sum(r["steps"] for r in rows)
    return {"steps": steps, "seconds": best / 1e3, "steps_per_s": steps / (best / 1e3), "ms_per_world": best / worlds,
            "steps_per_world": steps / worlds, "retrievals_per_world": sum(r["retrievals"] for r in rows) / worlds,
            "library": library}


@njit(cache=True)
def _retrieval_loop(hist, hist_meta, ct, lengths, meta, fresh, sums, clock, scratch, out, calls, rng_state):
    """``calls`` retrievals on one library, each after a new random association, with one
    case marked changed (as reinforcement leaves it in most intervals)."""
    cap = hist.shape[0]
    for k in range(calls):
        head = hist_meta[0] + 1
        if head == cap:
            head = 0
        hist_meta[0] = head
        if hist_meta[1] < cap:
            hist_meta[1] += 1
        for d in range(hist.shape[1]):
            hist[head, d] = next_uniform(rng_state)
        fresh[k % meta[0]] = False
        retrieve_best_case(hist, hist_meta, ct, lengths, meta, fresh, True, sums, clock, scratch, out)


def _retrieval_us(library, calls: int, repeats: int = 5) -> float:
    """Microseconds per retrieval (one call per control interval) on a trained library:
    the fastest of ``repeats`` runs of the same seeded workload."""
    import numpy as np

    from sins_cli.kernels.retrieval import new_retrieval_state
    from sins_cli.kernels.rng import seed_state

    best = None
    for _ in range(repeats):
        hist = np.zeros_like(library.hist)
        hist_meta = np.array([hist.shape[0] - 1, 0], dtype=np.int64)
        sums, clock, scratch = new_retrieval_state(library.max_cases, library.ct.shape[2])
        fresh = np.ones(library.max_cases, dtype=np.bool_)
        out = np.zeros(2, dtype=np.int64)
        rng = seed_state(np.random.SeedSequence(1993))
        args = (hist, hist_meta, library.ct, library.lengths, library.meta, fresh, sums, clock, scratch, out)
        _retrieval_loop(*args, 10, rng)
        t0 = time.perf_counter()
        _retrieval_loop(*args, calls, rng)
        us = (time.perf_counter() - t0) / calls * 1e6
        best = us if best is None else min(best, us)
    return best


_PURE = """
import json, sys, time
from sins_cli.run.bench import _kernel_rate
rate = _kernel_rate(sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), [], repeats=1)
rate.pop("library")
print(json.dumps(rate))
"""

_COMPILE = """
import time
t0 = time.perf_counter()
from sins_cli.run.tasks import warm_up
warm_up()
print(time.perf_counter() - t0)
"""


def _compile_workers(n: int = 2) -> float:
    """Wall time of ``n`` processes that start ``warm_up`` together on one empty kernel cache,
    as a cold run's pool workers do (they compile different kernel groups at once)."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        t0 = time.perf_counter()
        procs = [subprocess.Popen([sys.executable, "-c", _COMPILE], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  text=True, env=env) for _ in range(n)]
        errors = [p.communicate(timeout=1800)[1] for p in procs]
        wall = time.perf_counter() - t0
    for p, err in zip(procs, errors):
        if p.returncode != 0:
            raise RuntimeError(err.strip().splitlines()[-1] if err.strip() else "compile subprocess failed")
    return wall


def _subprocess_json(code: str, args: list[str], env_extra: dict) -> str:
    env = dict(os.environ, **env_extra)
    res = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env, timeout=1800)
    if res.returncode != 0:
        raise RuntimeError(res.stderr.strip().splitlines()[-1] if res.stderr.strip() else "benchmark subprocess failed")
    return res.stdout.strip().splitlines()[-1]


def _wall(args: list[str], command: str = "run", env_extra: dict | None = None) -> tuple[float, str]:
    """Wall time of a ``sins`` command in a fresh process (imports included), and its stderr."""
    env = dict(os.environ, **(env_extra or {}))
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "sins_cli.cli", command, *args], capture_output=True, text=True,
                         timeout=3600, env=env)
    if res.returncode != 0:
        raise RuntimeError(res.stderr.strip()[-500:])
    return time.perf_counter() - t0, res.stderr


_STAGES_ONLY = """
import json, resource, sys, time
from sins_cli.run.executors import shared_pool
from sins_cli.run.plan import plan_cached
from sins_cli.run import stages
planned = plan_cached(sys.argv[1:])
t0 = time.perf_counter()
walls = {}
with shared_pool():
    for stage, sov, tasks in planned.plans:
        walls[stage] = stages.run_stage(stage, sov, quiet=True, tasks=tasks).wall_s
wall = time.perf_counter() - t0
rss = [resource.getrusage(who).ru_maxrss / 1024 for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
print(json.dumps({"wall_s": wall, "stages": walls, "rss_mb": rss}))
"""


def _scaling(extra: list[str], quick: bool) -> dict:
    """The sets alone (no report) at 1, 2 and 4 times the worlds, each from an empty results directory in a
    fresh process: their wall time (the stages') and the peak memory of the command's process and of its
    largest worker [MB]. Linear time and flat memory: the 4x run takes 4x the 1x run's time (within 10%)."""
    base = 100 if quick else 200
    grid = ["experiment=set1", "replications=1"] if quick else ["replications=10"]
    sets = ("set1",) if quick else ("set1", "set2", "set3", "set4")
    out = {}
    for factor in (1, 2, 4):
        with tempfile.TemporaryDirectory() as tmp:
            got = json.loads(_subprocess_json(_STAGES_ONLY, grid + [f"worlds={base * factor}", f"results_dir={tmp}/r",
                                                                     f"reports_dir={tmp}/rep", *extra], {}))
        out[f"scaling_sets_s_{factor}x"] = sum(got["stages"].get(name, 0.0) for name in sets)
        out[f"scaling_rss_mb_main_{factor}x"], out[f"scaling_rss_mb_worker_{factor}x"] = got["rss_mb"]
    out["scaling_time_ratio_4x_over_1x"] = out["scaling_sets_s_4x"] / max(1e-9, out["scaling_sets_s_1x"])
    out["scaling_rss_ratio_4x_over_1x"] = (max(out["scaling_rss_mb_main_4x"], out["scaling_rss_mb_worker_4x"])
                                           / max(1e-9, out["scaling_rss_mb_main_1x"], out["scaling_rss_mb_worker_1x"]))
    return out


def _kernel_cpu_s(results_dir: str, sets=("set1", "set2", "set3", "set4")) -> float:
    """The navigation kernels' own time in the sets: the sum of ``time_ms`` of all their rows [s]."""
    from sins_cli.run.store import read_metrics

    return sum(float(read_metrics(results_dir, name)["time_ms"].sum()) for name in sets) / 1e3


_STAGE_LINE = re.compile(r"^\[(?P<stage>[\w.-]+)\] \d+ tasks .*?, (?P<worlds>\d+) worlds run, (?P<s>[\d.]+) s ->", re.M)


def _pipeline(extra: list[str]) -> dict:
    """The whole paper as a user runs it (10 replications), each command in a fresh process: a
    first run with an empty kernel cache (cold), the same from scratch with a warm cache, a rerun
    with nothing to do, and ``sins report`` alone."""
    grid = ["replications=10"]
    out = {}
    with tempfile.TemporaryDirectory() as tmp, tempfile.TemporaryDirectory() as cache:
        where = [f"results_dir={tmp}/cold", f"reports_dir={tmp}/cold_rep"]
        cold, _ = _wall(grid + where + extra, env_extra={"NUMBA_CACHE_DIR": cache})
        where = [f"results_dir={tmp}/r", f"reports_dir={tmp}/rep"]
        warm, log = _wall(grid + where + extra)
        stages = [m for m in _STAGE_LINE.finditer(log) if m["stage"] in ("set1", "set2", "set3", "set4")]
        sets_s = sum(float(m["s"]) for m in stages)
        worlds = sum(int(m["worlds"]) for m in stages)
        kernel = _kernel_cpu_s(f"{tmp}/r")
        noop, _ = _wall(grid + where + extra)
        report, _ = _wall(where + extra, command="report")  # unchanged results: the report is reused (D53)
        rebuild, _ = _wall(where + extra + ["overwrite=true"], command="report")  # drawn again from the results
    out["paper_wall_s"] = warm
    out["paper_sets_s"] = sets_s
    out["paper_kernel_cpu_s"] = kernel
    from sins_cli.config import compose_config
    from sins_cli.run.workers import workers_of

    cfg = compose_config(grid + extra)
    workers = workers_of(cfg.executor)
    out["paper_sets_wall_over_kernel_cpu_per_worker"] = sets_s / (kernel / workers) if kernel > 0 else 0.0
    out["paper_report_s"] = report
    out["paper_report_rebuild_s"] = rebuild
    out["rerun_noop_s"] = noop
    out["cold_extra_s"] = cold - warm
    out["worlds_per_s_pipeline"] = worlds / sets_s if sets_s > 0 else 0.0
    out["robustness_s"], out["robustness_peers_s"] = _robustness(extra)
    return out


_CONDITION_LINE = re.compile(r"^\[robustness\] (peers(?:-seed-\d+)?): .* ([0-9.]+) s$")


def _robustness(extra: list[str]) -> tuple[float, float]:
    """``sins robustness`` at its defaults from nothing (an empty results_dir, as on a fresh clone: the
    baseline runs too), in a fresh process; and the part of it its peers' conditions ran (D93), from their
    lines."""
    with tempfile.TemporaryDirectory() as tmp:
        seconds, err = _wall([f"results_dir={tmp}/r", f"reports_dir={tmp}/rep", *extra], command="robustness")
    peers = sum(float(m.group(2)) for m in map(_CONDITION_LINE.match, err.splitlines()) if m)
    return seconds, peers


def _phases(extra: list[str], quick: bool) -> dict:
    """``sins run`` in a fresh process, by phase (``run.phases``, written where ``SINS_PHASES`` says). The
    time outside every stage, the planning and the report is ``run_other`` (imports, the checks and the
    estimate, the lock); ``sets_wall_over_kernel_cpu_per_worker`` is the stages' wall time over the
    kernels' time per worker (1: the workers do nothing but navigate)."""
    from sins_cli.config import compose_config
    from sins_cli.run.workers import workers_of
    from sins_cli.run.phases import OUT_ENV

    grid = ["experiment=set1", "replications=1"] if quick else ["replications=10"]
    cfg = compose_config(grid + extra)
    workers = workers_of(cfg.executor)
    with tempfile.TemporaryDirectory() as tmp:
        dump = Path(tmp) / "phases.json"
        wall, _ = _wall(grid + [f"results_dir={tmp}/r", f"reports_dir={tmp}/rep", *extra],
                        env_extra={OUT_ENV: str(dump)})
        data = json.loads(dump.read_text())
    got, walls = data["phases"], data["walls"]
    report_wall, stages_wall = walls.get("report", 0.0), walls.get("stages", 0.0)
    report = {k.split(".", 1)[1]: v for k, v in got.items() if k.startswith("report.")}
    sets = {k: v for k, v in got.items() if not k.startswith("report.")}
    sets["run_other"] = max(0.0, wall - stages_wall - report_wall - sets.get("plan", 0.0))
    kernel = sets.get("kernel", 0.0)
    return {"phases_sets": dict(sorted(sets.items(), key=lambda kv: -kv[1])),
            "phases_report": dict(sorted(report.items(), key=lambda kv: -kv[1])),
            "phases_run_wall_s": wall, "phases_sets_wall_s": stages_wall, "phases_report_wall_s": report_wall,
            "phases_kernel_s": kernel,
            "phases_workers": workers,
            "sets_wall_over_kernel_cpu_per_worker": stages_wall / (kernel / workers) if kernel > 0 else 0.0}


def _fmt(value) -> str:
    if isinstance(value, int):
        return f"{value:,}"
    return f"{value:,.3f}" if value < 100 else f"{value:,.1f}" if value < 1e4 else f"{value:,.0f}"


def run_bench(quick: bool = False, out: Path = Path("bench.json"), overrides: list[str] | None = None) -> dict:
    from rich.console import Console
    from rich.table import Table

    extra = list(overrides or [])
    worlds = 100 if quick else 1000
    result: dict = {"quick": quick, "worlds_per_measure": worlds}
    with tempfile.TemporaryDirectory() as cache:
        result["compile_s"] = float(_subprocess_json(_COMPILE, [], {"NUMBA_CACHE_DIR": cache}))
    result["compile_2_workers_s"] = _compile_workers(2)
    t0 = time.perf_counter()
    from sins_cli.run.tasks import warm_up

    warm_up()
    result["warm_load_s"] = time.perf_counter() - t0
    rec = ["sins.max_cases=20", "sins.max_size=15", "sins.control_interval=4"]
    for clutter, tag, static in ((0.15, "15", "static15"), (0.5, "50", "static50")):
        st = _kernel_rate(static, clutter, worlds, extra)
        sn = _kernel_rate("sins", clutter, worlds, extra + rec)
        result[f"static_steps_per_s_{tag}"] = st["steps_per_s"]
        result[f"sins_steps_per_s_{tag}"] = sn["steps_per_s"]
        result[f"static_ms_per_world_{tag}"] = st["ms_per_world"]
        result[f"sins_ms_per_world_{tag}"] = sn["ms_per_world"]
        result[f"sins_static_time_ratio_{tag}"] = sn["ms_per_world"] / st["ms_per_world"]
        result[f"static_steps_per_world_{tag}"] = st["steps_per_world"]
        result[f"sins_steps_per_world_{tag}"] = sn["steps_per_world"]
        result[f"sins_retrievals_per_world_{tag}"] = sn["retrievals_per_world"]
        lib = sn["library"]
        result[f"sins_library_cases_{tag}"] = lib.n_cases
        result[f"sins_library_mean_length_{tag}"] = float(lib.lengths[: lib.n_cases].mean()) if lib.n_cases else 0.0
        if lib.n_cases:
            result[f"retrieval_us_{tag}"] = _retrieval_us(lib, 2000 if quick else 20000)
    small = 5
    jit = _kernel_rate("sins", 0.5, small, [])
    pure = json.loads(_subprocess_json(_PURE, ["sins", "0.5", str(small)], {"NUMBA_DISABLE_JIT": "1"}))
    result["pure_python_steps_per_s"] = pure["steps_per_s"]
    result["jit_steps_per_s_small"] = jit["steps_per_s"]
    result["jit_speedup"] = jit["steps_per_s"] / pure["steps_per_s"]
    from sins_cli.run.env import env_rates

    result.update(env_rates(quick))  # the Gymnasium environments' control intervals per second
    result.update(_phases(extra, quick))  # where a run's time goes, by phase
    from sins_cli.run.bench_memory import memory_curve

    result["memory_curve"] = memory_curve(quick, extra)  # flat, indexed, approximate, columnar (D91, D94, D97, D99)
    if not quick:  # the pipeline: minutes (four runs of the paper's commands)
        result.update(_pipeline(extra))
    result.update(_scaling(extra, quick))  # the sets at 1, 2 and 4 times the worlds
    targets = {"static_steps_per_s_15": (">=", 10e6), "static_steps_per_s_50": (">=", 2e6),
               "sins_static_time_ratio_15": ("<=", 2.0), "sins_static_time_ratio_50": ("<=", 2.0),
               "sets_wall_over_kernel_cpu_per_worker": ("<=", 1.4), "scaling_time_ratio_4x_over_1x": ("<=", 4.4),
               "scaling_rss_ratio_4x_over_1x": ("<=", 1.1)}
    if not quick:  # the pipeline's targets hold for the whole paper (10 replications) on the 2-core machine
        targets.update({"paper_wall_s": ("<=", 12.0), "paper_sets_s": ("<=", 5.0), "paper_report_s": ("<=", 4.0),
                        "paper_sets_wall_over_kernel_cpu_per_worker": ("<=", 1.4),
                        "paper_report_rebuild_s": ("<=", 3.0), "rerun_noop_s": ("<=", 1.5),
                        "cold_extra_s": ("<=", 20.0), "robustness_s": ("<=", 600.0)})
    table = Table(title="sins bench" + (" --quick" if quick else ""))
    for col in ("measure", "value", "target", "met"):
        table.add_column(col)
    rows = []
    for key, value in result.items():  # a breakdown's phases one row each, under its name
        rows += [(f"{key}.{k}", v) for k, v in value.items()] if isinstance(value, dict) else [(key, value)]
    for key, value in rows:
        if key in ("quick", "worlds_per_measure"):
            continue
        tgt = targets.get(key)
        met = "" if tgt is None else ("yes" if (value >= tgt[1] if tgt[0] == ">=" else value <= tgt[1]) else "no")
        table.add_row(key, _fmt(value),
                      "" if tgt is None else f"{tgt[0]} {tgt[1]:,.0f}" if tgt[1] >= 100 else f"{tgt[0]} {tgt[1]}", met)
    Console(width=120).print(table)
    write_text(Path(out), json.dumps(result, indent=1, sort_keys=True) + "\n")
    return result
