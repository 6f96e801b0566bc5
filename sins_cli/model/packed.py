"""A sequence's worlds packed into flat arrays, generated in one jitted call and kept per process.

``run_sequence`` runs a sequence's worlds in one kernel call (``kernels.batch``); it needs
them as ``Packed``: obstacles concatenated (world k's at ``offsets[k]:offsets[k + 1]``), one
``SCENE`` record per world, and ``which[i]``, the packed world that world index i runs
(random worlds: i itself; a world file: always 0; a suite: its file in the suite's order).

Random worlds come from ``kernels.seeds`` and ``kernels.worldgen``, which draw the same
numbers as ``seeding.world_seed`` and ``world.generate_world`` (a test checks them world for
world). A sequence's worlds depend only on the world settings, the root seed, its stream,
sequence, replication and segments, never on the system, so the systems of one replication
share them: the last few sequences (and their shortest paths) are kept in this process
(``_CACHE``, at most ``CACHE_WORLDS`` worlds), read-only.
"""

from __future__ import annotations

import json
import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from sins_cli.kernels.batch import shortest_worlds
from sins_cli.kernels.records import SCENE
from sins_cli.kernels.seeds import sequence_seeds
from sins_cli.kernels.worldgen import FULL, NO_START_GOAL, generate_worlds, optimal_distances
from sins_cli.model.seeding import label_key, world_seed
from sins_cli.model.world import World, clutter_of, covered_fraction, generate_world, obstacle_bound

# the world settings generate_world reads (besides the clutter of each segment)
GENERATION_KEYS = ("width", "height", "start_goal_distance", "border", "clutter_definition", "start_goal_clearance",
                   "radius_min", "radius_max", "max_attempts", "allow_overlap")
CACHE_WORLDS = 40_000
_CACHE: OrderedDict = OrderedDict()


@dataclass
class Packed:
    offsets: np.ndarray        # int64[k + 1]
    obs_x: np.ndarray          # float64[offsets[-1]] [u]
    obs_y: np.ndarray
    obs_r: np.ndarray
    scenes: np.ndarray         # SCENE[k]
    clutter: np.ndarray        # float64[k]
    achieved: np.ndarray       # float64[k]
    optimal: np.ndarray        # float64[k]: World.optimal_distance
    reference: np.ndarray      # float64[k]: World.reference_length
    which: np.ndarray          # int64[n]: the packed world of each world index
    world_seeds: np.ndarray    # int64[n]
    shortest: np.ndarray | None = None  # float64[k], once computed

    @property
    def n_obstacles(self) -> np.ndarray:
        return np.diff(self.offsets)

    def shortest_distances(self) -> np.ndarray:
        """Each packed world's shortest collision-free start-goal distance [u] (computed once)."""
        if self.shortest is None:
            out = np.empty(self.scenes.shape[0])
            starts = np.ascontiguousarray(self.scenes["start"])
            goals = np.ascontiguousarray(self.scenes["goal"])
            if np.all(self.scenes["width"] == self.scenes["width"][0]) and \
                    np.all(self.scenes["height"] == self.scenes["height"][0]):
                shortest_worlds(self.offsets, self.obs_x, self.obs_y, self.obs_r, starts, goals,
                                float(self.scenes["width"][0]), float(self.scenes["height"][0]), out)
            else:
                for k in range(out.shape[0]):
                    shortest_worlds(self.offsets[k:k + 2] - self.offsets[k], self.obs_x[self.offsets[k]:],
                                    self.obs_y[self.offsets[k]:], self.obs_r[self.offsets[k]:], starts[k:k + 1],
                                    goals[k:k + 1], float(self.scenes["width"][k]), float(self.scenes["height"][k]),
                                    out[k:k + 1])
            self.shortest = out
        return self.shortest


def _scenes(width, height, starts: np.ndarray, goals: np.ndarray) -> np.ndarray:
    scenes = np.zeros(starts.shape[0], dtype=SCENE)
    scenes["width"] = width
    scenes["height"] = height
    scenes["start"] = starts
    scenes["goal"] = goals
    return scenes


