"""Simulate one system on a sequence of worlds: one result row per world.

This is the layer between the numba kernels and the pipelines: it builds the
kernel's named records (``sins_cli.kernels.records``) from a plain settings dict
(see ``sins_cli.config``),
generates each world from its seed, times each world, and keeps one case
library alive across the whole sequence.
"""

from __future__ import annotations

import contextlib
import itertools

import numpy as np

from sins_cli.kernels import control as S
from sins_cli.kernels.bandit import n_contexts
from sins_cli.kernels.batch import navigate_worlds
from sins_cli.kernels.records import OUTCOME, SCENE, SETTINGS, new_record
from sins_cli.kernels.seeds import system_states
from sins_cli.model.kinds import kind_of
from sins_cli.model.library import Library, library_arrays, library_of_arrays, new_library
from sins_cli.model.names import (ABSENT_READINGS, ALIGN_CHOICES, LM_SITUATIONS, MEMORY_CHOICES, PARAM_NAMES,
                                  RETRIEVAL_MODES, RHO_CHOICES, SELECTION_CHOICES, WEIGHT_CHOICES, AttrDict)
from sins_cli.model.packed import finite_ratio, pack_worlds, random_worlds, sequence_world_seeds
from sins_cli.model.seeding import label_key, system_seed, world_seed, world_seed_sequence  # noqa: F401 - system_seed for callers
from sins_cli.model.suites import suite_order, suite_worlds
from sins_cli.model.world import World, generate_world

# the columns of a world's trace (``run_world``'s ``trace``): the robot's position [u], the four
# schema parameters, and SINS's case in use and its match position (-1: none yet, or not SINS)
TRACE_COLUMNS = ("x", "y", *PARAM_NAMES, "case", "position")


# the ``peer`` of every kind but the bandit's, made once (``control.no_peer``'s arrays, made by numpy:
# importing this module compiles nothing)
_NO_PEER = (np.zeros((0, S.N_OUTPUTS)), np.zeros((0, 0, 2)))
_NO_TRACE = np.zeros((1, 6))
_ZERO = np.zeros(1, dtype=np.int64)


class _Untimed:
    """``run_columns``' phase timer when its caller passes none: it times nothing (the run layer passes its
    own, ``sins_cli.run.phases``; this layer imports nothing above it)."""

    @staticmethod
    def phase(name: str):
        return contextlib.nullcontext()

    @staticmethod
    def part(name: str, seconds: float) -> None:
        return None


def param_ranges(settings: dict) -> tuple[np.ndarray, np.ndarray]:
    """(lowest, highest) allowed value of each schema parameter, in ``PARAM_NAMES`` order."""
    ranges = settings["params"]
    lo = np.array([float(ranges[n][0]) for n in PARAM_NAMES])
    hi = np.array([float(ranges[n][1]) for n in PARAM_NAMES])
    return lo, hi


def sins_settings(settings: dict, section: str = "sins") -> dict:
    """A settings dict's ``sins`` (or ``random``) section, each key it leaves out at the value every config
    gives it (``names.ABSENT_READINGS``)."""
    return {**ABSENT_READINGS[section], **(settings.get(section) or {})}


