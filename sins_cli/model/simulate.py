"""Simulate one system on a sequence of worlds: one result row per world.

This is the layer between the numba kernels and the pipelines: it builds the
kernel's plain arrays from a plain settings dict (see ``sins_cli.config``),
generates each world from its seed, times each world, and keeps one case
library alive across the whole sequence.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from sins_cli.kernels import control as S
from sins_cli.model.library import Library, new_library
from sins_cli.kernels.rng import seed_state
from sins_cli.model.seeding import system_seed, world_seed, world_seed_sequence
from sins_cli.kernels.shortest import shortest_of_world
from sins_cli.model.world import World, generate_world

PARAM_NAMES = ("obstacle_gain", "goal_gain", "noise_gain", "noise_persistence")
KINDS = {"static": S.STATIC, "random": S.RANDOM, "sins": S.SINS}
RHO_MODES = {"text": 0, "literal": 1}
WEIGHT_MODES = {"printed": 0, "recency": 1}
ALIGN_MODES = {"next": 0, "printed": 1}
RETRIEVAL_MODES = {"incremental": 1, "exhaustive": 0}


class _Attr(dict):
    """dict with attribute access, for world settings."""

    __getattr__ = dict.__getitem__


@dataclass
class Kernel:
    """The arrays ``run_world`` takes, built once per sequence."""

    geom: np.ndarray
    modes: np.ndarray
    knobs: np.ndarray
    initial_params: np.ndarray
    lo: np.ndarray
    hi: np.ndarray


def param_ranges(settings: dict) -> tuple[np.ndarray, np.ndarray]:
    ranges = settings["params"]
    lo = np.array([float(ranges[n][0]) for n in PARAM_NAMES])
    hi = np.array([float(ranges[n][1]) for n in PARAM_NAMES])
    return lo, hi


def build_kernel(settings: dict, trace: bool = False) -> Kernel:
    robot = settings["robot"]
    system = settings["system"]
    sins = settings["sins"]
    kind = KINDS[system["kind"]]
    geom = np.zeros(S.N_GEOM)
    geom[S.G_WIDTH] = settings["world"]["width"]
    geom[S.G_HEIGHT] = settings["world"]["height"]
    geom[S.G_MAX_STEP] = robot["max_step"]
    geom[S.G_MARGIN] = robot["safety_margin"]
    geom[S.G_SPHERE] = robot["sphere_of_influence"]
    geom[S.G_GOAL_RADIUS] = robot["goal_radius"]
    geom[S.G_SENSOR_RANGE] = robot["sensor_range"]
    geom[S.G_DENSITY_NORM] = robot["density_norm"]
    # a virtual collision within radius + collision_distance; null = the safety margin (D28)
    cd = robot.get("collision_distance")
    geom[S.G_COLLISION] = robot["safety_margin"] if cd is None else cd
    modes = np.zeros(S.N_MODES, dtype=np.int64)
    modes[S.M_KIND] = kind
    modes[S.M_CONTROL_INTERVAL] = sins["control_interval"]
    modes[S.M_MAX_STEPS] = settings["max_steps"]
    modes[S.M_LEARNING] = 1 if sins["learning"] else 0
    modes[S.M_RHO] = RHO_MODES[sins["rho_velocity"]]
    modes[S.M_WEIGHTS] = WEIGHT_MODES[sins["reinforce_weights"]]
    modes[S.M_ALIGN] = ALIGN_MODES[sins["reinforce_align"]]
    modes[S.M_INCREMENTAL] = RETRIEVAL_MODES[sins["retrieval"]]
    modes[S.M_TRACE] = 1 if trace else 0
    modes[S.M_EXPLORE] = 1 if sins.get("explore", True) else 0
    modes[S.M_EXTEND] = 1 if sins.get("extend", True) else 0
    modes[S.M_EXPLORE_CASE_RANGE] = 1 if sins.get("explore_range", "full") == "case" else 0
    modes[S.M_CREATE_MIN_USES] = int(sins.get("create_min_uses", 1))
    modes[S.M_REPLACEMENT] = 1 if sins.get("replacement", "none") == "least_used" else 0
    knobs = np.zeros(S.N_KNOBS)
    knobs[S.K_ALPHA] = sins["alpha"]
    knobs[S.K_BETA] = sins["beta"]
    knobs[S.K_LAMBDA] = sins["lam"]
    knobs[S.K_GOOD_MOTION] = sins["good_motion"]
    if kind == S.SINS:
        start = settings["systems"][sins["initial_system"]]
    else:
        start = system
    initial = np.array([float(start.get(n, 0.0) or 0.0) for n in PARAM_NAMES])
    lo, hi = param_ranges(settings)
    return Kernel(geom, modes, knobs, initial, lo, hi)


def simulate_world(world: World, kernel: Kernel, rng_state: np.ndarray, library: Library,
                   trace: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """Run one world; returns (the kernel's output array, wall time [ms])."""
    out = np.zeros(S.N_OUT)
    # the robot's rectangle is the world's own (a world file brings its size)
    kernel.geom[S.G_WIDTH] = world.width
    kernel.geom[S.G_HEIGHT] = world.height
    if trace is None:
        trace = np.zeros((1, 6))
    t0 = time.perf_counter_ns()
    S.run_world(world.obs_x, world.obs_y, world.obs_r, world.start, world.goal, kernel.geom, kernel.modes,
                kernel.knobs, kernel.initial_params, kernel.lo, kernel.hi, rng_state, library.cases,
                library.ct, library.lengths, library.meta, library.stats, library.used, library.hist, trace, out)
    return out, (time.perf_counter_ns() - t0) / 1e6


def world_settings(settings: dict, clutter: float) -> _Attr:
    w = _Attr(settings["world"])
    w["clutter"] = clutter
    return w


def world_of_seed(world: dict, ws: int, clutter: float) -> World:
    """The random world (section 3.1) a ``world_seed`` names, under the ``world`` settings, at ``clutter``."""
    wcfg = _Attr(world)
    wcfg["clutter"] = float(clutter)
    return generate_world(world_seed_sequence(int(ws)), wcfg)


def world_at(settings: dict, stream: str, sequence: str, replication: int, index: int,
             clutter: float) -> tuple[int, World]:
    """World ``index`` of a stream's sequence in one replication: (its world_seed, the world)."""
    ws = world_seed(settings["seed"], stream, sequence, replication, index)
    return ws, world_of_seed(settings["world"], ws, clutter)


def iter_worlds(settings: dict, experiment: str, sequence_label: str, segments: list, replication: int):
    """Yield (index, world_seed, world) over a sequence of clutter segments."""
    index = 0
    for seg in segments:
        for _ in range(int(seg["worlds"])):
            ws, world = world_at(settings, experiment, sequence_label, replication, index, float(seg["clutter"]))
            yield index, ws, world
            index += 1


def run_sequence(settings: dict, experiment: str, sequence_label: str, segments: list, replication: int,
                 system_label: str, library: Library | None = None, trace_worlds=(),
                 world_override: World | None = None):
    """Run one system through one world sequence.

    Returns (rows, library, traces): rows is a list of dicts, one per world;
    traces maps world index -> float64[steps + 1, 6] (x, y, four parameters).
    """
    trace_worlds = set(int(i) for i in trace_worlds)
    kernel = build_kernel(settings)
    kernel_trace = build_kernel(settings, trace=True) if trace_worlds else kernel
    sins = settings["sins"]
    if library is None:
        library = new_library(int(sins["max_cases"]), int(sins["max_size"]))
    rows = []
    traces = {}
    if world_override is not None:
        worlds = ((i, world_seed(settings["seed"], experiment, sequence_label, replication, i), world_override)
                  for i in range(int(sum(int(s["worlds"]) for s in segments))))
    else:
        worlds = iter_worlds(settings, experiment, sequence_label, segments, replication)
    with_shortest = bool(settings["world"].get("shortest_path", False))
    last_world, shortest = None, float("nan")
    for index, ws, world in worlds:
        rng_state = seed_state(system_seed(ws, system_label))
        if index in trace_worlds:
            buf = np.zeros((int(settings["max_steps"]) + 1, 6))
            out, ms = simulate_world(world, kernel_trace, rng_state, library, buf)
            traces[index] = buf[: int(out[S.O_STEPS]) + 1].copy()
        else:
            out, ms = simulate_world(world, kernel, rng_state, library)
        solved = bool(out[S.O_SOLVED])
        optimal = world.optimal_distance
        # the true shortest collision-free distance (sins_cli/shortest.py), outside the timed call
        if not with_shortest:
            shortest = float("nan")
        elif world is not last_world:
            shortest = shortest_of_world(world)
            last_world = world
        rows.append({
            "clutter": float(world.clutter),
            "achieved_clutter": float(world.achieved_clutter),
            "n_obstacles": int(world.obs_x.shape[0]),
            "world_index": index,
            "world_seed": ws,
            "solved": solved,
            "steps": int(out[S.O_STEPS]),
            "distance": float(out[S.O_DISTANCE]),
            "optimal_distance": optimal,
            "actual_optimal_ratio": float(out[S.O_DISTANCE]) / optimal,
            "shortest_distance": shortest,
            "actual_shortest_ratio": (float(out[S.O_DISTANCE]) / shortest if 0.0 < shortest < float("inf")
                                      else float("nan")),
            "virtual_collisions": int(out[S.O_COLLISIONS]),
            "time_ms": ms,
            "retrievals": int(out[S.O_RETRIEVALS]),
            "created": int(out[S.O_CREATED]),
            "reinforced": int(out[S.O_REINFORCED]),
            "explored": int(out[S.O_EXPLORED]),
            "extended": int(out[S.O_EXTENDED]),
            "n_cases": int(library.meta[0]),
            "mean_case_length": float(library.lengths[: library.meta[0]].mean()) if library.meta[0] else 0.0,
        })
    return rows, library, traces
