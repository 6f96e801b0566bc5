"""Gymnasium environments over the control loop's kernels: one step is one control interval.

An agent takes the place of SINS's end-of-interval block: it sees what SINS perceives and
sets the four schema parameters for the next interval, and the robot moves through the same
kernels as every system (``sins_cli.kernels.stepping``, the same per-step code as
``control.navigate``; a constant action equal to a static system's parameters gives that
system's results, bit for bit).

Importing this module registers ``sins/Navigation-v0`` with Gymnasium (``NavigationEnv``,
and ``NavigationVectorEnv`` as its vector entry point for ``gymnasium.make_vec``); the
keyword arguments of ``gymnasium.make`` are ``NavigationEnv``'s (docs/decisions.md, D108).

- Observation: Box float64[8]: the four inputs of section 2.4.1 (Obstacle-Density,
  Absolute-Motion, Relative-Motion, Motion-Towards-Goal, each in [0, 1]) as ``perceive``
  computes them over the interval just ended, then the four parameters in use (each within
  its ``params.*`` range). After ``reset`` the inputs are those of one step standing still
  at the start (the density sensed there, 0, 0, 0.5) and the parameters the settings'
  starting ones (a static system's own, SINS's ``sins.initial_system``'s), kept in range.
- Action: Box float64[4], the parameters (Obstacle-Gain, Goal-Gain, Noise-Gain,
  Noise-Persistence) within ``params.*``; values outside (infinities too) are clamped, each
  clamped value counted in ``info["clamped"]`` (this step) and ``info["clamps"]`` (the
  episode); NaN, or an array of another shape, is refused (ValueError).
- Reward (``reward``, D109): by default the task, ``"task"``: +1 on the step that reaches the
  goal, -0.001 per step taken and -0.01 per virtual collision. ``"good_interval"`` pays SINS's
  good-outcome signal instead (``learning.is_good_outcome``: no virtual collision and a net
  speed of at least ``sins.good_motion`` x max step; 1.0 or 0.0 per interval). A dict of
  weights {"goal", "step", "collision", "good_interval"} (those not named are 0) mixes them:
  reward = goal x reached - step x steps - collision x collisions + good_interval x good.
- ``terminated``: the goal reached; ``truncated``: ``max_steps`` steps taken without it.
  ``info``: steps, collisions, distance, solved, world_index, clamped, clamps.
- Episodes (D110): each plays one world index. ``reset(options={"world": k})`` plays world k
  and starts a sweep: later resets without a world option play k + 1, k + 2, ...
  Otherwise the world index is drawn from the environment's ``np_random`` (Gymnasium's
  meaning of ``seed``: ``reset(seed=s)`` seeds it, so the same seed gives the same episodes,
  and an environment never seeded draws from fresh entropy). A world index names the
  random world of (``seed``, ``stream``, ``sequence``, ``replication``) at ``clutter``, the
  world ``simulate.world_at`` gives (``stream="single"`` gives the worlds of
  ``sins run experiment=single``), or, given ``worlds`` (a world file, a suite or World
  objects; by default the settings' ``world.file`` or ``world.suite``, if any), world k modulo
  their number, in name order. The robot's random stream in a world is the pipeline's for
  that world index and ``system_label`` (``seeds.system_states``): one index, one episode.
- ``render_mode`` (D111): ``"rgb_array"``, ``render()`` returns uint8[H, W, 3] of the world,
  the goal, the path (the positions at the end of each interval) and the robot
  (``env_render.draw_frame``); ``"human"`` shows the same frames in a matplotlib window.

``NavigationVectorEnv`` runs many such robots in one kernel call per step, with
Gymnasium's next-step autoreset; ``run_policy_columns`` runs a policy through a sequence
as ``simulate.run_columns`` runs a system.
"""

from __future__ import annotations

import numbers
import time

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

