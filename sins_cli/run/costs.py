"""What a run will take before it starts: compiling the kernels on a cold cache, the fixed costs of
the command (its start, its workers, its report) and the worlds (D113).

Every figure below was measured on the project's 2-core host (Intel Xeon 2.0 GHz), shared with other
runs, in fresh processes; ``host_speed`` scales them up on a host that is slower (a small fixed workload
against that host's time, ``PROBE_REF_S``) or more loaded. A cold cache is read from numba's own cache index of each
kernel group's entry point (``cold_groups``): a group whose index is missing, from another numba or
another state of its source is compiled by the run, and the run says so (``CompileWatch``).
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass, field

from sins_cli.model.kinds import kind_of
from sins_cli.run.workers import cores, workers_of

# --- measured figures (D113) ----------------------------------------------------------------------
# the probe's best time on the reference host (``host_speed``: 300,000 additions in pure Python)
PROBE_REF_S = 0.023
# the reference host's load the figures are for: runnable processes per core (a load of 3 on its 2 cores; the
# fixed costs, measured at loads of 5-7, were divided by about 1.6)
REF_LOAD_PER_CPU = 1.5
# compiling each kernel group in one process on an empty cache [s] (``sins_cli.run.tasks.warm_up`` per
# group, the reference host at a load of 3 on its 2 cores): the control loop, the shortest path, the worlds;
# the timing run's timed loop (``kernels.cputime``), compiled by the first timing task, the others cached
COMPILE_S = {"navigate": 69.0, "shortest": 20.2, "worlds": 6.3, "timing": 4.0}
# a group's entry points: its kernels are compiled (and cached) with them (``tasks._WARM_UP``)
ENTRY_POINTS = {"navigate": (("batch", "navigate_worlds"),), "shortest": (("batch", "shortest_worlds"),),
                "worlds": (("worldgen", "generate_worlds"), ("seeds", "system_states")),
                "timing": (("cputime", "navigate_timed"),)}
START_S = 1.5         # the command's start to its plan line: Python, the imports, the plan
IN_PROCESS_S = 1.5    # a stage run in the command's process: loading the cached kernels, pandas and pyarrow
POOL_S = 4.5          # a local pool's start: each worker spawned, its imports and the cached kernels loaded
TABLE_S = 1.5         # a single experiment's estimators table, and the command's exit
REPORT_S = 12.0       # a small experiment's report (tables, figures, claims), and the command's exit
REPORT_ROW_S = 1e-5   # the report's time per result row beyond that (the paper's: about 30 s for 1.5 M rows)
WORLD_S = 8e-5        # a world's pipeline time per worker beside its steps and its shortest path (generation, rows)
TASK_S = 0.01         # a task's files written and its manifest entry, in the command's process
# ``sins robustness``: planning the paper once, then each condition (its config composed, its tasks derived);
# the robustness report (every condition's claims) beside the paper report redrawn with its column
GRID_PLAN_S = 2.0
GRID_CONDITION_S = 1.0
GRID_REPORT_S = 3.0
GRID_REPORT_CONDITION_S = 2.5
STEP_S = {"sins": 1.0e-6, "lm": 6e-7, "bandit": 6e-7}  # a control-loop step, by kind (others: STEP_OTHER_S)
STEP_OTHER_S = 2.6e-7  # a static or random step
STEP_PYTHON_S = 2e-5   # a step of a controller or policy written in Python (one call per step at most)
STEP_OBSTACLE_S = 1e-9  # each obstacle of the world adds this to a step
STEPS_PER_U = 5.0      # steps a world takes per unit of start-goal distance per max_step (at most max_steps)
SHORTEST_OBSTACLE2_S = 1.5e-6  # a world's shortest path: this times its obstacles squared, up to the knee,
SHORTEST_KNEE = 208.0          # then as their square root. Measured: 15 ms at 100 random obstacles, 53 ms at
#                                200; 45 ms at 170 circles of an imported map, 0.08-0.12 s at 880 (the model
#                                within 1.8x of these); random circles are slower at many: 0.16 s at 400, 0.35
#                                s at 800 (2.4x and 3.1x the model), but generated worlds hold a few dozen


def host_speed() -> float:
    """How much slower this host runs than the reference host the figures are for: its speed, the best of
    three runs of a small pure-Python workload against ``PROBE_REF_S`` (never below 1: a short probe on a
    shared host reads fast when it gets a core to itself), times its load: the square root of 1 + the
    runnable processes per core (``os.getloadavg``) against 1 + ``REF_LOAD_PER_CPU``, within [0.6, 2] (the
    figures' host, idle, ran them in 0.5-0.65 of the time; a load of 5-7 slowed small runs by 1-1.5, not
    by the 1.4-1.8 the load says: the probe sees part of it, and the average lags)."""
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        s = 0
        for i in range(300_000):
            s += i * i
        best = min(best, time.perf_counter() - t0)
    try:
        per_cpu = os.getloadavg()[0] / cores()
    except (OSError, AttributeError):  # no load average on this system
        per_cpu = REF_LOAD_PER_CPU
    load = ((1.0 + per_cpu) / (1.0 + REF_LOAD_PER_CPU)) ** 0.5
    return min(6.0, max(1.0, best / PROBE_REF_S) * min(2.0, max(0.6, load)))


def _entry_caches(groups):
    """(group, numba's cache file object of each entry point, or None where there is no cache)."""
    import importlib

    for g in groups:
        for module, name in ENTRY_POINTS[g]:
            dispatcher = getattr(importlib.import_module(f"sins_cli.kernels.{module}"), name)
            yield g, getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)


