"""The timing run (experiment ``timing``, decision D65): the CPU time per world of every set-1 system.

Claim C10 (SINS costs more time per world than the static systems) needs times that do not
depend on what else the machine is doing. Set 1's ``time_ms`` is the wall time of each world
in a task of its own, so two workers sharing two cores, or anything else running, move it.
Here one task per sequence (clutter) runs every system of the experiment (set 1's five) on
the same worlds in one process: the first worlds of ``REPLICATIONS`` replications of the
experiment's world stream (set 1's), world by world and system by system, ``REPEATS`` times
with the order of the systems rotated by one each repeat, and records the CPU time of the
thread around each world's control loop (``kernels.cputime.navigate_timed``) beside its wall
time. Each system keeps its own state (SINS's case library, the system streams) through a
replication's worlds exactly as in set 1, so a world's outcome equals set 1's row of it, in
every repeat: the rows are deterministic in everything but the times (``cpu_ms``, the same in
``time_ms``, and ``wall_ms``).

One row per (system point, replication, world, repeat), with set 1's estimator columns. The task
goes through the ordinary store (Parquet, manifest, resume) on any executor; whichever process runs
it does all of its timing, so the systems it compares share that process's conditions.
"""

from __future__ import annotations

import copy
import time

import numpy as np
import pandas as pd

from sins_cli.config import ConfigError, config_hash
from sins_cli.kernels.perception import N_OUTPUTS
from sins_cli.kernels.cputime import navigate_timed
from sins_cli.kernels.records import OUTCOME
from sins_cli.kernels.seeds import system_states
from sins_cli.model.library import new_library
from sins_cli.model.packed import random_worlds
from sins_cli.model.seeding import label_key
from sins_cli.model.kinds import kind_of
from sins_cli.model.simulate import build_kernel

TIMING = "timing"          # the experiment group whose tasks are planned here
KIND = "timing"            # the system kind of a timing task (it runs every system of the experiment)
REPLICATIONS = 5           # replications of the world stream timed (replications 0 .. 4), whatever `replications`
REPEATS = 5                # runs of every world by every system; the order of the systems rotates per repeat
VERSION = 1                # of this protocol, in the config hash
# the six estimators' columns are there as in every experiment's rows (the report's final tables read
# them); time_ms is the CPU time here, cpu_ms beside it says so, wall_ms is the same world's wall time
COLUMNS = ("point", "sequence", "config_hash", "replication", "world_index", "world_seed", "clutter", "repeat",
           "order", "solved", "steps", "distance", "optimal_distance", "actual_optimal_ratio", "virtual_collisions",
           "time_ms", "cpu_ms", "wall_ms")

_NO_PEER = (np.zeros((0, N_OUTPUTS)), np.zeros((0, 0, 2)))


def _state(settings: dict):
    """A kind's state carried across the worlds (the bandit's posteriors), or no state."""
    state = kind_of(settings["system"]["kind"]).state
    return state(settings) if state is not None else _NO_PEER
_NO_TRACE = np.zeros((1, 6))


def is_timing(task) -> bool:
    return task.settings["system"]["kind"] == KIND


def timing_hash(points: dict, segs: list, sequence: str, stream: str) -> str:
    """The config hash of a timing task: every system point's hashed settings, its worlds and its stream."""
    from sins_cli.run.tasks import _hashed_settings

    return config_hash({"timing": VERSION, "replications": REPLICATIONS, "repeats": REPEATS, "segments": segs,
                        "sequence": sequence, "stream": stream,
                        "points": {name: _hashed_settings(s) for name, s in points.items()}})


def plan_timing(cfg, overrides: list[str]) -> list:
    """One task per sequence of the experiment: every system point of its grid, timed together."""
    from sins_cli.run.tasks import Task, _point_name, grid_points

    exp = cfg.experiment
    if cfg.world.get("file") or cfg.world.get("suite"):
        raise ConfigError("world.file: the timing run times the experiment's random worlds; leave world.file and "
                          "world.suite unset")
    stream = exp.world_stream or exp.name
    points = {_point_name(s): s for s in grid_points(cfg, overrides)}
    if not points:
        raise ConfigError("experiment.systems: the timing run needs at least one system")
    tasks = []
    for seq_label, segments in exp.sequences.items():
        segs = [{"clutter": float(s["clutter"]), "worlds": int(s["worlds"])} for s in segments]
        h = timing_hash(points, segs, str(seq_label), stream)
        settings = copy.deepcopy(next(iter(points.values())))
        settings["system"] = {"name": TIMING, "kind": KIND}
        settings["world"]["shortest_path"] = False  # not timed, not needed
        settings["timing"] = {"replications": REPLICATIONS, "repeats": REPEATS, "points": list(points),
                              "settings": copy.deepcopy(points)}
        tasks.append(Task(exp.name, stream, str(seq_label), segs, TIMING, TIMING, 0, settings, h, []))
    return tasks


