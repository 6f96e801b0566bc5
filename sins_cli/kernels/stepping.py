"""The control loop one control interval at a time, for an agent outside the kernels.

``control.navigate`` runs a whole world and decides the parameters of every interval
itself. Here the caller decides them (a Gymnasium environment, ``sins_cli.run.env``):
``run_interval`` runs the steps of one control interval with given parameters through the
same per-step code as ``navigate``'s loop (``execute_step``, ``avoid_and_sense``, the
density and motion sums, the goal check, ``max_steps``) and perceives the interval with
``perception.perceive`` itself, as SINS does at the end of every interval. A constant
action equal to a static system's parameters therefore gives ``navigate``'s steps,
collisions, distance and outcome on the same world and random stream, bit for bit (a
test checks it), and calling ``control.draw_random_params`` on the robot's stream before
each interval gives the random system's.

The robots' state lives in the tuple ``STATE`` names, arrays over n robots (the single
environment is n = 1); robot i is its rows i:

- ``vec`` float64[n, 4, 2]: position, goal [u], AVOID-STATIC-OBSTACLE's vector at the
  position (before its gain), and ``execute_step``'s scratch;
- ``noise`` float64[n, 3]: NOISE's (x, y, steps left);
- ``counts`` int64[n, 3]: steps, virtual collisions, solved (0 or 1);
- ``totals`` float64[n, 2]: distance travelled [u], goal distance now [u];
- ``sums`` float64[n, 7]: the last interval: density sum, motion sum, net displacement [u],
  goal progress [u], steps, virtual collisions, good outcome (``learning.is_good_outcome``, 0 or 1);
- ``hist`` float64[n, 1, 8], ``hist_meta`` int64[n, 2]: a one-row history per robot, where
  ``perceive`` writes the last interval's association (the four inputs, then the four
  parameters normalised by their ranges), exactly as it writes SINS's E(0);
- ``rng`` int64[n]: each robot's random stream (``kernels.rng``).
"""

import math

import numpy as np
from numba import njit

from sins_cli.kernels.learning import is_good_outcome
from sins_cli.kernels.navigation import avoid_and_sense, execute_step
from sins_cli.kernels.perception import N_VALUES, perceive
from sins_cli.kernels.seeds import POOL_SIZE, generate_words, pcg_seed, seed_int, seed_pool

STATE = ("vec", "noise", "counts", "totals", "sums", "hist", "hist_meta", "rng")
# the columns of ``sums``
SUMS = ("density_sum", "motion_sum", "net", "progress", "steps", "collisions", "good")


def new_state(n: int) -> tuple:
    """The zeroed ``STATE`` of n robots (numpy only: compiles nothing)."""
    return (np.zeros((n, 4, 2)), np.zeros((n, 3)), np.zeros((n, 3), dtype=np.int64), np.zeros((n, 2)),
            np.zeros((n, len(SUMS))), np.zeros((n, 1, N_VALUES)), np.zeros((n, 2), dtype=np.int64),
            np.ones(n, dtype=np.int64))


@njit(cache=True, _nrt=False)
def reset_robot(obstacles, scene, settings, params, bounds, state, i):
    """Put robot i at the world's start, as ``navigate`` starts a world: NOISE unset, the
    repulsion sensed at the start, no steps. Its association is that of an interval of one
    step standing still at the start (``perceive``: the density sensed there, no motion, no
    progress) with the parameters ``params``. The caller seeds ``rng[i]``."""
    obs_x, obs_y, obs_r = obstacles
    vec, noise_st, counts, totals, sums, hist, hist_meta, rng = state
    world = scene[0]
    cfg = settings[0]
    pos = vec[i, 0]
    goal = vec[i, 1]
    pos[0] = world.start[0]
    pos[1] = world.start[1]
    goal[0] = world.goal[0]
    goal[1] = world.goal[1]
    for k in range(3):
        noise_st[i, k] = 0.0
        counts[i, k] = 0
    _, sensed = avoid_and_sense(pos[0], pos[1], obs_x, obs_y, obs_r, cfg.safety_margin, cfg.sphere_of_influence,
                                cfg.sensor_range, cfg.collision_distance, vec[i, 2])
    totals[i, 0] = 0.0
    totals[i, 1] = math.hypot(goal[0] - pos[0], goal[1] - pos[1])
    for k in range(sums.shape[1]):
        sums[i, k] = 0.0
    hist_meta[i, 0] = 0
    hist_meta[i, 1] = 0
    perceive(hist[i], hist_meta[i], min(1.0, sensed / cfg.density_norm), 0.0, 0.0, 0.0, np.int64(1), cfg.max_step,
             params, bounds[0], bounds[1])