def cold_groups(groups=tuple(COMPILE_S)) -> list[str]:
    """The kernel groups numba's cache cannot load: an entry point whose cache index is missing, was
    written by another numba version or for another state of its source file, or lists no compiled
    version. Read from numba's index files (nothing is compiled); imports the kernel modules. Not to be
    called while a kernel compiles in another thread (numba's locks): ``CompileWatch`` reads files only."""
    cold = []
    for g, cache_file in _entry_caches(groups):
        if g in cold or cache_file is None:  # no cache (NUMBA_DISABLE_JIT): nothing to compile or wait for
            continue
        try:
            overloads = cache_file._load_index()
        except Exception:  # an index numba cannot read is one it will write again
            overloads = {}
        if not overloads:
            cold.append(g)
    return cold


def index_files(groups) -> list[str]:
    """The paths of the cache index files of the groups' entry points (what ``CompileWatch`` polls)."""
    return [f._index_path for _g, f in _entry_caches(groups) if f is not None]


@dataclass
class Cost:
    """A run's seconds by part: compiling the kernels, the fixed costs, the worlds."""

    compile_s: float = 0.0
    fixed_s: float = 0.0
    worlds_s: float = 0.0
    cold: list = field(default_factory=list)

    @property
    def seconds(self) -> float:
        return self.compile_s + self.fixed_s + self.worlds_s


def _world_facts(task) -> list[tuple[int, float, float]]:
    """(worlds, obstacles per world, start-goal distance [u]) of each part of a task's worlds: a file's
    or suite's own, a generated segment's expected number of obstacles."""
    import math

    from sins_cli.model.world import covered_fraction

    w = task.settings["world"]
    suite = [f.get("world", f) for f in task.inputs.get("suite") or ()]  # a suite's entries hold their world
    files = suite or ([task.inputs["world"]] if "world" in task.inputs else [])
    if files:
        n = task.n_worlds
        obstacles = sum(len(f.get("obstacles", ())) for f in files) / len(files)
        dist = sum(math.dist(f.get("start", (0, 0)), f.get("goal", (0, 0))) for f in files) / len(files)
        return [(n, obstacles, dist)]
    r0, r1 = float(w["radius_min"]), float(w["radius_max"])
    mean_area = math.pi * (r0 * r0 + r0 * r1 + r1 * r1) / 3.0
    out = []
    for seg in task.segments:
        covered = covered_fraction(float(seg["clutter"]), str(w["clutter_definition"]))
        out.append((int(seg["worlds"]), covered * float(w["width"]) * float(w["height"]) / mean_area,
                    float(w["start_goal_distance"])))
    return out


def _step_s(kind_name: str) -> float:
    kind = kind_of(kind_name)
    if kind.code is None and not kind.internal:
        return STEP_PYTHON_S
    return STEP_S.get(kind_name, STEP_OTHER_S)


def task_seconds(task) -> float:
    """One task's worlds on one worker [s] (the reference host): each world's pipeline time and steps;
    its shortest path comes apart (``shortest_seconds``), as a worker computes it once for every task
    that sees the same worlds. A timing task runs each of its systems on its worlds, repeatedly."""
    s = task.settings
    timing = s.get("timing") if isinstance(s.get("timing"), dict) else None
    if timing and "settings" in timing:
        per = [str(p["system"]["kind"]) for p in timing["settings"].values()]
        runs = int(timing.get("replications", 1)) * int(timing.get("repeats", 1))
    else:
        per, runs = [str(s["system"]["kind"])], 1
    max_step, max_steps = float(s["robot"]["max_step"]), int(s["max_steps"])
    total = 0.0
    for n, obstacles, dist in _world_facts(task):
        steps = min(max_steps, STEPS_PER_U * dist / max(1e-9, max_step))
        total += n * sum(WORLD_S + steps * (_step_s(k) + STEP_OBSTACLE_S * obstacles) for k in per)
    return total * runs


def shortest_world_s(obstacles: float) -> float:
    """A world's shortest path [s]: quadratic in its obstacles, as their square root beyond ``SHORTEST_KNEE``."""
    return SHORTEST_OBSTACLE2_S * obstacles ** 2 / (1.0 + (obstacles / SHORTEST_KNEE) ** 1.5)


def shortest_seconds(tasks) -> float:
    """The shortest paths of the tasks' worlds, each world once per (stream, sequence, replication) [s]."""
    seen, total = set(), 0.0
    for t in tasks:
        w = t.settings["world"]
        key = (t.stream, t.sequence, t.replication, t.settings.get("seed"))
        if not w.get("shortest_path", False) or key in seen:
            continue
        seen.add(key)
        limit = int(w.get("shortest_max_obstacles", 10 ** 9))
        total += sum(n * shortest_world_s(obstacles) for n, obstacles, _d in _world_facts(t)
                     if obstacles <= limit)
    return total


