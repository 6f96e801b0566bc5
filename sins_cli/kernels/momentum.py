"""Learning Momentum (Clark, Arkin & Ram 1992), a peer of SINS, as MissionLab 7.0's
"default" strategy implements it (``/work/shared/SPEC-NOTES.md``, "Peers"; D45).

Every control cycle (one step here) the robot records, in ring buffers of ``window``
slots, the distance it moved, its distance to the goal and the obstacles whose
repulsion is non-zero. Every ``interval`` cycles it names its situation from the
buffers (``situation``: NO_MOVEMENT, PROGRESS, NO_PROGRESS_WITH_OBSTACLES or
NO_PROGRESS_WITHOUT_OBSTACLES, in that order) and changes each schema parameter by
a random amount drawn from that situation's row of the adjustment table
(``adjust_momentum``), then clamps it to its bounds. Nothing is kept from one
world to the next: each world starts from the same starting values.

The history is float64[3, window]: row ``MOTION`` the distance moved in a cycle [u],
row ``GOAL_DISTANCE`` the distance to the goal after it [u], row ``AFFECTING`` the
obstacle counts, which (as in MissionLab) add up in their slot until the next
adaptation resets them, so with interval 10 and window 5 each slot holds two cycles.
"""

import math

from numba import njit

from sins_cli.kernels.rng import next_uniform

# the situations, in the order the rule tests them (also the rows of the adjustment table)
NO_MOVEMENT = 0
PROGRESS = 1
NO_PROGRESS_WITH_OBSTACLES = 2
NO_PROGRESS_WITHOUT_OBSTACLES = 3
N_SITUATIONS = 4

# the rows of the history
MOTION = 0
GOAL_DISTANCE = 1
AFFECTING = 2

# the schema parameters, in the kernels' order (model.names.PARAM_NAMES)
OBSTACLE_GAIN = 0
GOAL_GAIN = 1
NOISE_GAIN = 2
NOISE_PERSISTENCE = 3


@njit(cache=True, _nrt=False)
def affecting_obstacles(px, py, obs_x, obs_y, obs_r, safety_margin, sphere_of_influence):
    """How many obstacles push the robot at (px, py): those whose AVOID-STATIC-OBSTACLE
    repulsion is non-zero, within radius + safety margin + sphere of influence (D1)."""
    count = 0
    for i in range(obs_x.shape[0]):
        reach = obs_r[i] + safety_margin + sphere_of_influence
        dx = px - obs_x[i]
        dy = py - obs_y[i]
        if dx * dx + dy * dy < reach * reach:
            count += 1
    return count


@njit(cache=True, _nrt=False)
def record_cycle(history, cycle, moved, goal_distance, affecting):
    """Write one control cycle (number ``cycle``, from 0) into its slot of the ring buffers."""
    slot = cycle % history.shape[1]
    history[MOTION, slot] = moved
    history[GOAL_DISTANCE, slot] = goal_distance
    history[AFFECTING, slot] += affecting


@njit(cache=True, _nrt=False)
def situation(history, newest, no_movement, progress, obstacles):
    """LM's situation from the history whose newest slot is ``newest``: mean motion <
    ``no_movement`` [u/cycle] -> NO_MOVEMENT; else mean motion to the goal / mean motion
    > ``progress`` -> PROGRESS; else mean affecting obstacles >= ``obstacles`` ->
    NO_PROGRESS_WITH_OBSTACLES; else NO_PROGRESS_WITHOUT_OBSTACLES."""
    window = history.shape[1]
    motion = 0.0
    count = 0.0
    for k in range(window):
        motion += history[MOTION, k]
        count += history[AFFECTING, k]
    motion /= window
    count /= window
    oldest = (newest + 1) % window
    to_goal = (history[GOAL_DISTANCE, oldest] - history[GOAL_DISTANCE, newest]) / (window - 1)
    if motion < no_movement:
        return NO_MOVEMENT
    if to_goal / motion > progress:
        return PROGRESS
    if count >= obstacles:
        return NO_PROGRESS_WITH_OBSTACLES
    return NO_PROGRESS_WITHOUT_OBSTACLES


@njit(cache=True, _nrt=False)
def clamp(x, lo, hi):
    return min(max(x, lo), hi)


@njit(cache=True, _nrt=False)
def adjust_momentum(case, change_lo, change_hi, bound_lo, bound_hi, rng_state, params):
    """Change each parameter by a uniform amount in its [lo, hi] of the table's row ``case``
    (float64[N_SITUATIONS, 4] each, the kernels' parameter order); persistence by a random
    integer in [round(lo), round(hi)]. Then clamp goal and noise gains to their bounds,
    the obstacle gain to [max(goal + noise, its lowest), its highest] and persistence to
    its bounds, rounded to an integer."""
    for k in range(NOISE_PERSISTENCE):
        lo = change_lo[case, k]
        params[k] += lo + next_uniform(rng_state) * (change_hi[case, k] - lo)
    first = math.floor(change_lo[case, NOISE_PERSISTENCE] + 0.5)
    last = math.floor(change_hi[case, NOISE_PERSISTENCE] + 0.5)
    step = min(first + math.floor(next_uniform(rng_state) * (last - first + 1.0)), last)
    params[NOISE_PERSISTENCE] += step
    params[GOAL_GAIN] = clamp(params[GOAL_GAIN], bound_lo[GOAL_GAIN], bound_hi[GOAL_GAIN])
    params[NOISE_GAIN] = clamp(params[NOISE_GAIN], bound_lo[NOISE_GAIN], bound_hi[NOISE_GAIN])
    floor = max(params[GOAL_GAIN] + params[NOISE_GAIN], bound_lo[OBSTACLE_GAIN])
    params[OBSTACLE_GAIN] = min(max(params[OBSTACLE_GAIN], floor), bound_hi[OBSTACLE_GAIN])
    persistence = math.floor(params[NOISE_PERSISTENCE] + 0.5)
    params[NOISE_PERSISTENCE] = clamp(float(persistence), bound_lo[NOISE_PERSISTENCE], bound_hi[NOISE_PERSISTENCE])


@njit(cache=True, _nrt=False)
def momentum_interval(cfg, history, cycles, max_step, rng_state, params):
    """The end of one LM interval after ``cycles`` recorded cycles: name the situation,
    adjust the parameters, reset the obstacle counts. Returns the situation, or -1 while
    the buffers are not yet full (the parameters unchanged)."""
    window = history.shape[1]
    if cycles < window:
        return -1
    case = situation(history, (cycles - 1) % window, cfg.lm_no_movement * max_step, cfg.lm_progress,
                     cfg.lm_obstacles)
    adjust_momentum(case, cfg.lm_change_lo, cfg.lm_change_hi, cfg.lm_bound_lo, cfg.lm_bound_hi, rng_state, params)
    for k in range(window):
        history[AFFECTING, k] = 0.0
    return case