def build_kernel(settings: dict, trace: bool = False) -> np.ndarray:
    """The ``SETTINGS`` record (``sins_cli.kernels.records``) of a settings dict, built once per sequence."""
    robot = settings["robot"]
    system = settings["system"]
    sins = sins_settings(settings)
    rec = new_record(SETTINGS)
    cfg = rec[0]
    cfg.max_step = robot["max_step"]
    cfg.safety_margin = robot["safety_margin"]
    cfg.sphere_of_influence = robot["sphere_of_influence"]
    cfg.goal_radius = robot["goal_radius"]
    cfg.sensor_range = robot["sensor_range"]
    cfg.density_norm = robot["density_norm"]
    # a virtual collision within radius + collision_distance; null = the safety margin (D28)
    cd = robot.get("collision_distance")
    cfg.collision_distance = robot["safety_margin"] if cd is None else cd
    kind = kind_of(system["kind"])
    if kind.code is None:
        raise ValueError(f"system kind {kind.name!r} runs from Python (model.adaptive), not in the control loop")
    cfg.kind = kind.code
    interval = kind.interval(settings)
    # a static system has no interval of its own; the record keeps SINS's (it is never reached)
    cfg.control_interval = interval if interval > 0 else sins["control_interval"]
    cfg.max_steps = settings["max_steps"]
    cfg.tracing = bool(trace)
    kind.fill(settings, cfg)
    cfg.params_lo[:], cfg.params_hi[:] = param_ranges(settings)
    cfg.learning = bool(sins["learning"])
    cfg.alpha = sins["alpha"]
    cfg.beta = sins["beta"]
    cfg.lam = sins["lam"]
    cfg.good_motion = sins["good_motion"]
    cfg.rho_velocity = RHO_CHOICES[sins["rho_velocity"]]
    cfg.reinforce_weights = WEIGHT_CHOICES[sins["reinforce_weights"]]
    cfg.reinforce_align = ALIGN_CHOICES[sins["reinforce_align"]]
    cfg.incremental = RETRIEVAL_MODES[sins["retrieval"]]
    cfg.explore = bool(sins["explore"])
    cfg.extend = bool(sins["extend"])
    cfg.explore_case_range = sins["explore_range"] == "case"
    cfg.create_min_uses = int(sins["create_min_uses"])
    cfg.replacement = sins["replacement"] == "least_used"
    # readings of what the paper leaves open, each at the paper's reading when a settings dict has none
    cfg.create_after_update = sins["create_against"] == "updated"
    cfg.create_copies_history = sins["create_copies"] == "history"
    cfg.history_across_worlds = bool(sins["history_across_worlds"])
    cfg.random_redraw = int(sins_settings(settings, "random")["redraw_every"])
    # the paper's future work (section 4, D90-D91); a settings dict from before them is the paper's SINS
    cfg.selection = SELECTION_CHOICES[sins["selection"]]
    # one value per perceived input, in INPUT_NAMES' order (D90)
    cfg.goal_target[:] = [float(v) for v in sins["goal_target"]]
    cfg.memory = MEMORY_CHOICES[sins["memory"]]
    cfg.memory_leaves = int(sins["memory_leaves"])  # read by memory=approximate only (D94)
    return rec


def momentum_settings(settings: dict, cfg) -> None:
    """Learning Momentum's fields of the ``SETTINGS`` record ``cfg`` (D45): its thresholds, its
    table (situation x parameter) and its bounds, each kept inside the parameter's allowed range."""
    lm = settings["lm"]
    cfg.lm_window = lm["window"]
    cfg.lm_no_movement = lm["no_movement"]
    cfg.lm_progress = lm["progress"]
    cfg.lm_obstacles = lm["obstacles"]
    for i, case in enumerate(LM_SITUATIONS):
        for k, name in enumerate(PARAM_NAMES):
            cfg.lm_change_lo[i, k], cfg.lm_change_hi[i, k] = lm["table"][case][name]
    lo, hi = param_ranges(settings)
    for k, name in enumerate(PARAM_NAMES):
        cfg.lm_bound_lo[k] = max(float(lm["bounds"][name][0]), lo[k])
        cfg.lm_bound_hi[k] = min(float(lm["bounds"][name][1]), hi[k])


def bandit_arms(settings: dict) -> np.ndarray:
    """The bandit's parameter vectors (D46): its static systems', then the grid of fractions of
    each allowed range, crossed (the first parameter slowest); float64[n_arms, 4]."""
    bandit = settings["bandit"]
    rows = [[float(settings["systems"][name][p]) for p in PARAM_NAMES] for name in bandit["arms"]]
    lo, hi = param_ranges(settings)
    for fractions in itertools.product([float(f) for f in bandit["grid"]], repeat=len(PARAM_NAMES)):
        rows.append([lo[k] + f * (hi[k] - lo[k]) for k, f in enumerate(fractions)])
    return np.array(rows, dtype=np.float64).reshape(-1, len(PARAM_NAMES))


def new_bandit(settings: dict) -> tuple[np.ndarray, np.ndarray]:
    """The bandit's state before a sequence's first world (``records.PEER_ARRAYS``): its arms
    and every (context, arm)'s Beta(prior, prior)."""
    arms = bandit_arms(settings)
    prior = float(settings["bandit"]["prior"])
    return arms, np.full((n_contexts(int(settings["bandit"]["bins"])), arms.shape[0], 2), prior)


def scene_of(world: World) -> np.ndarray:
    """The ``SCENE`` record of a world: its rectangle, start and goal [u]."""
    rec = new_record(SCENE)
    rec[0].width = world.width
    rec[0].height = world.height
    rec[0].start[:] = world.start
    rec[0].goal[:] = world.goal
    return rec