@njit(cache=True, _nrt=False)
def run_interval(obstacles, scene, settings, params, bounds, state, i):
    """One control interval of robot i with the schema parameters ``params`` (float64[4],
    within ``bounds`` = (lowest, highest) float64[2, 4]): ``navigate``'s loop body, step for
    step, until the interval's ``control_interval`` steps are done, the goal is reached or
    ``max_steps`` run out; then ``perceive`` and the good-outcome signal of the interval.
    Writes robot i's ``STATE`` rows and returns the steps taken (0 once the world has ended)."""
    obs_x, obs_y, obs_r = obstacles
    vec, noise_st, counts, totals, sums, hist, hist_meta, rng = state
    world = scene[0]
    cfg = settings[0]
    interval = cfg.control_interval
    max_steps = cfg.max_steps
    max_step = cfg.max_step
    margin = cfg.safety_margin
    sphere = cfg.sphere_of_influence
    sensor_range = cfg.sensor_range
    density_norm = cfg.density_norm
    collision_distance = cfg.collision_distance
    goal_radius = cfg.goal_radius
    width = world.width
    height = world.height
    pos = vec[i, 0]
    goal = vec[i, 1]
    avoid = vec[i, 2]
    work = vec[i, 3]
    noise_state = noise_st[i]
    rng_state = rng[i:i + 1]
    steps = counts[i, 0]
    collisions = counts[i, 1]
    solved = counts[i, 2] != 0
    distance = totals[i, 0]
    goal_dist0 = totals[i, 1]
    goal_dist = goal_dist0
    x0 = pos[0]
    y0 = pos[1]
    density_sum = 0.0
    motion_sum = 0.0
    interval_collisions = 0
    interval_steps = 0
    while steps < max_steps and not solved:
        # navigate's loop body, line for line
        moved = execute_step(pos, params, goal, obs_x, obs_y, obs_r, width, height, max_step, avoid, noise_state,
                             rng_state, work)
        steps += 1
        distance += moved
        hit, sensed = avoid_and_sense(pos[0], pos[1], obs_x, obs_y, obs_r, margin, sphere, sensor_range,
                                      collision_distance, avoid)
        if hit:
            collisions += 1
            interval_collisions += 1
        density_sum += min(1.0, sensed / density_norm)
        motion_sum += moved / max_step
        interval_steps += 1
        goal_dist = math.hypot(goal[0] - pos[0], goal[1] - pos[1])
        if goal_dist <= goal_radius:
            solved = True
            break
        if interval_steps >= interval:  # end of control interval
            break
    counts[i, 0] = steps
    counts[i, 1] = collisions
    counts[i, 2] = 1 if solved else 0
    totals[i, 0] = distance
    totals[i, 1] = goal_dist
    if interval_steps == 0:
        sums[i, 4] = 0.0
        sums[i, 6] = 0.0
        return interval_steps
    net = math.hypot(pos[0] - x0, pos[1] - y0)
    progress = goal_dist0 - goal_dist
    sums[i, 0] = density_sum
    sums[i, 1] = motion_sum
    sums[i, 2] = net
    sums[i, 3] = progress
    sums[i, 4] = interval_steps
    sums[i, 5] = interval_collisions
    # SINS's "outcome was good" of the interval (sins_interval: velocity = net / steps)
    sums[i, 6] = 1.0 if is_good_outcome(interval_collisions, net / interval_steps, cfg.good_motion, max_step) else 0.0
    perceive(hist[i], hist_meta[i], density_sum, motion_sum, net, progress, interval_steps, max_step, params,
             bounds[0], bounds[1])
    return interval_steps


@njit(cache=True, _nrt=False)
def run_intervals(spans, obs_x, obs_y, obs_r, scenes, settings, params, bounds, state, active):
    """``run_interval`` for every robot i with ``active[i]``, in one call: robot i's world has
    its obstacles at ``spans[i, 0]:spans[i, 1]`` of the flat ``obs_*`` and its ``scenes[i]``,
    and its parameters ``params[i]``. Returns the steps taken in all."""
    total = 0
    for i in range(active.shape[0]):
        if active[i]:
            a = spans[i, 0]
            b = spans[i, 1]
            total += run_interval((obs_x[a:b], obs_y[a:b], obs_r[a:b]), scenes[i:i + 1], settings, params[i],
                                  bounds, state, i)
    return total


@njit(cache=True)
def reset_robots(spans, obs_x, obs_y, obs_r, scenes, settings, params, bounds, state, chosen):
    """``reset_robot`` for every robot i with ``chosen[i]`` (its world as in ``run_intervals``)."""
    for i in range(chosen.shape[0]):
        if chosen[i]:
            a = spans[i, 0]
            b = spans[i, 1]
            reset_robot((obs_x[a:b], obs_y[a:b], obs_r[a:b]), scenes[i:i + 1], settings, params[i], bounds, state,
                        i)


@njit(cache=True)
def indexed_seeds(root, key_a, key_b, replication, indices, world_seeds, pcg_states):
    """``seeds.sequence_seeds`` for the world indices ``indices`` (any, in any order) instead
    of 0 .. n - 1: the same lines with world index ``indices[j]``, so an environment draws the
    worlds of any episode numbers in one call, as ``seeding.world_seed`` and
    ``world.generate_world`` would."""
    words = np.zeros(16, dtype=np.int64)
    pool = np.zeros(POOL_SIZE, dtype=np.int64)
    out = np.zeros(8, dtype=np.int64)
    spawn = np.zeros(4, dtype=np.int64)
    spawn[0] = key_a
    spawn[1] = key_b
    spawn[2] = replication
    for j in range(indices.shape[0]):
        spawn[3] = indices[j]
        ws = seed_int(root, spawn, np.int64(4), words, pool, out)
        world_seeds[j] = ws
        seed_pool(ws, spawn, np.int64(0), words, pool)
        generate_words(pool, out)
        pcg_seed(out, pcg_states[j])


@njit(cache=True, _nrt=False)
def clamp_params(action, bounds, params):
    """``action`` (float64[4]) into ``params``, each value kept within ``bounds`` = (lowest,
    highest); returns how many were clamped, or -1 (``params`` unchanged) for a NaN."""
    for k in range(params.shape[0]):
        if action[k] != action[k]:
            return -1
    clamped = 0
    for k in range(params.shape[0]):
        value = min(max(action[k], bounds[0, k]), bounds[1, k])
        clamped += value != action[k]
        params[k] = value
    return clamped
