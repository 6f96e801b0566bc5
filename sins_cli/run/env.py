"""Gymnasium environments over the control loop's kernels: one step is one control interval.

An agent takes the place of SINS's end-of-interval block: it sees what SINS perceives and
sets the four schema parameters for the next interval, and the robot moves through the same
kernels as every system (``sins_cli.kernels.stepping``, the same per-step code as
``control.navigate``; a constant action equal to a static system's parameters gives that
system's results, bit for bit).

- Observation: Box float64[8]: the four inputs of section 2.4.1 (Obstacle-Density,
  Absolute-Motion, Relative-Motion, Motion-Towards-Goal, each in [0, 1]) as ``perceive``
  computes them over the interval just ended, then the four parameters in use (each within
  its ``params.*`` range). After ``reset`` the inputs are those of one step standing still
  at the start (the density sensed there, 0, 0, 0.5) and the parameters the settings'
  starting ones (a static system's own, SINS's ``sins.initial_system``'s), kept in range.
- Action: Box float64[4], the parameters (Obstacle-Gain, Goal-Gain, Noise-Gain,
  Noise-Persistence) within ``params.*``; values outside (infinities too) are clamped, each
  clamped value counted in ``info["clamped"]`` (this step) and ``info["clamps"]`` (the
  episode); NaN is refused (ValueError).
- Reward: SINS's good-outcome signal of the interval (``learning.is_good_outcome``: no
  virtual collision and a net speed of at least ``sins.good_motion`` x max step), 1.0 or
  0.0, plus ``goal_bonus`` (default 0) on the step that reaches the goal.
- ``terminated``: the goal reached; ``truncated``: ``max_steps`` steps taken without it.
  ``info``: steps, collisions, distance, solved, world_index, clamped, clamps.
- Episodes: episode k plays world index k: ``reset(seed=s)`` plays world s, a ``reset()``
  without a seed the world after the last one (world 0 first). A world index names the
  random world of (``seed``, ``stream``, ``sequence``, ``replication``) at ``clutter``, the
  world ``simulate.world_at`` gives (``stream="single"`` gives the worlds of
  ``sins run experiment=single``), or, given ``worlds`` (a world file, a suite or World
  objects; by default the settings' ``world.file`` or ``world.suite``, if any), world k modulo
  their number, in name order. The robot's random stream in a world is the
  pipeline's for that world index and ``system_label`` (``seeds.system_states``), so a
  seed gives the same episode every time. Gymnasium's ``np_random`` plays no part.

``NavigationVectorEnv`` runs many such robots in one kernel call per step, with
Gymnasium's next-step autoreset; ``run_policy_columns`` runs a policy through a sequence
as ``simulate.run_columns`` runs a system.
"""

from __future__ import annotations

import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from sins_cli.kernels import stepping as K
from sins_cli.kernels.records import SCENE
from sins_cli.kernels.seeds import system_states
from sins_cli.kernels.worldgen import FULL, NO_START_GOAL, generate_worlds
from sins_cli.model.packed import finite_ratio, pack_worlds
from sins_cli.model.seeding import label_key
from sins_cli.model.simulate import build_kernel, param_ranges
from sins_cli.model.suites import load_suite, suite_worlds
from sins_cli.model.world import World, covered_fraction, load_world, obstacle_bound

VEC, NOISE, COUNTS, TOTALS, SUMS, HIST, HIST_META, RNG = range(len(K.STATE))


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