def simulate_world(world: World, kernel: np.ndarray, rng_state: np.ndarray, library: Library,
                   trace: np.ndarray | None = None, peer: tuple | None = None):
    """Run one world under the ``SETTINGS`` record ``kernel``; returns (its ``OUTCOME``
    record, read as ``out.steps`` or ``out["steps"]``, and the kernel's wall time [ms]).
    ``rng_state`` (int64[1]) advances in place. ``peer``: the bandit's state (``new_bandit``),
    which it updates."""
    outcome = new_record(OUTCOME)
    trace = np.zeros((1, 6)) if trace is None else trace
    counts = np.zeros(1, dtype=np.int64)
    ns = np.zeros(1, dtype=np.int64)
    offsets = np.array([0, world.obs_x.shape[0]], dtype=np.int64)
    obstacles = [np.ascontiguousarray(a, dtype=np.float64) for a in (world.obs_x, world.obs_y, world.obs_r)]
    navigate_worlds(0, 1, _ZERO, offsets, *obstacles, scene_of(world), kernel, library.arrays(),
                    _NO_PEER if peer is None else peer, rng_state, trace, outcome, counts, np.zeros(1), ns)
    return outcome[0], int(ns[0]) / 1e6


def world_settings(settings: dict, clutter: float) -> AttrDict:
    """The ``world`` settings at ``clutter``, as ``generate_world`` reads them."""
    w = AttrDict(settings["world"])
    w["clutter"] = float(clutter)
    return w


def world_of_seed(world: dict, ws: int, clutter: float) -> World:
    """The random world (section 3.1) a ``world_seed`` names, under the ``world`` settings, at ``clutter``."""
    return generate_world(world_seed_sequence(int(ws)), world_settings({"world": world}, clutter))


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
                 world_override: World | None = None, suite: list[dict] | None = None):
    """Run one system through one world sequence.

    Returns (rows, library, traces): rows is a list of dicts, one per world (``run_columns``'
    columns, row by row); traces maps world index -> float64[steps + 1, 8], the ``TRACE_COLUMNS``.
    """
    columns, library, traces = run_columns(settings, experiment, sequence_label, segments, replication,
                                           system_label, library, trace_worlds, world_override, suite)
    names = list(columns)
    values = [columns[k].tolist() if isinstance(columns[k], np.ndarray) else list(columns[k]) for k in names]
    return [dict(zip(names, row)) for row in zip(*values)], library, traces


def sequence_worlds(settings: dict, experiment: str, sequence_label: str, segments: list, replication: int,
                    world_override: World | None = None, suite: list[dict] | None = None):
    """(the sequence's worlds as ``packed.Packed``, the suite's file index of each world or None)."""
    n_worlds = int(sum(int(s["worlds"]) for s in segments))
    if suite:  # a world suite (sins_cli/model/suites.py): its files in order, SINS's library kept across them
        files = suite_order(len(suite), n_worlds, settings["world"].get("suite_order", "name"), settings["seed"],
                            experiment, sequence_label, replication)
        seeds = sequence_world_seeds(settings["seed"], experiment, sequence_label, replication, n_worlds)
        return pack_worlds(suite_worlds(suite), files, seeds), files
    if world_override is not None:
        seeds = sequence_world_seeds(settings["seed"], experiment, sequence_label, replication, n_worlds)
        return pack_worlds([world_override], np.zeros(n_worlds, dtype=np.int64), seeds), None
    return random_worlds(settings, experiment, sequence_label, segments, replication), None


def _history_room(meta: np.ndarray) -> np.ndarray:
    """A library's ``meta`` with room for the environment history's (head, length) after its case count."""
    if meta.shape[0] >= 3:
        return meta
    return np.concatenate([meta, np.zeros(3 - meta.shape[0], dtype=np.int64)])


def _forgotten(start: dict, library: Library, keep_history: bool) -> Library:
    """A world's library under sins.library_across_worlds=false: a copy of the sequence's first one; with
    ``keep_history`` the environment history (its buffer and its head and length) goes on from ``library``."""
    fresh = library_of_arrays(start, copy=True)
    if keep_history:
        fresh.meta = _history_room(fresh.meta)
        fresh.meta[1:3] = library.meta[1:3]
        fresh.hist[...] = library.hist
    return fresh


