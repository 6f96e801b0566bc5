"""The control loop of Table 1, for every system of section 3.

``run_world`` drives one robot through one world until it reaches the goal or
``max_steps`` run out. The system kind decides what happens at the end of each
control interval:

- ``STATIC``: nothing; the schema parameters stay fixed (static15, static50, staticH);
- ``RANDOM``: new parameters drawn uniformly from their allowed ranges;
- ``SINS``: learn from the last interval, retrieve the best case, create one if
  the match is poor, adapt the schema parameters (Table 1, section 2.4).

One case library (arrays, see ``sins_cli.kernels.learning``) lives across all the worlds
of a sequence: that is how SINS improves from world to world.
"""

import math

import numpy as np
from numba import njit

from sins_cli.kernels.learning import (
    adapt_schemas,
    create_case,
    explore_schemas,
    extend_case,
    is_good_prediction,
    is_poor_match,
    least_used_case,
    new_retrieval_state,
    prediction_similarity,
    recommended_position,
    reinforce_schemas,
    reject_value,
    replace_case,
    retrieve_best_case,
    update_match_stats,
)
from sins_cli.kernels.navigation import avoid_and_sense, execute_step
from sins_cli.kernels.perception import perceive
from sins_cli.kernels.rng import next_uniform

STATIC = 0
RANDOM = 1
SINS = 2

# geom: float64 array of world / robot geometry
(G_WIDTH, G_HEIGHT, G_MAX_STEP, G_MARGIN, G_SPHERE, G_GOAL_RADIUS, G_SENSOR_RANGE, G_DENSITY_NORM,
 G_COLLISION) = range(9)
N_GEOM = 9
# knobs: float64 array of learning constants
K_ALPHA, K_BETA, K_LAMBDA, K_GOOD_MOTION = range(4)
N_KNOBS = 4
# modes: int64 array of switches
(M_KIND, M_CONTROL_INTERVAL, M_MAX_STEPS, M_LEARNING, M_RHO, M_WEIGHTS, M_ALIGN, M_INCREMENTAL, M_TRACE,
 M_EXPLORE, M_EXTEND, M_EXPLORE_CASE_RANGE, M_CREATE_MIN_USES, M_REPLACEMENT) = range(14)
N_MODES = 14
# out: float64 array of per-world results
(O_SOLVED, O_STEPS, O_DISTANCE, O_COLLISIONS, O_RETRIEVALS, O_CREATED, O_REINFORCED,
 O_EXPLORED, O_EXTENDED) = range(9)
N_OUT = 9


@njit(cache=True, _nrt=False)
def draw_random_params(lo, hi, rng_state, params):
    """The random system: each parameter uniform in its allowed range."""
    for k in range(4):
        params[k] = lo[k] + next_uniform(rng_state) * (hi[k] - lo[k])