def clamp(action, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(the action clamped into [lo, hi], float64; how many values were clamped, per row)."""
    a = np.asarray(action, dtype=np.float64)
    params = np.minimum(np.maximum(a, lo), hi)
    if np.isnan(params.sum()):  # the bounds are finite: NaN only from the action
        raise ValueError(f"the action {a.tolist()} has a value that is not a number")
    return params, (params != a).sum(axis=-1)


class _Spaces:
    """What both environments share: settings, kernel record, bounds, spaces, world source."""

    def _setup(self, settings, overrides, stream, sequence, replication, clutter, worlds, system_label,
               goal_bonus) -> None:
        self.settings = env_settings(settings, overrides)
        self.kernel = step_kernel(self.settings)
        lo, hi = param_ranges(self.settings)
        self.lo, self.hi = lo, hi
        self.bounds = np.array([lo, hi])
        self.initial = np.clip(self.kernel[0].initial_params, lo, hi)
        self.max_steps = int(self.kernel[0].max_steps)
        self.goal_bonus = float(goal_bonus)
        self.source = WorldSource(self.settings, stream, sequence, replication, clutter, worlds, system_label)
        self.obs_space = spaces.Box(np.concatenate([np.zeros(4), lo]), np.concatenate([np.ones(4), hi]),
                                    dtype=np.float64)
        self.act_space = spaces.Box(lo.copy(), hi.copy(), dtype=np.float64)


class NavigationEnv(_Spaces, gym.Env):
    """One robot, one world per episode, one control interval per step (module docstring).

    ``settings``: a settings dict (``settings_of(compose_config([...]))``), else composed from
    ``overrides``; ``stream``, ``sequence``, ``replication``, ``clutter`` (default
    ``world.clutter``) name the random worlds; ``worlds`` replaces them by a world file, a
    suite (a directory, glob or list) or World objects; ``system_label`` names the robot's
    random stream (default the settings' system); ``goal_bonus`` is added to the reward of
    the step that reaches the goal."""

    metadata = {"render_modes": []}

    def __init__(self, settings: dict | None = None, *, overrides: list[str] | None = None, stream: str = "env",
                 sequence: str = "main", replication: int = 0, clutter: float | None = None, worlds=None,
                 system_label: str | None = None, goal_bonus: float = 0.0):
        self._setup(settings, overrides, stream, sequence, replication, clutter, worlds, system_label, goal_bonus)
        self.observation_space = self.obs_space
        self.action_space = self.act_space
        self.state = K.new_state(1)
        self.next_index = 0
        self.world_index = -1
        self.clamps = 0

    def _observation(self) -> np.ndarray:
        return np.concatenate([self.state[HIST][0, 0, :4], self.params])

    def _info(self, clamped: int = 0) -> dict:
        counts = self.state[COUNTS][0]
        return {"steps": int(counts[0]), "collisions": int(counts[1]), "distance": float(self.state[TOTALS][0, 0]),
                "solved": bool(counts[2]), "world_index": self.world_index, "clamped": int(clamped),
                "clamps": self.clamps}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start the episode of world ``seed`` (or the next world index); returns (observation, info)."""
        super().reset(seed=seed)
        self.world_index = self.next_index if seed is None else int(seed)
        self.next_index = self.world_index + 1
        offsets, ox, oy, orr, scenes, rng = self.source.take(np.array([self.world_index]))
        self.obstacles = (ox, oy, orr)
        self.scene = scenes
        self.state[RNG][0] = rng[0]
        self.params = self.initial.copy()
        self.clamps = 0
        K.reset_robot(self.obstacles, self.scene, self.kernel, self.params, self.bounds, self.state, 0)
        return self._observation(), self._info()

    def step(self, action):
        """Run one control interval with the parameters ``action``."""
        action = np.ascontiguousarray(action, dtype=np.float64)
        if action.shape != self.params.shape:
            raise ValueError(f"an action is {self.params.shape[0]} parameters, not an array of shape {action.shape}")
        clamped = K.clamp_params(action, self.bounds, self.params)
        if clamped < 0:
            clamp(action, self.lo, self.hi)  # its error
        self.clamps += clamped
        moved = K.run_interval(self.obstacles, self.scene, self.kernel, self.params, self.bounds, self.state, 0)
        counts = self.state[COUNTS][0]
        solved = bool(counts[2])
        # a step after the episode's end takes no step: reward 0, no second bonus
        reward = float(self.state[SUMS][0, 6]) + (self.goal_bonus if solved and moved else 0.0)
        truncated = not solved and int(counts[0]) >= self.max_steps
        return self._observation(), reward, solved, truncated, self._info(clamped)


class NavigationVectorEnv(_Spaces, VectorEnv):
    """``num_envs`` robots stepped by one kernel call (``stepping.run_intervals``) per step;
    the other arguments as ``NavigationEnv``'s.

    Sub-environment i plays world indices s + i, s + i + num_envs, s + i + 2 num_envs, ...
    after ``reset(seed=s)`` (a list of seeds gives each its first world; a ``reset()`` without
    a seed goes on with each one's next world, 0 .. num_envs - 1 first), each episode the same
    as ``NavigationEnv``'s ``reset(seed=index)``. Autoreset is
    Gymnasium's default, next-step (``metadata["autoreset_mode"]``): the step after an
    episode ends resets that sub-environment, ignores its action and returns its new first
    observation with reward 0 and neither terminated nor truncated."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, settings: dict | None = None, *, overrides: list[str] | None = None,
                 stream: str = "env", sequence: str = "main", replication: int = 0, clutter: float | None = None,
                 worlds=None, system_label: str | None = None, goal_bonus: float = 0.0):
        self._setup(settings, overrides, stream, sequence, replication, clutter, worlds, system_label, goal_bonus)
        n = self.num_envs = int(num_envs)
        self.single_observation_space = self.obs_space
        self.single_action_space = self.act_space
        self.observation_space = batch_space(self.obs_space, n)
        self.action_space = batch_space(self.act_space, n)
        self.state = K.new_state(n)
        cap = self.source.capacity
        self.obs = np.zeros((3, n * cap))
        self.spans = np.zeros((n, 2), dtype=np.int64)
        self.spans[:, 0] = self.spans[:, 1] = np.arange(n) * cap
        self.scenes = np.zeros(n, dtype=SCENE)
        self.params = np.tile(self.initial, (n, 1))
        self.world_index = np.arange(n, dtype=np.int64) - n
        self.clamps = np.zeros(n, dtype=np.int64)
        self.autoreset = np.zeros(n, dtype=bool)

    def _load(self, chosen: np.ndarray) -> None:
        """Start the episodes of the sub-environments ``chosen`` on their ``world_index``."""
        where = np.flatnonzero(chosen)
        offsets, ox, oy, orr, scenes, rng = self.source.take(self.world_index[where])
        cap = self.source.capacity
        for j, i in enumerate(where.tolist()):
            a, b = int(offsets[j]), int(offsets[j + 1])
            self.obs[:, i * cap: i * cap + b - a] = (ox[a:b], oy[a:b], orr[a:b])
            self.spans[i, 1] = i * cap + b - a
        self.scenes[where] = scenes
        self.state[RNG][where] = rng
        self.params[where] = self.initial
        self.clamps[where] = 0
        K.reset_robots(self.spans, self.obs[0], self.obs[1], self.obs[2], self.scenes, self.kernel, self.params,
                       self.bounds, self.state, chosen)

    def _observations(self) -> np.ndarray:
        return np.concatenate([self.state[HIST][:, 0, :4], self.params], axis=1)

    def _infos(self, clamped: np.ndarray) -> dict:
        counts = self.state[COUNTS]
        values = {"steps": counts[:, 0].copy(), "collisions": counts[:, 1].copy(),
                  "distance": self.state[TOTALS][:, 0].copy(), "solved": counts[:, 2] != 0,
                  "world_index": self.world_index.copy(), "clamped": clamped, "clamps": self.clamps.copy()}
        every = np.ones(self.num_envs, dtype=bool)
        return {**values, **{f"_{k}": every for k in values}}

    def reset(self, *, seed=None, options: dict | None = None):
        """Start every sub-environment's episode (see the class docstring)."""
        n = self.num_envs
        if isinstance(seed, (list, tuple, np.ndarray)):
            first = np.asarray(seed, dtype=np.int64)
            super().reset(seed=int(first[0]))
        else:
            first = self.world_index + n if seed is None else np.arange(n, dtype=np.int64) + int(seed)
            super().reset(seed=seed)
        self.world_index = first.copy()
        self.autoreset[:] = False
        self._load(np.ones(n, dtype=bool))
        return self._observations(), self._infos(np.zeros(n, dtype=np.int64))

    def step(self, actions):
        """One control interval of every sub-environment not being autoreset, in one kernel call."""
        params, clamped = clamp(actions, self.lo, self.hi)
        resetting = self.autoreset.copy()
        active = ~resetting
        clamped = np.where(active, clamped, 0)
        if resetting.any():
            self.world_index[resetting] += self.num_envs
            self._load(resetting)
        self.params[active] = params[active]
        self.clamps += clamped
        K.run_intervals(self.spans, self.obs[0], self.obs[1], self.obs[2], self.scenes, self.kernel, self.params,
                        self.bounds, self.state, active)
        counts = self.state[COUNTS]
        solved = active & (counts[:, 2] != 0)
        truncated = active & ~solved & (counts[:, 0] >= self.max_steps)
        rewards = np.where(active, self.state[SUMS][:, 6], 0.0) + np.where(solved, self.goal_bonus, 0.0)
        self.autoreset = solved | truncated
        return self._observations(), rewards, solved, truncated, self._infos(clamped)


def run_policy_columns(settings: dict, experiment: str, sequence_label: str, segments: list, replication: int,
                       system_label: str, policy, world_override: World | None = None,
                       suite: list[dict] | None = None) -> dict:
    """``simulate.run_columns``'s columns for ``policy`` (observation float64[8] -> action float64[4],
    clamped into range, called at the start of every control interval) in place of a system: the
    same worlds from the same seed stream (``sequence_worlds``), the same random stream per world
    (``system_states`` of ``system_label``), the same column names and dtypes; SINS's counters,
    ``n_cases`` and ``mean_case_length`` are 0, ``time_ms`` is each world's wall time with the policy.
    The loop is the pipeline's own for Python-driven systems (``run.adaptive.run_decided``)."""
    from sins_cli.run.adaptive import run_decided

    columns = run_decided(settings, lambda inputs, params, _outcome: policy(np.concatenate([inputs, params])),
                          str(system_label), step_kernel(settings), experiment, sequence_label, segments,
                          replication, system_label, world_override, suite, decide_first=True)
    columns.pop("clamped")
    return columns


def _columns(settings, packed, files, outcomes, time_ns, suite, world_override) -> dict:
    """``run_columns``' columns of a sequence's outcomes (the library's columns 0: no library)."""
    n = outcomes.shape[0]
    w = packed.which
    distance = outcomes["distance"].copy()
    optimal = packed.optimal[w]
    with_shortest = bool(settings["world"].get("shortest_path", False))
    shortest = packed.shortest_distances()[w] if with_shortest else np.full(n, np.nan)
    columns = {
        "clutter": packed.clutter[w], "achieved_clutter": packed.achieved[w], "n_obstacles": packed.n_obstacles[w],
        "world_index": np.arange(n, dtype=np.int64), "world_seed": packed.world_seeds.copy(),
        "solved": outcomes["solved"].copy(), "steps": outcomes["steps"].copy(), "distance": distance,
        "optimal_distance": optimal, "actual_optimal_ratio": distance / optimal, "shortest_distance": shortest,
        "actual_shortest_ratio": finite_ratio(distance, shortest), "virtual_collisions": outcomes["collisions"].copy(),
        "time_ms": time_ns / 1e6,
        **{name: outcomes[name].copy() for name in ("retrievals", "created", "reinforced", "explored", "extended")},
        "n_cases": np.zeros(n, dtype=np.int64), "mean_case_length": np.zeros(n),
    }
    if suite:
        columns["world_file"] = [suite[k]["name"] for k in files]
        columns["world_sha256"] = [suite[k]["sha256"] for k in files]
    if suite or world_override is not None:
        columns["reference_length"] = packed.reference[w]
        columns["optimal_time"] = packed.reference[w] / float(settings["robot"]["max_step"])
    return columns


def env_rates(quick: bool = False) -> dict:
    """Control intervals per second (one core): ``NavigationEnv`` stepped from Python with a
    constant action (staticH's parameters), and ``NavigationVectorEnv`` of 1024 robots; at
    clutter 0.15, world generation at each reset included, compilation and the first reset not."""
    settings = env_settings(None, ["experiment=single", "system=staticH", "world.shortest_path=false"])
    env = NavigationEnv(settings, clutter=0.15)
    action = env.initial.copy()
    env.reset(seed=0)
    env.step(action)
    n = 3000 if quick else 30000
    t0 = time.perf_counter()
    for _ in range(n):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    single = n / (time.perf_counter() - t0)
    venv = NavigationVectorEnv(1024, settings, clutter=0.15)
    actions = np.tile(action, (venv.num_envs, 1))
    venv.reset(seed=0)
    venv.step(actions)
    steps = 20 if quick else 200
    intervals = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        intervals += int(np.count_nonzero(~venv.autoreset))
        venv.step(actions)
    vector = intervals / (time.perf_counter() - t0)
    return {"env_steps_per_s": single, "vector_env_steps_per_s": vector}