def pack_worlds(worlds: list[World], which: np.ndarray, world_seeds: np.ndarray) -> Packed:
    """Given worlds (a world file, a suite's files, or any list) as ``Packed``."""
    counts = np.array([w.obs_x.shape[0] for w in worlds], dtype=np.int64)
    offsets = np.zeros(len(worlds) + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    cat = (lambda name: np.concatenate([getattr(w, name) for w in worlds]).astype(np.float64)
           if worlds else np.zeros(0))
    starts = np.array([w.start for w in worlds], dtype=np.float64).reshape(-1, 2)
    goals = np.array([w.goal for w in worlds], dtype=np.float64).reshape(-1, 2)
    scenes = np.zeros(len(worlds), dtype=SCENE)
    scenes["width"] = [w.width for w in worlds]
    scenes["height"] = [w.height for w in worlds]
    scenes["start"] = starts
    scenes["goal"] = goals
    return Packed(offsets, cat("obs_x"), cat("obs_y"), cat("obs_r"), scenes,
                  np.array([float(w.clutter) for w in worlds]), np.array([float(w.achieved_clutter) for w in worlds]),
                  np.array([w.optimal_distance for w in worlds]), np.array([float(w.reference_length) for w in worlds]),
                  np.asarray(which, dtype=np.int64), np.asarray(world_seeds, dtype=np.int64))


def sequence_world_seeds(root: int, stream: str, sequence: str, replication: int, n: int) -> np.ndarray:
    """``seeding.world_seed`` of world indices 0 .. n - 1."""
    if 0 <= int(root) < 2 ** 63:
        seeds = np.zeros(n, dtype=np.int64)
        sequence_seeds(int(root), label_key(stream), label_key(sequence), int(replication), n, seeds,
                       np.zeros((n, 4), dtype=np.uint64))
        return seeds
    return np.array([world_seed(root, stream, sequence, replication, i) for i in range(n)], dtype=np.int64)


def _generated(wcfg: dict, root: int, stream: str, sequence: str, replication: int, segments: list) -> Packed:
    n = int(sum(int(s["worlds"]) for s in segments))
    seeds = np.zeros(n, dtype=np.int64)
    states = np.zeros((n, 4), dtype=np.uint64)
    sequence_seeds(int(root), label_key(stream), label_key(sequence), int(replication), n, seeds, states)
    width, height = float(wcfg["width"]), float(wcfg["height"])
    starts = np.zeros((n, 2))
    goals = np.zeros((n, 2))
    areas = np.zeros(n)
    status = np.zeros(n, dtype=np.int64)
    clutters = np.zeros(n)
    parts = []
    first = 0
    for seg in segments:
        count = int(seg["worlds"])
        clutter = float(seg["clutter"])
        sl = slice(first, first + count)
        target = covered_fraction(clutter, wcfg["clutter_definition"]) * width * height
        capacity = obstacle_bound(width, height, clutter, wcfg["clutter_definition"], float(wcfg["radius_min"])) + 1
        parts.append(generate_worlds(states[sl], width, height, float(wcfg["start_goal_distance"]),
                                     float(wcfg["border"]), target, float(wcfg["start_goal_clearance"]),
                                     float(wcfg["radius_min"]), float(wcfg["radius_max"]), int(wcfg["max_attempts"]),
                                     bool(wcfg["allow_overlap"]), max(capacity, 1), starts[sl], goals[sl], areas[sl],
                                     status[sl]))
        clutters[sl] = clutter
        first += count
    if np.any(status == NO_START_GOAL):  # generate_world's own error
        raise ValueError(f"start_goal_distance {float(wcfg['start_goal_distance'])} does not fit in a {width} x "
                         f"{height} world")
    if np.any(status == FULL):  # cannot happen within obstacle_bound; generate_world decides
        raise OverflowError("more obstacles than obstacle_bound")
    offsets = np.zeros(n + 1, dtype=np.int64)
    at = 0
    first = 0
    for off, *_ in parts:
        k = off.shape[0] - 1
        offsets[first + 1: first + k + 1] = off[1:] + at
        at += off[-1]
        first += k
    cat = (lambda j: np.concatenate([p[j] for p in parts]) if parts else np.zeros(0))
    achieved = np.array([clutter_of(a / (width * height), wcfg["clutter_definition"]) for a in areas.tolist()])
    return Packed(offsets, cat(1), cat(2), cat(3), _scenes(width, height, starts, goals), clutters, achieved,
                  optimal_distances(starts, goals), np.full(n, np.nan), np.arange(n, dtype=np.int64), seeds)


def _generated_slowly(wcfg: dict, root: int, stream: str, sequence: str, replication: int, segments: list) -> Packed:
    """The same worlds through ``world.generate_world`` (a root seed beyond int64, or a full world)."""
    from sins_cli.model.simulate import iter_worlds

    settings = {"world": wcfg, "seed": root}
    items = list(iter_worlds(settings, stream, sequence, segments, replication))
    return pack_worlds([w for _, _, w in items], np.arange(len(items)), np.array([ws for _, ws, _ in items]))


def random_worlds(settings: dict, stream: str, sequence: str, segments: list, replication: int) -> Packed:
    """The random worlds of a sequence (``simulate.iter_worlds``), packed; the last few kept."""
    wcfg = {k: settings["world"][k] for k in GENERATION_KEYS}
    root = int(settings["seed"])
    key = json.dumps([wcfg, root, stream, sequence, int(replication),
                      [[float(s["clutter"]), int(s["worlds"])] for s in segments]], sort_keys=True, default=str)
    hit = _CACHE.get(key)
    if hit is not None:
        _CACHE.move_to_end(key)
        return hit
    try:
        if not 0 <= root < 2 ** 63:
            raise OverflowError("root seed beyond int64")
        packed = _generated(wcfg, root, stream, sequence, replication, segments)
    except OverflowError:
        packed = _generated_slowly(wcfg, root, stream, sequence, replication, segments)
    _CACHE[key] = packed
    while sum(p.which.shape[0] for p in _CACHE.values()) > CACHE_WORLDS and len(_CACHE) > 1:
        _CACHE.popitem(last=False)
    return packed


def clear_cache() -> None:
    _CACHE.clear()


def finite_ratio(distance: np.ndarray, shortest: np.ndarray) -> np.ndarray:
    """distance / shortest where 0 < shortest < inf, else NaN (``actual_shortest_ratio``)."""
    ok = (shortest > 0.0) & (shortest < math.inf)
    out = np.full(distance.shape[0], np.nan)
    np.divide(distance, shortest, out=out, where=ok)
    return out



def warm_up_worlds(wcfg: dict) -> None:
    """Compile (or load) the kernels of a sequence's seeds and worlds through the calls
    ``random_worlds`` and ``simulate.run_columns`` make (the same argument types, so each kernel
    compiles once), on one world of the world settings ``wcfg``."""
    from sins_cli.kernels.seeds import system_states

    packed = _generated(wcfg, 1, "warm", "up", 0, [{"clutter": 0.1, "worlds": 1}])
    system_states(packed.world_seeds, label_key("warm"), np.empty(1, dtype=np.int64))


def warm_up_shortest(world: World) -> None:
    """Compile (or load) the shortest path's kernels through ``Packed.shortest_distances``."""
    pack_worlds([world], np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64)).shortest_distances()