def compile_seconds(cold: list[str], workers: int) -> float:
    """The wall time of compiling the cold groups [s] (the reference host): one after the other in one
    process; a pool's workers take different groups at once (``tasks.warm_up``'s locks), so the longest
    group, or the sum over the workers, whichever is longer."""
    times = [COMPILE_S[g] for g in cold]
    if not times:
        return 0.0
    if workers <= 1:
        return sum(times)
    return max(max(times), sum(times) / workers)


def run_cost(cfg, todo: list, report: str | None, rows: int = 0, speed: float | None = None,
             cold: list[str] | None = None, conditions: int = 0) -> Cost:
    """The cost of running the tasks ``todo`` (those not done) on ``cfg``'s executor, then ``report``
    (``"table"``: a single experiment's table; ``"report"``: a report of ``rows`` result rows; None:
    nothing); ``cold``: the kernel groups to compile (read from the cache when None); ``conditions``: a
    robustness grid's, planned, run and reported on (its paper report is ``report``)."""
    workers = workers_of(cfg.executor)
    pooled = workers > 1 and len(todo) > 1 and cfg.executor.name != "serial"
    grid = (GRID_PLAN_S + (GRID_CONDITION_S + GRID_REPORT_CONDITION_S) * conditions + GRID_REPORT_S
            if conditions else 0.0)
    if not todo:
        return Cost(fixed_s=(START_S + grid) * (speed or 1.0))
    speed = host_speed() if speed is None else speed
    cold = cold_groups() if cold is None else cold
    from sins_cli.run.tasks import WARM_GROUPS, task_groups

    used = {g for t in todo for g in task_groups(t.settings)}
    if pooled:
        used = set(WARM_GROUPS)  # a pool's workers warm every group
    if any(str(t.settings["system"]["kind"]) == "timing" for t in todo):
        used.add("timing")
    cold = [g for g in cold if g in used]
    fixed = START_S + grid + (POOL_S if pooled else IN_PROCESS_S) + TASK_S * len(todo)
    if report == "table":
        fixed += TABLE_S
    elif report == "report":
        fixed += REPORT_S + REPORT_ROW_S * rows
    work = sum(task_seconds(t) for t in todo) + shortest_seconds(todo)
    return Cost(compile_s=compile_seconds(cold, workers if pooled else 1) * speed, fixed_s=fixed * speed,
                worlds_s=work / (workers if pooled else 1) * speed, cold=cold)


class CompileWatch:
    """While the kernels compile on a cold cache: one line when it starts, ``compiling kernels (first
    run only, about N min)``, and one when they are compiled: when the cache index of every cold group's
    entry point has been written since (numba writes it once the kernel is compiled and saved), found by
    looking at the files every ``poll_s`` in a thread (the workers compile; this process may only wait).
    The thread touches no numba object: a compilation under way holds numba's locks."""

    def __init__(self, cold: list[str], seconds: float, log, poll_s: float = 1.0):
        self.cold, self.seconds, self.log, self.poll_s = list(cold), seconds, log, poll_s
        self.done = threading.Event()
        self._stop = threading.Event()
        self._thread = None
        self.t0 = time.perf_counter()

    def line(self) -> str:
        minutes = max(1, round(self.seconds / 60 + 0.25))
        return f"compiling kernels (first run only, about {minutes} min)"

    def __enter__(self):
        _CURRENT.append(self)
        paths = index_files(self.cold) if self.cold else []
        if not paths:
            self.done.set()
            return self
        self.log(self.line())
        self.t0 = time.perf_counter()
        before = {p: _mtime(p) for p in paths}
        self._thread = threading.Thread(target=self._watch, args=(before,), name="sins-compile-watch", daemon=True)
        self._thread.start()
        return self

    def _watch(self, before: dict) -> None:
        while not self._stop.wait(self.poll_s):
            if all(_mtime(p) not in (None, was) for p, was in before.items()):
                _COMPILED_AT[:] = [time.perf_counter()]
                self.done.set()
                self.log(f"kernels compiled ({time.perf_counter() - self.t0:.0f} s)")
                return

    def __exit__(self, *exc):
        if self in _CURRENT:
            _CURRENT.remove(self)
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        return False


def _mtime(path: str):
    try:
        return os.stat(path).st_mtime_ns
    except OSError:
        return None


_CURRENT: list = []
_COMPILED_AT: list = []


def compiled_at() -> float | None:
    """When this process last saw the kernels compiled (``time.perf_counter()``), or None: a rate or a
    time left counts from then, not from a start the compilation took."""
    return _COMPILED_AT[0] if _COMPILED_AT else None


def compiling() -> bool:
    """Whether the kernels of a run of this process are still compiling (a progress bar says so)."""
    return bool(_CURRENT) and not _CURRENT[-1].done.is_set()
