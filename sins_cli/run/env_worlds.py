"""Which world an environment's episode plays (``sins_cli.run.env``, section 3.1's worlds).

``WorldSource`` gives the worlds by world index with the robot's random stream in each, as
the pipeline draws them; ``world_option`` and ``sub_seeds`` read a reset's world option and
seeds (D110): a world index chosen, or one drawn from the environment's ``np_random``.
"""

from __future__ import annotations

import numbers
from pathlib import Path

import numpy as np

from sins_cli.kernels import stepping as K
from sins_cli.kernels.records import SCENE
from sins_cli.kernels.seeds import system_states
from sins_cli.kernels.worldgen import FULL, NO_START_GOAL, generate_worlds
from sins_cli.model.packed import pack_worlds
from sins_cli.model.seeding import label_key
from sins_cli.model.simulate import build_kernel
from sins_cli.model.suites import load_suite, suite_worlds
from sins_cli.model.world import World, covered_fraction, load_world, obstacle_bound

WORLD_DRAWS = 2 ** 31  # a drawn world index is uniform in [0, WORLD_DRAWS)


def env_settings(settings: dict | None = None, overrides: list[str] | None = None) -> dict:
    """The settings dict an environment runs (``settings``, else composed from ``overrides``)."""
    if settings is not None:
        return settings
    from sins_cli.config import compose_config, settings_of

    return settings_of(compose_config(list(overrides or [])))


def step_kernel(settings: dict) -> np.ndarray:
    """The ``SETTINGS`` record of the stepping kernel: ``build_kernel``'s, with the control
    interval ``sins.control_interval`` whatever the system."""
    kernel = build_kernel(settings)
    kernel[0].control_interval = int(settings["sins"]["control_interval"])
    return kernel


class WorldSource:
    """The worlds of an environment's episodes by world index (see the module's docstring);
    ``take(indices)`` packs them with each one's random stream for ``system_label``."""

    def __init__(self, settings: dict, stream: str = "env", sequence: str = "main", replication: int = 0,
                 clutter: float | None = None, worlds=None, system_label: str | None = None):
        self.settings = settings
        self.keys = (label_key(stream), label_key(sequence), int(replication))
        self.system_key = label_key(system_label or settings["system"]["name"])
        self.clutter = float(settings["world"]["clutter"] if clutter is None else clutter)
        if worlds is None:  # the settings' own world file or suite, if they name one
            worlds = settings["world"].get("file") or settings["world"].get("suite")
        if isinstance(worlds, (str, Path)):
            spec = str(worlds)
            worlds = [load_world(spec)] if Path(spec).is_file() and spec.lower().endswith(".json") else \
                suite_worlds(load_suite(spec))
        elif isinstance(worlds, World):
            worlds = [worlds]
        self.worlds = None if worlds is None else list(worlds)
        if self.worlds == []:
            raise ValueError("an environment needs at least one world")
        w = settings["world"]
        if self.worlds is None:
            self.capacity = obstacle_bound(float(w["width"]), float(w["height"]), self.clutter,
                                           w["clutter_definition"], float(w["radius_min"])) + 1
        else:
            self.packed = pack_worlds(self.worlds, np.arange(len(self.worlds)), np.zeros(len(self.worlds)))
            self.capacity = max(1, int(self.packed.n_obstacles.max()))

    def take(self, indices: np.ndarray):
        """(offsets int64[m + 1], obs_x, obs_y, obs_r, SCENE[m], random stream states int64[m]) of
        world indices ``indices``: world j's obstacles at offsets[j]:offsets[j + 1]."""
        indices = np.ascontiguousarray(indices, dtype=np.int64)
        m = indices.shape[0]
        seeds = np.zeros(m, dtype=np.int64)
        pcg = np.zeros((m, 4), dtype=np.uint64)
        K.indexed_seeds(int(self.settings["seed"]), *self.keys, indices, seeds, pcg)
        rng = np.empty(m, dtype=np.int64)
        system_states(seeds, np.int64(self.system_key), rng)
        if self.worlds is not None:
            p = self.packed
            k = indices % len(self.worlds)
            counts = p.n_obstacles[k]
            offsets = np.zeros(m + 1, dtype=np.int64)
            np.cumsum(counts, out=offsets[1:])
            at = np.concatenate([np.arange(p.offsets[j], p.offsets[j + 1]) for j in k]).astype(np.int64) \
                if offsets[-1] else np.zeros(0, dtype=np.int64)
            return offsets, p.obs_x[at], p.obs_y[at], p.obs_r[at], p.scenes[k], rng
        w = self.settings["world"]
        width, height = float(w["width"]), float(w["height"])
        target = covered_fraction(self.clutter, w["clutter_definition"]) * width * height
        starts, goals = np.zeros((m, 2)), np.zeros((m, 2))
        areas, status = np.zeros(m), np.zeros(m, dtype=np.int64)
        offsets, ox, oy, orr = generate_worlds(pcg, width, height, float(w["start_goal_distance"]), float(w["border"]),
                                               target, float(w["start_goal_clearance"]), float(w["radius_min"]),
                                               float(w["radius_max"]), int(w["max_attempts"]),
                                               bool(w["allow_overlap"]), self.capacity, starts, goals, areas, status)
        if np.any(status == NO_START_GOAL) or np.any(status == FULL):
            raise ValueError(f"world.start_goal_distance {w['start_goal_distance']} does not fit the world")
        scenes = np.zeros(m, dtype=SCENE)
        scenes["width"], scenes["height"], scenes["start"], scenes["goal"] = width, height, starts, goals
        return offsets, ox, oy, orr, scenes, rng


def _is_index(value) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool) and value >= 0


def world_option(options, n: int = 1) -> np.ndarray | None:
    """The world indices int64[n] a reset's ``options`` choose (``{"world": k}``: k, k + 1, ...;
    for n > 1 also a list of n indices), or None when they choose none."""
    if options is None:
        return None
    if not isinstance(options, dict) or set(options) - {"world"}:
        raise ValueError(f"reset options are {{'world': a world index}}, not {options!r}")
    if "world" not in options:
        return None
    k = options["world"]
    if _is_index(k):
        return int(k) + np.arange(n, dtype=np.int64)
    if n > 1 and isinstance(k, (list, tuple, np.ndarray)) and len(k) == n and all(_is_index(v) for v in k):
        return np.array([int(v) for v in k], dtype=np.int64)
    wanted = "a world index (an int >= 0)" + (f" or a list of {n}" if n > 1 else "")
    raise ValueError(f"options['world'] is {wanted}, not {k!r}")


def sub_seeds(seed, n: int) -> list:
    """The seed of each of n sub-environments (Gymnasium's rule: s gives s, s + 1, ...; a list
    gives one each, None leaves their generators as they are)."""
    if seed is None:
        return [None] * n
    if isinstance(seed, numbers.Integral) and not isinstance(seed, bool):
        return [int(seed) + i for i in range(n)]
    if isinstance(seed, (list, tuple, np.ndarray)):
        if len(seed) != n:
            raise ValueError(f"reset(seed=[...]) takes one seed per sub-environment, a list of {n}, "
                             f"not a list of {len(seed)}")
        return [None if s is None else int(s) for s in seed]
    raise ValueError(f"a seed is an int, None or a list of {n}, not {seed!r}")
