"""Tasks: one grid point x one replication of an experiment.

``plan_tasks`` expands an experiment's declared grid (its world sequences, its
systems and its SINS grid, see ``conf/experiment/``) into tasks, each carrying
the fully resolved settings of its grid point. ``run_task`` runs one task in
whatever process the executor chose and returns its rows, its case library and
its traces; it touches no file, so any executor gives identical results.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sins_cli.config import compose_config, config_hash, settings_of
from sins_cli.model.kinds import kind_of, kinds
from sins_cli.model.names import FUTURE_WORK_KEYS, LATER_READINGS, PAPER_READINGS, UNREAD_PERCEPTION
from sins_cli.run.phases import collecting, phase, timed

if TYPE_CHECKING:  # pandas is imported where it is used: a run with nothing to do needs none
    import pandas as pd

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no compile locks
    fcntl = None

# settings that do not change a task's results
_NOT_RESULTS = ("results_dir", "reports_dir", "overwrite", "quiet", "force", "wait_for_lock", "executor", "replications", "experiment", "trace",
                "estimators", "claims", "report", "robustness", "beyond")


@dataclass
class Task:
    experiment: str
    stream: str           # the world seed stream (the experiment's name unless a sweep shares one)
    sequence: str
    segments: list
    point: str            # e.g. "sins-mc10-ms10-ci4" or "static15"
    system: str           # partition value: the system's name
    replication: int
    settings: dict
    config_hash: str
    trace_worlds: list = field(default_factory=list)
    # the contents of input files (a world file, an initial case library), read once by the
    # planner so that workers on other machines need no shared disk
    inputs: dict = field(default_factory=dict)
    # what its files record of the run (``store.provenance``), set by the stage that runs it: then its
    # files come back encoded (``run.encode``) in place of its rows, library and traces
    provenance: dict | None = None

    @property
    def task_id(self) -> str:
        return f"{self.sequence}__{self.point}__r{self.replication:03d}"

    @property
    def file(self) -> str:
        return f"system={self.system}/{self.task_id}.parquet"

    @property
    def n_worlds(self) -> int:
        return int(sum(int(s["worlds"]) for s in self.segments))


@dataclass
class TaskResult:
    task_id: str
    table: object         # its rows: a pyarrow Table (or a pandas DataFrame); ``rows`` gives the frame
    library: dict | None
    traces: dict
    wall_s: float
    phases: dict = field(default_factory=dict)  # seconds per phase in the process that ran it (run.phases)
    # its files, encoded where it ran (``sins_cli.run.encode``): kind -> EncodedFile; then table, library
    # and traces are dropped (they are in the files)
    files: dict = field(default_factory=dict)

    @property
    def rows(self) -> pd.DataFrame:
        import pandas as pd

        return self.table if isinstance(self.table, pd.DataFrame) else self.table.to_pandas()


def _point_name(settings: dict) -> str:
    sysname = settings["system"]["name"]
    if not kind_of(settings["system"]["kind"]).case_library:
        return sysname
    s = settings["sins"]
    return f"{sysname}-mc{s['max_cases']}-ms{s['max_size']}-ci{s['control_interval']}"


def _hashed_settings(settings: dict) -> dict:
    data = {k: v for k, v in settings.items() if k not in _NOT_RESULTS}
    if not settings["world"].get("suite"):  # no suite: its settings change nothing (and old hashes hold)
        data["world"] = {k: v for k, v in data["world"].items() if k not in ("suite", "suite_order")}
    # world.shortest_max_obstacles only refuses a world before the run, it never changes a row (D42)
    data["world"] = {k: v for k, v in data["world"].items() if k != "shortest_max_obstacles"}
    kind = kind_of(settings["system"]["kind"])
    if not kind.perceives and isinstance(data.get("robot"), dict):  # its rows never read the perception
        data["robot"] = {**data["robot"], **{k: v for k, v in UNREAD_PERCEPTION.items() if k in data["robot"]}}
    # a kind's hash holds only the kind sections it uses (and a new kind's section changes no other hash)
    kind.hashed_settings(data, settings)
    if isinstance(data.get("sins"), dict):
        data["sins"] = _paper_future_work(data["sins"])
    for section, readings in LATER_READINGS.items():  # a later reading at the stored one is in no hash
        if isinstance(data.get(section), dict):
            data[section] = {k: v for k, v in data[section].items() if readings.get(k, object()) != v}
            if not data[section]:
                data.pop(section)
    # the paper's systems are in every hash (SINS starts from a static one, the bandit's arms are static
    # ones); any other system only in its own, as is a system that pins the paper's future work (D92)
    own = settings["system"]["name"]
    data["systems"] = {name: spec for name, spec in data["systems"].items()
                       if name == own or (_paper_kind(spec.get("kind")) and not _pins_future_work(spec))}
    return data


def _paper_future_work(sins: dict) -> dict:
    """The sins section without the future-work keys that are at the paper's readings (D92): selection=similar
    (goal_target then is never read) and memory=flat change no row, so every earlier hash holds."""
    out = dict(sins)
    if out.get("selection", PAPER_READINGS["selection"]) == PAPER_READINGS["selection"]:
        out.pop("selection", None)
        out.pop("goal_target", None)
    if out.get("memory", PAPER_READINGS["memory"]) == PAPER_READINGS["memory"]:
        out.pop("memory", None)
    if out.get("memory") != "approximate":  # memory_leaves is read by the approximate memory only (D94)
        out.pop("memory_leaves", None)
    return out


def _pins_future_work(spec: dict) -> bool:
    """A system entry whose own sins.* settings set one of the future-work keys (D92) or of the later readings
    (``names.LATER_READINGS``, such as the learner that forgets between worlds)."""
    return any(k in (spec.get("sins") or {}) for k in (*FUTURE_WORK_KEYS, *LATER_READINGS["sins"]))


def _paper_kind(name) -> bool:
    kind = kinds().get(name)
    return kind is not None and kind.paper


def task_hash(settings: dict, segments: list, replication: int, sequence: str, stream: str, trace: list) -> str:
    """The config hash of one task: everything that can change its rows, and nothing else."""
    return config_hash({"settings": _hashed_settings(settings), "segments": segments, "replication": replication,
                        "sequence": sequence, "stream": stream, "trace": list(trace)})


def grid_points(cfg, overrides: list[str]) -> list[dict]:
    """The settings of every system point of an experiment (not yet per sequence)."""
    exp = cfg.experiment
    points = []
    for name in exp.systems:
        sysname = cfg.system.name if name == "selected" else str(name)
        base = list(overrides) + [f"system={sysname}"]
        pinned = {f"sins.{k}" for k in (cfg.systems[sysname].get("sins") or {})}
        keys = [k for k in exp.sins_grid.keys() if k not in pinned]  # a variant's own settings are not swept
        if kind_of(cfg.systems[sysname].kind).case_library and keys:
            for values in itertools.product(*[list(exp.sins_grid[k]) for k in keys]):
                extra = [f"{k}={v}" for k, v in zip(keys, values)]
                points.append(settings_of(compose_config(base + extra, shared=True)))
        else:
            points.append(settings_of(compose_config(base, shared=True)) if name != "selected" else settings_of(cfg))
    return points


@timed("plan")
def plan_tasks(cfg, overrides: list[str]) -> list[Task]:
    """Every task of the experiment ``cfg.experiment`` (one per point x sequence x replication; the timing
    run, experiment=timing: one per sequence, ``sins_cli.run.timing``)."""
    if [o.split("=", 1)[1] for o in overrides if o.startswith("experiment=")][-1:] == ["timing"]:
        from sins_cli.run.timing import plan_timing

        return plan_timing(cfg, overrides)
    exp = cfg.experiment
    stream = exp.world_stream or exp.name
    points = grid_points(cfg, overrides)
    tasks = []
    loaded: dict = {}
    suite_size = _suite_size(cfg, overrides, loaded)
    for seq_label, segments in exp.sequences.items():
        segs = [{"clutter": float(s["clutter"]), "worlds": suite_size or int(s["worlds"])} for s in segments]
        for settings in points:
            point = _point_name(settings)
            for rep in range(int(cfg.replications)):
                h = task_hash(settings, segs, rep, str(seq_label), stream, list(cfg.trace.worlds))
                tasks.append(Task(exp.name, stream, str(seq_label), segs, point, settings["system"]["name"], rep,
                                  settings, h, list(cfg.trace.worlds), _inputs(settings, loaded)))
    return tasks


def _suite_size(cfg, overrides: list[str], loaded: dict) -> int:
    """With a world suite and no explicit ``worlds``, a sequence has one world per suite file."""
    if not cfg.world.get("suite") or any(o.split("=", 1)[0].lstrip("+~") == "worlds" for o in overrides):
        return 0
    return len(_load_suite(cfg.world.suite, loaded))


def _load_suite(spec: str, loaded: dict) -> list[dict]:
    from sins_cli.config.inputs import load_suite_checked

    key = ("suite", spec)
    if key not in loaded:
        loaded[key] = load_suite_checked(spec)
    return loaded[key]


def _inputs(settings: dict, loaded: dict) -> dict:
    """The input files a task needs, read (and checked) once per path."""
    from sins_cli.model.library import library_arrays, load_library
    from sins_cli.model.world import load_world

    out = {}
    wfile = settings["world"].get("file")
    if wfile:
        key = ("world", wfile)
        if key not in loaded:
            loaded[key] = load_world(wfile).to_dict()
        out["world"] = loaded[key]
    if settings["world"].get("suite"):
        out["suite"] = _load_suite(settings["world"]["suite"], loaded)
    sins = settings["sins"]
    if kind_of(settings["system"]["kind"]).case_library and sins.get("initial_cases"):
        key = ("cases", sins["initial_cases"], int(sins["max_cases"]), int(sins["max_size"]))
        if key not in loaded:
            lib = load_library(sins["initial_cases"], int(sins["max_cases"]), int(sins["max_size"]))
            loaded[key] = library_arrays(lib)
        out["initial_cases"] = loaded[key]
    return out


# the kernel groups a run compiles (``warm_up``): the control loop, the worlds' seeds and
# generator, the shortest path (only with world.shortest_path)
WARM_GROUPS = ("navigate", "shortest", "worlds")
_WARMED: set = set()


def task_groups(settings: dict) -> tuple:
    """The kernel groups a task of these settings calls."""
    return tuple(g for g in WARM_GROUPS if g != "shortest" or settings["world"].get("shortest_path", False))


def warm_up(groups=WARM_GROUPS) -> None:
    """Compile (or load from the cache) the kernels of ``groups`` once in this process, so that
    no world's time_ms includes JIT compilation.

    Each group is compiled under its own inter-process lock (``_compile_lock``): processes that
    start together on an empty kernel cache (a pool's workers) take the free groups first and
    compile them in parallel, then wait for the others' and load them from the cache, so no
    kernel compiles twice at the same time. Warm caches make every lock free at once."""
    todo = [g for g in groups if g not in _WARMED]
    while todo:
        group = None
        for g in todo:
            with _compile_lock(g, wait=False) as free:
                if free:
                    _WARM_UP[g]()
                    group = g
                    break
        if group is None:  # every group left is being compiled elsewhere: wait for the first, then load it
            group = todo[0]
            with _compile_lock(group, wait=True):
                _WARM_UP[group]()
        todo.remove(group)
        _WARMED.add(group)


@contextlib.contextmanager
def _compile_lock(group: str, wait: bool):
    """An exclusive lock (``flock``) per kernel group and kernel cache; yields whether it is held
    (always true with ``wait``). Without ``fcntl`` (not POSIX) it is always free."""
    if fcntl is None:  # pragma: no cover - not POSIX
        yield True
        return
    import numba

    # in the kernel cache itself (numba's __pycache__ next to the kernels without NUMBA_CACHE_DIR),
    # else in the temporary directory, named after the cache
    cache = numba.config.CACHE_DIR or str(Path(__file__).resolve().parents[1] / "kernels" / "__pycache__")
    key = hashlib.sha256(os.path.abspath(cache).encode()).hexdigest()[:16]
    fd = None
    for path in (Path(cache) / f"sins-compile-{group}.lock",
                 Path(tempfile.gettempdir()) / f"sins-compile-{key}-{group}.lock"):
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
            break
        except OSError:
            continue
    if fd is None:  # no lock to be had: compile as if alone
        yield True
        return
    locked = False
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
            locked = True
        except BlockingIOError:  # another process holds it
            pass
        except OSError:  # no locking on this file system: compile as if alone
            wait = True
        try:
            yield locked or wait
        finally:
            if locked:
                fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def _warm_world():
    from sins_cli.model.world import World

    return World(10.0, 10.0, np.array([1.0, 1.0]), np.array([9.0, 9.0]), np.array([5.0]), np.array([5.0]),
                 np.array([1.0]))


def _warm_navigate() -> None:
    """The control loop: each system kind, with incremental and exhaustive retrieval, on a small
    world with one obstacle (one compiled kernel serves them all)."""
    from sins_cli.kernels.records import BANDIT, RANDOM, SINS, STATIC
    from sins_cli.kernels.rng import seed_state
    from sins_cli.model.library import new_library
    from sins_cli.model.simulate import build_kernel, simulate_world

    world = _warm_world()
    for kind in (STATIC, RANDOM, SINS):
        for incremental in (False, True):
            kernel = build_kernel(_WARM_UP_SETTINGS)
            cfg = kernel[0]
            cfg.kind = kind
            cfg.incremental = incremental
            simulate_world(world, kernel, seed_state(np.random.SeedSequence(1)), new_library(3, 3))
    # the bandit's state is an argument of its own (one arm, one context and the start context)
    kernel = build_kernel(_WARM_UP_SETTINGS)
    kernel[0].kind = BANDIT
    kernel[0].bandit_bins = 1
    simulate_world(world, kernel, seed_state(np.random.SeedSequence(1)), new_library(3, 3),
                   peer=(np.ones((1, 4)), np.ones((2, 1, 2))))


def _warm_worlds() -> None:
    from sins_cli.model.packed import warm_up_worlds

    warm_up_worlds(_WARM_UP_WORLD)


def _warm_shortest() -> None:
    from sins_cli.model.packed import warm_up_shortest

    warm_up_shortest(_warm_world())


_WARM_UP = {"navigate": _warm_navigate, "shortest": _warm_shortest, "worlds": _warm_worlds}

# the world settings of warm_up: a small world with a few obstacles
_WARM_UP_WORLD = {"width": 20.0, "height": 20.0, "start_goal_distance": 15.0, "border": 1.0,
                  "clutter_definition": "occupied_over_free", "start_goal_clearance": 1.0, "radius_min": 1.0,
                  "radius_max": 2.0, "max_attempts": 100, "allow_overlap": True}

# a small, self-contained settings dict for warm_up (every switch on, so every branch compiles)
_WARM_UP_SETTINGS = {
    "robot": {"max_step": 1.0, "safety_margin": 0.3, "sphere_of_influence": 2.0, "goal_radius": 1.0,
              "sensor_range": 5.0, "density_norm": 5.0, "collision_distance": 0.3},
    "system": {"kind": "static", "obstacle_gain": 1.0, "goal_gain": 1.0, "noise_gain": 0.3, "noise_persistence": 2.0},
    "systems": {"static15": {"obstacle_gain": 1.0, "goal_gain": 1.0, "noise_gain": 0.3, "noise_persistence": 2.0}},
    "params": {"obstacle_gain": (0.5, 5.0), "goal_gain": (0.1, 2.0), "noise_gain": (0.0, 2.0),
               "noise_persistence": (1.0, 15.0)},
    "max_steps": 20,
    "sins": {"initial_system": "static15", "control_interval": 4, "learning": True, "alpha": 0.5, "beta": 1.0,
             "lam": 0.9, "good_motion": 0.2, "rho_velocity": "text", "reinforce_weights": "printed",
             "reinforce_align": "next", "retrieval": "incremental", "explore": True, "extend": True,
             "explore_range": "full", "create_min_uses": 1, "replacement": "least_used"},
}


def run_task(task: Task) -> TaskResult:
    """Run one task: its system through its world sequence, one replication (a timing task: every
    system of its experiment, ``sins_cli.run.timing``). Its phases' seconds come back with it. A task
    with its ``provenance`` returns its files encoded (``run.encode``) in place of its rows, library
    and traces."""
    with collecting() as sums:
        with phase("task_other"):
            result = _run_task(task)
        if task.provenance is not None:
            from sins_cli.run.encode import encode_files

            with phase("encode"):
                result.files = encode_files(task, result, task.provenance)
            result.table, result.library, result.traces = None, None, {}
    result.phases = sums.as_dict()
    return result


def _run_task(task: Task) -> TaskResult:
    if task.settings["system"]["kind"] == "timing":
        from sins_cli.run.timing import run_timing

        return run_timing(task)
    from sins_cli.model.library import library_arrays, library_of_arrays
    from sins_cli.model.simulate import run_columns
    from sins_cli.model.world import world_from_dict
    from sins_cli.run import phases

    with phase("warm_up"):
        warm_up(task_groups(task.settings))
    t0 = time.perf_counter()
    settings = task.settings
    sins = settings["sins"]
    inputs = task.inputs or _inputs(settings, {})
    library = None
    if "initial_cases" in inputs:
        library = library_of_arrays(inputs["initial_cases"], copy=True)
    world_override = world_from_dict(inputs["world"]) if "world" in inputs else None
    if kind_of(settings["system"]["kind"]).code is None:  # a controller or a policy, driven from Python
        from sins_cli.run.adaptive import run_adaptive_columns

        columns = run_adaptive_columns(settings, task.stream, task.sequence, task.segments, task.replication,
                                       task.point, world_override=world_override, suite=inputs.get("suite"))
        lib, traces = None, {}
    else:
        columns, lib, traces = run_columns(settings, task.stream, task.sequence, task.segments, task.replication,
                                           task.point, library=library, trace_worlds=task.trace_worlds,
                                           world_override=world_override, suite=inputs.get("suite"),
                                           timer=phases)  # the worlds, the kernel calls and the shortest path
    with phase("rows"):
        from sins_cli.run.encode import columns_table

        kind = kind_of(settings["system"]["kind"])
        n = len(columns["world_index"])
        table = columns_table({"point": task.point, "sequence": task.sequence, "config_hash": task.config_hash,
                               "replication": int(task.replication), **columns,
                               "max_cases": int(sins["max_cases"]) if kind.case_library else 0,
                               "max_size": int(sins["max_size"]) if kind.case_library else 0,
                               "control_interval": int(kind.interval(settings))}, n)
    lib_arrays = library_arrays(lib) if kind.case_library else None
    return TaskResult(task.task_id, table, lib_arrays, traces, time.perf_counter() - t0)