import sins_cli
from sins_cli.kernels import stepping as K
from sins_cli.kernels.records import SCENE
from sins_cli.model.packed import finite_ratio
from sins_cli.model.simulate import param_ranges
from sins_cli.model.world import World
from sins_cli.run.env_render import HumanWindow, draw_frame
from sins_cli.run.env_reward import interval_rewards, reward_weights
from sins_cli.run.env_worlds import WORLD_DRAWS, WorldSource, env_settings, step_kernel, sub_seeds, world_option

VEC, NOISE, COUNTS, TOTALS, SUMS, HIST, HIST_META, RNG = range(len(K.STATE))
ENV_ID = sins_cli.ENV_ID  # "sins/Navigation-v0"


def clamp(action, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(the action clamped into [lo, hi], float64; how many values were clamped, per row)."""
    a = np.asarray(action, dtype=np.float64)
    params = np.minimum(np.maximum(a, lo), hi)
    if np.isnan(params.sum()):  # the bounds are finite: NaN only from the action
        raise ValueError(f"the action {a.tolist()} has a value that is not a number")
    return params, (params != a).sum(axis=-1)


class _Spaces:
    """What both environments share: settings, kernel record, bounds, spaces, world source,
    reward weights and render mode."""

    def _setup(self, settings, overrides, stream, sequence, replication, clutter, worlds, system_label,
               reward, render_mode) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode is one of {self.metadata['render_modes']} or None, not {render_mode!r}")
        self.render_mode = render_mode
        self.weights = reward_weights(reward)
        self.settings = env_settings(settings, overrides)
        self.kernel = step_kernel(self.settings)
        lo, hi = param_ranges(self.settings)
        self.lo, self.hi = lo, hi
        self.bounds = np.array([lo, hi])
        self.initial = np.clip(self.kernel[0].initial_params, lo, hi)
        self.max_steps = int(self.kernel[0].max_steps)
        self.source = WorldSource(self.settings, stream, sequence, replication, clutter, worlds, system_label)
        self.obs_space = spaces.Box(np.concatenate([np.zeros(4), lo]), np.concatenate([np.ones(4), hi]),
                                    dtype=np.float64)
        self.act_space = spaces.Box(lo.copy(), hi.copy(), dtype=np.float64)

    def _frame(self, ox, oy, orr, scene, path) -> np.ndarray:
        return draw_frame(float(scene["width"]), float(scene["height"]), ox, oy, orr, scene["goal"],
                          float(self.settings["robot"]["goal_radius"]), np.array(path))


class NavigationEnv(_Spaces, gym.Env):
    """One robot, one world per episode, one control interval per step (module docstring).

    ``settings``: a settings dict (``settings_of(compose_config([...]))``), else composed from
    ``overrides`` (the ``sins run`` overrides, e.g. ``["system=staticH"]``); ``stream``,
    ``sequence``, ``replication``, ``clutter`` (default ``world.clutter``) name the random
    worlds; ``worlds`` replaces them by a world file, a suite (a directory, glob or list) or
    World objects; ``system_label`` names the robot's random stream (default the settings'
    system); ``reward`` is a preset's name or a dict of weights; ``render_mode`` None,
    "rgb_array" or "human"."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 30}

    def __init__(self, settings: dict | None = None, *, overrides: list[str] | None = None, stream: str = "env",
                 sequence: str = "main", replication: int = 0, clutter: float | None = None, worlds=None,
                 system_label: str | None = None, reward="task", render_mode: str | None = None):
        self._setup(settings, overrides, stream, sequence, replication, clutter, worlds, system_label, reward,
                    render_mode)
        self.observation_space = self.obs_space
        self.action_space = self.act_space
        self.state = K.new_state(1)
        self.sweep = None  # the next world of a sweep a world option started, else None: drawn
        self.world_index = -1
        self.clamps = 0
        self.path = []
        self.window = HumanWindow(self.metadata["render_fps"]) if render_mode == "human" else None

    def _observation(self) -> np.ndarray:
        return np.concatenate([self.state[HIST][0, 0, :4], self.params])

    def _info(self, clamped: int = 0) -> dict:
        counts = self.state[COUNTS][0]
        return {"steps": int(counts[0]), "collisions": int(counts[1]), "distance": float(self.state[TOTALS][0, 0]),
                "solved": bool(counts[2]), "world_index": self.world_index, "clamped": int(clamped),
                "clamps": self.clamps}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode: of world ``options["world"]``, else the sweep's next world, else a
        world index drawn from ``np_random`` (seeded by ``seed``); returns (observation, info)."""
        chosen = world_option(options)
        super().reset(seed=seed)
        if chosen is not None:
            self.world_index = int(chosen[0])
        elif seed is None and self.sweep is not None:
            self.world_index = self.sweep
        else:
            self.sweep = None
            self.world_index = int(self.np_random.integers(WORLD_DRAWS))
        if self.sweep is not None or chosen is not None:
            self.sweep = self.world_index + 1
        offsets, ox, oy, orr, scenes, rng = self.source.take(np.array([self.world_index]))
        self.obstacles = (ox, oy, orr)
        self.scene = scenes
        self.state[RNG][0] = rng[0]
        self.params = self.initial.copy()
        self.clamps = 0
        K.reset_robot(self.obstacles, self.scene, self.kernel, self.params, self.bounds, self.state, 0)
        self.path = [self.state[VEC][0, 0].copy()]
        if self.window is not None:
            self.render()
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
        # a step after the episode's end takes no step: reward 0, the goal paid once
        reward = float(interval_rewards(self.weights, self.state[SUMS][:1], np.array([solved]))[0]) if moved else 0.0
        truncated = not solved and int(counts[0]) >= self.max_steps
        if moved:
            self.path.append(self.state[VEC][0, 0].copy())
        if self.window is not None:
            self.render()
        return self._observation(), reward, solved, truncated, self._info(clamped)

    def render(self):
        """The episode's picture (``render_mode="rgb_array"``: uint8[H, W, 3]); "human" shows it."""
        if self.render_mode is None:
            gym.logger.warn("render() needs a render_mode: NavigationEnv(render_mode='rgb_array') or 'human'")
            return None
        if self.world_index < 0:
            raise gym.error.ResetNeeded("call reset() before render()")
        frame = self._frame(*self.obstacles, self.scene[0], self.path)
        if self.window is None:
            return frame
        self.window.show(frame)
        return None

    def close(self):
        if self.window is not None:
            self.window.close()