def _fresh(settings: dict, name: str, packed) -> dict:
    """A system's state at the start of a replication's worlds: its streams, an empty library, its outputs."""
    n = packed.which.shape[0]
    states = np.empty(n, dtype=np.int64)
    system_states(packed.world_seeds, label_key(name), states)
    sins = settings["sins"]
    return {"states": states, "library": new_library(int(sins["max_cases"]), int(sins["max_size"])).arrays(),
            "peer": _state(settings),
            "outcomes": np.zeros(n, dtype=OUTCOME), "cpu": np.zeros(n, dtype=np.int64),
            "wall": np.zeros(n, dtype=np.int64)}


def _world(i: int, packed, kernel, s: dict) -> None:
    navigate_timed(i, packed.which, packed.offsets, packed.obs_x, packed.obs_y, packed.obs_r, packed.scenes, kernel,
                   s["library"], s["peer"], s["states"], _NO_TRACE, s["outcomes"], s["cpu"], s["wall"])


def run_timing(task):
    """Run one timing task (``plan_timing``) in this process; its rows, no library, no trace."""
    from sins_cli.run.tasks import TaskResult, task_groups, warm_up

    warm_up(task_groups(task.settings))
    t0 = time.perf_counter()
    spec = task.settings["timing"]
    names = list(spec["points"])
    settings = spec["settings"]
    kernels = {name: build_kernel(settings[name]) for name in names}
    worlds = [random_worlds(settings[names[0]], task.stream, task.sequence, task.segments, rep)
              for rep in range(int(spec["replications"]))]
    for name in names:  # load (or compile) the timed kernel and touch every system's code before timing
        _world(0, worlds[0], kernels[name], _fresh(settings[name], name, worlds[0]))
    first: dict = {}
    parts: dict = {c: [] for c in COLUMNS if c not in ("sequence", "config_hash")}
    for repeat in range(int(spec["repeats"])):
        order = names[repeat % len(names):] + names[:repeat % len(names)]
        for rep, packed in enumerate(worlds):
            state = {name: _fresh(settings[name], name, packed) for name in names}
            for i in range(packed.which.shape[0]):  # world by world, system by system
                for name in order:
                    _world(i, packed, kernels[name], state[name])
            for name in names:
                s = state[name]
                outcome = s["outcomes"][["solved", "steps", "collisions", "distance"]].copy()
                seen = first.setdefault((name, rep), outcome)
                if not np.array_equal(seen, outcome):
                    raise RuntimeError(f"timing: {name}'s worlds of replication {rep} differ between repeats")
                _rows(parts, names.index(name), rep, repeat, order.index(name), packed, s)
    cols = {c: np.concatenate(v) for c, v in parts.items()}
    # rows in (system in the grid's order, replication, world, repeat) order
    rows = np.lexsort((cols["repeat"], cols["world_index"], cols["replication"], cols["point"]))
    cols = {c: v[rows] for c, v in cols.items()}
    cols["point"] = np.asarray(names, dtype=object)[cols["point"]]
    cols["sequence"] = np.full(len(rows), task.sequence, dtype=object)
    cols["config_hash"] = np.full(len(rows), task.config_hash, dtype=object)
    df = pd.DataFrame({c: cols[c] for c in COLUMNS})
    return TaskResult(task.task_id, df, None, {}, time.perf_counter() - t0)


def _rows(parts: dict, point: int, rep: int, repeat: int, position: int, packed, s: dict) -> None:
    """Append one system's rows of one replication and repeat to the columns ``parts``."""
    n = packed.which.shape[0]
    o = s["outcomes"]
    for name, values in (("point", np.full(n, point)), ("replication", np.full(n, rep, dtype=np.int64)),
                         ("world_index", np.arange(n, dtype=np.int64)), ("world_seed", packed.world_seeds.copy()),
                         ("clutter", packed.clutter[packed.which]), ("repeat", np.full(n, repeat, dtype=np.int64)),
                         ("order", np.full(n, position, dtype=np.int64)), ("solved", o["solved"].copy()),
                         ("steps", o["steps"].copy()), ("distance", o["distance"].copy()),
                         ("optimal_distance", packed.optimal[packed.which]),
                         ("actual_optimal_ratio", o["distance"] / packed.optimal[packed.which]),
                         ("virtual_collisions", o["collisions"].copy()), ("time_ms", s["cpu"] / 1e6),
                         ("cpu_ms", s["cpu"] / 1e6), ("wall_ms", s["wall"] / 1e6)):
        parts[name].append(values)