@njit(cache=True)
def run_world(obs_x, obs_y, obs_r, start, goal, geom, modes, knobs, initial_params, lo, hi,
              rng_state, cases, ct, lengths, meta, stats, used, hist, trace, out):
    """Simulate one world; write the per-world results into ``out`` (see O_*).

    ``trace`` (float64[max_steps + 1, 6]: x, y and the four parameters) is filled
    when ``modes[M_TRACE]`` is set. ``hist`` is the environment history buffer
    (float64[max_size, 8]), reset here: each world starts a fresh experience.
    ``cases`` is a transposed view of ``ct``, the library's storage (float64
    [max_cases, 8, W], see ``sins_cli.model.library.Library``): learning writes through
    ``cases``, retrieval reads ``ct``.
    """
    kind = modes[M_KIND]
    interval = modes[M_CONTROL_INTERVAL]
    max_steps = modes[M_MAX_STEPS]
    learning = modes[M_LEARNING] != 0
    max_step = geom[G_MAX_STEP]
    margin = geom[G_MARGIN]
    sensor_range = geom[G_SENSOR_RANGE]
    density_norm = geom[G_DENSITY_NORM]
    collision_distance = geom[G_COLLISION]

    pos = np.empty(2)
    pos[0] = start[0]
    pos[1] = start[1]
    params = initial_params.copy()
    if kind == RANDOM:
        draw_random_params(lo, hi, rng_state, params)
    noise_state = np.zeros(3)
    work = np.zeros(2)
    sphere = geom[G_SPHERE]
    avoid = np.zeros(2)
    avoid_and_sense(pos[0], pos[1], obs_x, obs_y, obs_r, margin, sphere, sensor_range, collision_distance,
                    avoid)
    hist_meta = np.zeros(2, dtype=np.int64)
    hist_meta[0] = hist.shape[0] - 1
    max_cases = cases.shape[0]
    max_size = cases.shape[1]
    # retrieval's state (see learning.retrieve_best_case), fresh for each world
    width = ct.shape[2]
    sums, clock, scratch = new_retrieval_state(max_cases, width)
    fresh = np.ones(max_cases, dtype=np.bool_)
    best = np.zeros(2, dtype=np.int64)
    for k in range(N_OUT):
        out[k] = 0.0

    previous_case = -1
    previous_p = -1
    steps = 0
    distance = 0.0
    collisions = 0
    solved = False
    # sensor accumulators over the current control interval
    density_sum = 0.0
    motion_sum = 0.0
    interval_collisions = 0
    interval_steps = 0
    x0 = pos[0]
    y0 = pos[1]
    goal_dist0 = math.hypot(goal[0] - pos[0], goal[1] - pos[1])
    if modes[M_TRACE] != 0:
        trace[0, 0] = pos[0]
        trace[0, 1] = pos[1]
        for k in range(4):
            trace[0, 2 + k] = params[k]

    while steps < max_steps:
        # execute(): move the robot with the current schema parameters
        moved = execute_step(pos, params, goal, obs_x, obs_y, obs_r, geom[G_WIDTH], geom[G_HEIGHT],
                             max_step, avoid, noise_state, rng_state, work)
        steps += 1
        distance += moved
        # perceive at the new position; its repulsion drives the next step
        hit, sensed = avoid_and_sense(pos[0], pos[1], obs_x, obs_y, obs_r, margin, sphere, sensor_range,
                                      collision_distance, avoid)
        if hit:
            collisions += 1
            interval_collisions += 1
        density_sum += min(1.0, sensed / density_norm)
        motion_sum += moved / max_step
        interval_steps += 1
        if modes[M_TRACE] != 0:
            trace[steps, 0] = pos[0]
            trace[steps, 1] = pos[1]
            for k in range(4):
                trace[steps, 2 + k] = params[k]
        goal_dist = math.hypot(goal[0] - pos[0], goal[1] - pos[1])
        if goal_dist <= geom[G_GOAL_RADIUS]:
            solved = True
            break
        if interval_steps < interval:
            continue

        # end of control interval
        if kind == RANDOM:
            draw_random_params(lo, hi, rng_state, params)
        elif kind == SINS:
            # PERCEIVE: the association of the interval just ended becomes E(0)
            net = math.hypot(pos[0] - x0, pos[1] - y0)
            perceive(hist, hist_meta, density_sum, motion_sum, net, goal_dist0 - goal_dist,
                     interval_steps, max_step, params, lo, hi)
            if learning and previous_case >= 0:
                n = previous_case
                pred = prediction_similarity(hist, hist_meta, cases, lengths, n, previous_p)
                good_prediction = is_good_prediction(stats, used, n, pred)
                m, v = update_match_stats(stats[n, 2], stats[n, 3], used[n, 1], pred)
                stats[n, 2] = m
                stats[n, 3] = v
                used[n, 1] += 1
                velocity = net / interval_steps
                # LEARN: reinforce or explore
                if interval_collisions == 0 and velocity >= knobs[K_GOOD_MOTION] * max_step:
                    reinforce_schemas(cases, lengths, n, previous_p, hist, hist_meta,
                                      knobs[K_LAMBDA], modes[M_WEIGHTS], modes[M_ALIGN])
                    out[O_REINFORCED] += 1
                    # LEARN: extend when the prediction was good at the end of the sequence
                    at_end = recommended_position(lengths, n, previous_p) == lengths[n] - 1
                    if modes[M_EXTEND] != 0 and good_prediction and at_end and lengths[n] < max_size:
                        extend_case(cases, lengths, n)
                        out[O_EXTENDED] += 1
                elif modes[M_EXPLORE] != 0:
                    rho = reject_value(interval_collisions, velocity, max_step,
                                       knobs[K_ALPHA], knobs[K_BETA], modes[M_RHO])
                    explore_schemas(cases, lengths, n, previous_p, rho, rng_state, modes[M_EXPLORE_CASE_RANGE] != 0)
                    out[O_EXPLORED] += 1
                fresh[n] = False
            # RETRIEVE
            sm = retrieve_best_case(hist, hist_meta, ct, lengths, meta, fresh, modes[M_INCREMENTAL] != 0,
                                    sums, clock, scratch, best)
            out[O_RETRIEVALS] += 1
            n_best = best[0]
            p_best = best[1]
            if n_best >= 0:
                poor = is_poor_match(stats, used, n_best, sm, modes[M_CREATE_MIN_USES])
                m, v = update_match_stats(stats[n_best, 0], stats[n_best, 1], used[n_best, 0], sm)
                stats[n_best, 0] = m
                stats[n_best, 1] = v
                used[n_best, 0] += 1
            else:
                poor = True
            # LEARN: create a new case when the best one is not a good match
            if learning and poor and meta[0] < max_cases:
                n_best = create_case(cases, lengths, meta, stats, used, hist, hist_meta)
                p_best = 0
                fresh[n_best] = False
                out[O_CREATED] += 1
            elif learning and poor and n_best >= 0 and modes[M_REPLACEMENT] != 0:
                # a full library: the poor match replaces the least used case (D31)
                n_best = least_used_case(used, meta)
                replace_case(cases, lengths, stats, used, hist, hist_meta, n_best)
                p_best = 0
                fresh[n_best] = False
                out[O_CREATED] += 1
            # ADAPT
            if n_best >= 0:
                adapt_schemas(cases, lengths, n_best, p_best, lo, hi, params)
            previous_case = n_best
            previous_p = p_best

        density_sum = 0.0
        motion_sum = 0.0
        interval_collisions = 0
        interval_steps = 0
        x0 = pos[0]
        y0 = pos[1]
        goal_dist0 = goal_dist

    out[O_SOLVED] = 1.0 if solved else 0.0
    out[O_STEPS] = steps
    out[O_DISTANCE] = distance
    out[O_COLLISIONS] = collisions
    return steps