def run_columns(settings: dict, experiment: str, sequence_label: str, segments: list, replication: int,
                system_label: str, library: Library | None = None, trace_worlds=(),
                world_override: World | None = None, suite: list[dict] | None = None, timer=None):
    """``run_sequence``'s results as columns: (dict name -> array (or list of str), one entry per
    world, library, traces). All the worlds run in a few kernel calls (``kernels.batch``). ``timer``: what
    times the worlds, the kernel calls and the shortest paths, with ``phase(name)`` (a context) and
    ``part(name, seconds)`` (``sins_cli.run.phases``); none, nothing is timed."""
    timer = _Untimed if timer is None else timer
    kernel = build_kernel(settings)
    sins = sins_settings(settings)
    if library is None:
        library = new_library(int(sins["max_cases"]), int(sins["max_size"]))
    # sins.library_across_worlds=false: every world starts from the sequence's first library (empty, or
    # sins.initial_cases), adaptation within a world kept; sins.history_across_worlds: the library's meta
    # carries the environment history's (head, length) from world to world (kernels.control.navigate)
    case_library = kind_of(settings["system"]["kind"]).case_library
    forget = case_library and not bool(sins["library_across_worlds"])
    keep_history = case_library and bool(sins["history_across_worlds"])
    if keep_history:
        library.meta = _history_room(library.meta)
    start = {k: v.copy() for k, v in library_arrays(library).items()} if forget else None
    # the bandit's posteriors live across the sequence's worlds, as SINS's library does
    state = kind_of(settings["system"]["kind"]).state
    peer = state(settings) if state is not None else None
    with timer.phase("worlds"):
        packed, files = sequence_worlds(settings, experiment, sequence_label, segments, replication,
                                        world_override, suite)
    n = packed.which.shape[0]
    states = np.empty(n, dtype=np.int64)
    system_states(packed.world_seeds, label_key(system_label), states)
    outcomes = np.zeros(n, dtype=OUTCOME)
    n_cases = np.zeros(n, dtype=np.int64)
    mean_length = np.zeros(n)
    time_ns = np.zeros(n, dtype=np.int64)
    arrays = library.arrays()
    peer = _NO_PEER if peer is None else peer
    traces = {}
    first = 0
    with timer.phase("kernel_batch"):  # the kernel calls; the worlds' own time (time_ms) is phase kernel
        for stop in sorted(i for i in set(int(i) for i in trace_worlds) if 0 <= i < n) + [n]:
            common = (packed.which, packed.offsets, packed.obs_x, packed.obs_y, packed.obs_r, packed.scenes)
            if forget:  # one world per call, each from the first library
                for i in range(first, stop):
                    library = _forgotten(start, library, keep_history)
                    navigate_worlds(i, i + 1, *common, kernel, library.arrays(), peer, states, _NO_TRACE, outcomes,
                                    n_cases, mean_length, time_ns)
                if stop < n:
                    library = _forgotten(start, library, keep_history)
                arrays = library.arrays()
            elif first < stop:
                navigate_worlds(first, stop, *common, kernel, arrays, peer, states, _NO_TRACE, outcomes, n_cases,
                                mean_length, time_ns)
            if stop < n:  # a traced world runs alone, with its buffer
                buf = np.zeros((int(settings["max_steps"]) + 1, len(TRACE_COLUMNS)))
                navigate_worlds(stop, stop + 1, *common, build_kernel(settings, trace=True), arrays, peer, states,
                                buf, outcomes, n_cases, mean_length, time_ns)
                traces[stop] = buf[: int(outcomes[stop]["steps"]) + 1].copy()
            first = stop + 1
        timer.part("kernel", float(time_ns.sum()) / 1e9)
    w = packed.which
    distance = outcomes["distance"].copy()
    optimal = packed.optimal[w]
    # the true shortest collision-free distance (sins_cli/kernels/shortest.py), outside the timed calls
    with_shortest = bool(settings["world"].get("shortest_path", False))
    with timer.phase("shortest"):
        shortest = packed.shortest_distances()[w] if with_shortest else np.full(n, np.nan)
    columns = {
        "clutter": packed.clutter[w],
        "achieved_clutter": packed.achieved[w],
        "n_obstacles": packed.n_obstacles[w],
        "world_index": np.arange(n, dtype=np.int64),
        "world_seed": packed.world_seeds.copy(),
        "solved": outcomes["solved"].copy(),
        "steps": outcomes["steps"].copy(),
        "distance": distance,
        "optimal_distance": optimal,
        "actual_optimal_ratio": distance / optimal,
        "shortest_distance": shortest,
        "actual_shortest_ratio": finite_ratio(distance, shortest),
        "virtual_collisions": outcomes["collisions"].copy(),
        "time_ms": time_ns / 1e6,
        **{name: outcomes[name].copy() for name in ("retrievals", "created", "reinforced", "explored", "extended")},
        "n_cases": n_cases,
        "mean_case_length": mean_length,
    }
    if suite:
        columns["world_file"] = [suite[k]["name"] for k in files]
        columns["world_sha256"] = [suite[k]["sha256"] for k in files]
    if suite or world_override is not None:  # a benchmark's reference path length, NaN if it has none
        columns["reference_length"] = packed.reference[w]
        # BARN's optimal time: the reference path at full speed [steps]
        columns["optimal_time"] = packed.reference[w] / float(settings["robot"]["max_step"])
    return columns, library, traces