class NavigationVectorEnv(_Spaces, VectorEnv):
    """``num_envs`` robots stepped by one kernel call (``stepping.run_intervals``) per step;
    the other arguments as ``NavigationEnv``'s (``render_mode`` None or "rgb_array": ``render()``
    gives a tuple of num_envs frames).

    Each sub-environment i chooses its worlds as a ``NavigationEnv`` does, with a generator of
    its own: ``reset(seed=s)`` seeds sub-environment i with s + i (a list of num_envs seeds
    gives each its own), so that it plays what ``NavigationEnv`` plays after ``reset(seed=s + i)``
    and then ``reset()``s (Gymnasium's ``SyncVectorEnv`` of it, episode for episode).
    ``reset(options={"world": k})`` starts a sweep: sub-environment i plays world indices
    k + i, k + i + num_envs, k + i + 2 num_envs, ... (a list of num_envs indices gives each its
    first), each episode that of ``NavigationEnv``'s ``reset(options={"world": index})``; a
    ``reset()`` goes on with each one's next world. Autoreset is Gymnasium's default, next-step
    (``metadata["autoreset_mode"]``): the step after an episode ends resets that sub-environment,
    ignores its action and returns its new first observation with reward 0 and neither
    terminated nor truncated."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, settings: dict | None = None, *, overrides: list[str] | None = None,
                 stream: str = "env", sequence: str = "main", replication: int = 0, clutter: float | None = None,
                 worlds=None, system_label: str | None = None, reward="task", render_mode: str | None = None):
        self._setup(settings, overrides, stream, sequence, replication, clutter, worlds, system_label, reward,
                    render_mode)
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
        self.world_index = np.full(n, -1, dtype=np.int64)
        self.sweeping = False
        self.generators = [None] * n
        self.clamps = np.zeros(n, dtype=np.int64)
        self.autoreset = np.zeros(n, dtype=bool)
        self.paths = [[] for _ in range(n)]

    def _draw(self, where: np.ndarray) -> None:
        """New world indices for the sub-environments ``where``, each from its own generator."""
        for i in np.flatnonzero(where).tolist():
            if self.generators[i] is None:
                self.generators[i], _ = seeding.np_random()
            self.world_index[i] = int(self.generators[i].integers(WORLD_DRAWS))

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
        if self.render_mode is not None:
            for i in where.tolist():
                self.paths[i] = [self.state[VEC][i, 0].copy()]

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
        seeds = sub_seeds(seed, n)
        chosen = world_option(options, n)
        super().reset(seed=seeds[0] if isinstance(seed, numbers.Integral) else None)
        for i, s in enumerate(seeds):
            if s is not None:
                self.generators[i], _ = seeding.np_random(s)
        if chosen is not None:
            self.world_index, self.sweeping = chosen, True
        elif seed is None and self.sweeping:
            self.world_index = self.world_index + n
        else:
            self.sweeping = False
            self._draw(np.ones(n, dtype=bool))
        self.autoreset[:] = False
        self._load(np.ones(n, dtype=bool))
        return self._observations(), self._infos(np.zeros(n, dtype=np.int64))

    def step(self, actions):
        """One control interval of every sub-environment not being autoreset, in one kernel call."""
        n = self.num_envs
        try:
            actions = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"actions are numbers, an array of shape ({n}, 4), not {type(actions).__name__}") \
                from None
        if actions.shape != (n, 4):
            raise ValueError(f"actions of shape {actions.shape}: expected shape ({n}, 4), one row of the four "
                             f"parameters per sub-environment")
        params, clamped = clamp(actions, self.lo, self.hi)
        resetting = self.autoreset.copy()
        active = ~resetting
        clamped = np.where(active, clamped, 0)
        if resetting.any():
            if self.sweeping:
                self.world_index[resetting] += n
            else:
                self._draw(resetting)
            self._load(resetting)
        self.params[active] = params[active]
        self.clamps += clamped
        K.run_intervals(self.spans, self.obs[0], self.obs[1], self.obs[2], self.scenes, self.kernel, self.params,
                        self.bounds, self.state, active)
        counts = self.state[COUNTS]
        solved = active & (counts[:, 2] != 0)
        truncated = active & ~solved & (counts[:, 0] >= self.max_steps)
        rewards = np.where(active, interval_rewards(self.weights, self.state[SUMS], solved), 0.0)
        self.autoreset = solved | truncated
        if self.render_mode is not None:
            for i in np.flatnonzero(active).tolist():
                self.paths[i].append(self.state[VEC][i, 0].copy())
        return self._observations(), rewards, solved, truncated, self._infos(clamped)

    def render(self):
        """A tuple of each sub-environment's picture (``render_mode="rgb_array"``), else None."""
        if self.render_mode is None:
            return None
        if self.world_index[0] < 0:
            raise gym.error.ResetNeeded("call reset() before render()")
        cap = self.source.capacity
        return tuple(self._frame(*self.obs[:, i * cap: self.spans[i, 1]], self.scenes[i], self.paths[i])
                     for i in range(self.num_envs))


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


def register_envs() -> None:
    """Register ``ENV_ID`` with Gymnasium (done on import; again is a no-op; ``sins_cli.register_envs``)."""
    sins_cli.register_envs()


register_envs()
