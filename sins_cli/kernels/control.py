"""The control loop of Table 1, for every system of section 3.

``run_world`` drives one robot through one world until it reaches the goal or
``max_steps`` run out. The system kind decides what happens at the end of each
control interval:

- ``STATIC``: nothing; the schema parameters stay fixed (static15, static50, staticH);
- ``RANDOM``: new parameters drawn uniformly from their allowed ranges (every ``random_redraw`` intervals;
  0: once per world);
- ``SINS``: ``sins_interval``, Table 1's end-of-interval block: perceive, learn
  (reinforce or explore, maybe extend), retrieve the best case, maybe create one,
  adapt the schema parameters (section 2.4);
- ``LM``, a peer: Learning Momentum records every step and, every ``lm.interval``
  steps, changes the parameters by its situation's row (``kernels.momentum``, D45);
- ``BANDIT``, a peer: credits the parameter vector played with the interval's
  outcome and chooses the next one by Thompson sampling (``kernels.bandit``, D46).

One case library (arrays, see ``sins_cli.kernels.retrieval``) lives across all the
worlds of a sequence: that is how SINS improves from world to world; the bandit's
posteriors (``peer``, ``records.PEER_ARRAYS``) live across them the same way. The named
structures the loop takes are ``sins_cli.kernels.records``.
"""

import math

import numpy as np
from numba import njit

from sins_cli.kernels.bandit import bandit_interval, start_world
from sins_cli.kernels.learning import (
    adapt_schemas,
    at_end_of_sequence,
    explore_schemas,
    extend_case,
    is_good_outcome,
    is_poor_match,
    learn_new_case,
    record_match,
    record_prediction,
    reinforce_schemas,
    reject_value,
)
from sins_cli.kernels.momentum import affecting_obstacles, momentum_interval, record_cycle
from sins_cli.kernels.navigation import avoid_and_sense, execute_step
from sins_cli.kernels.perception import N_OUTPUTS, perceive
from sins_cli.kernels.records import (BANDIT, LIBRARY_ARRAYS, LM, OUTCOME, PEER_ARRAYS, RANDOM, SCENE,  # noqa: F401
                                      SETTINGS, SINS, STATIC)
from sins_cli.kernels.memory import MEMORY_APPROXIMATE, MEMORY_COLUMNAR, MEMORY_INDEXED, new_walk, note_change, \
    prepare_index, retrieve_indexed
from sins_cli.kernels.memory_columns import new_column_sums, prepare_columns, retrieve_columns
from sins_cli.kernels.memory_near import retrieve_near
from sins_cli.kernels.memory_tree import prepare_near
from sins_cli.kernels.retrieval import new_retrieval_state, retrieve_best_case
from sins_cli.kernels.selection import SELECT_GOAL, acceptance_bound, goal_case_columns, goal_case_flat, \
    goal_case_indexed, goal_case_near
from sins_cli.kernels.rng import next_uniform


@njit(cache=True, _nrt=False)
def draw_random_params(lo, hi, rng_state, params):
    """The random system (section 3): each parameter uniform in its allowed range."""
    for k in range(4):
        params[k] = lo[k] + next_uniform(rng_state) * (hi[k] - lo[k])


@njit(cache=True, _nrt=False)
def copy_params(values, params):
    """The four schema parameters ``values`` (a record's field) into the array ``params``."""
    for k in range(N_OUTPUTS):
        params[k] = values[k]


@njit(cache=True, _nrt=False)
def sins_interval(cfg, library, env, retrieval, previous_case, previous_p, interval, lo, hi, params, rng_state,
                  out):
    """Table 1's "if (end of control interval)" block, line for line (section 2.4).

    ``library`` is the tuple ``records.LIBRARY_ARRAYS``; ``env`` = (hist, hist_meta),
    the environment's history (section 2.4.1); ``retrieval`` = (sums, clock,
    scratch, fresh, best, walk, pick, column_sums), retrieval's state for this world
    (section 2.4.2; ``walk`` is the indexed memory's, ``kernels.memory``, ``pick``
    goal-directed selection's, ``kernels.selection``, and ``column_sums`` the columnar
    memory's float32 sums, ``kernels.memory_columns``);
    ``interval`` = (density_sum, motion_sum, net displacement [u], goal progress
    [u], steps, virtual collisions) over the interval just ended. Counts each
    learning step in the ``OUTCOME`` record ``out`` and returns (best_case,
    its position), the next interval's previous case.
    """
    cases, ct, lengths, meta, stats, used, _, index = library
    hist, hist_meta = env
    sums, clock, scratch, fresh, best, walk, pick, column_sums = retrieval
    indexed = cfg.memory == MEMORY_INDEXED
    approximate = cfg.memory == MEMORY_APPROXIMATE  # D94
    columnar = cfg.memory == MEMORY_COLUMNAR  # D97
    noted = indexed or approximate or columnar  # the memories that follow the library's changes
    density_sum, motion_sum, net, progress, steps, collisions = interval
    max_step = cfg.max_step

    # PERCEIVE: the association of the interval just ended becomes E(0) (section 2.4.1)
    perceive(hist, hist_meta, density_sum, motion_sum, net, progress, steps, max_step, params, lo, hi)

    n = previous_case
    p = previous_p
    if cfg.learning and n >= 0:
        good_prediction = record_prediction(hist, hist_meta, cases, lengths, stats, used, n, p)
        velocity = net / steps
        # LEARN: decide whether to reinforce or explore (section 2.4.4)
        if is_good_outcome(collisions, velocity, cfg.good_motion, max_step):
            reinforce_schemas(cases, lengths, n, p, hist, hist_meta, cfg.lam, cfg.reinforce_weights,
                              cfg.reinforce_align)
            out.reinforced += 1
            # LEARN: decide if the case should be extended
            if cfg.extend and good_prediction and at_end_of_sequence(lengths, n, p) and lengths[n] < cases.shape[1]:
                extend_case(cases, lengths, n)
                out.extended += 1
        elif cfg.explore:
            rho = reject_value(collisions, velocity, max_step, cfg.alpha, cfg.beta, cfg.rho_velocity)
            explore_schemas(cases, lengths, n, p, rho, rng_state, cfg.explore_case_range)
            out.explored += 1
        fresh[n] = False  # the case changed: retrieval recomputes its sums
        if noted:
            note_change(index, n)

    # RETRIEVE: retrieve the best case (section 2.4.2), from every case or through the index (D91)
    if indexed:
        sm = retrieve_indexed(hist, hist_meta, ct, lengths, meta, index, walk, clock, pick, best)
    elif approximate:
        sm = retrieve_near(hist, hist_meta, ct, lengths, meta, index, cfg.memory_leaves, pick, best)
    elif columnar:
        sm = retrieve_columns(hist, hist_meta, ct, lengths, meta, index[-3], index[-1], column_sums, clock, scratch[1],
                              best)
    else:
        sm = retrieve_best_case(hist, hist_meta, ct, lengths, meta, fresh, cfg.incremental, sums, clock, scratch,
                                best)
    out.retrievals += 1
    best_case = best[0]
    best_p = best[1]
    # the paper's future work: among the matches the criterion accepts, the one heading for the goal (D90)
    if cfg.selection == SELECT_GOAL and best_case >= 0 and not is_poor_match(stats, used, best_case, sm,
                                                                             cfg.create_min_uses):
        reach = acceptance_bound(stats, used, best_case, sm, cfg.create_min_uses)
        if indexed:
            goal_case_indexed(hist, hist_meta, ct, lengths, index, walk, scratch[1], stats, used,
                              cfg.create_min_uses, sm, reach, cfg.goal_target, pick)
        elif columnar:
            goal_case_columns(hist, hist_meta, index[-3], column_sums, clock, ct, lengths, meta, scratch[1], stats,
                              used, cfg.create_min_uses, sm, reach, cfg.goal_target, pick)
        elif approximate:
            goal_case_near(hist, hist_meta, ct, lengths, index, best_case, scratch[1], stats, used,
                           cfg.create_min_uses, sm, reach, cfg.goal_target, pick)
        else:
            goal_case_flat(sums[(clock[0] - 1) & 1], ct, lengths, meta, stats, used, cfg.create_min_uses, sm,
                           reach, cfg.goal_target, pick)
        sm = pick[1]
        best_case = np.int64(pick[2])
        best_p = np.int64(pick[3])
    poor_match = record_match(stats, used, best_case, sm, cfg.create_min_uses, cfg.create_after_update)

    # LEARN: decide if a new case should be created (section 2.4.4)
    if cfg.learning and poor_match:
        created = learn_new_case(cases, lengths, meta, stats, used, hist, hist_meta, best_case, cfg.replacement,
                                 cfg.create_copies_history)
        if created >= 0:
            best_case = created
            best_p = lengths[created] - 1  # its last association is the current situation (0 for a one-association case)
            fresh[created] = False
            if noted:
                note_change(index, created)
            out.created += 1

    # ADAPT: modify the current set of schema parameters (section 2.4.3)
    if best_case >= 0:
        adapt_schemas(cases, lengths, best_case, best_p, lo, hi, params)
    return best_case, best_p


@njit(cache=True)
def no_peer():
    """The ``peer`` of a system that carries no bandit state: empty arrays of its types."""
    return np.zeros((0, N_OUTPUTS)), np.zeros((0, 0, 2))


@njit(cache=True)
def run_world(obstacles, scene, settings, library, rng_state, trace, outcome):
    """``navigate`` with no bandit state (every kind but ``BANDIT``)."""
    return navigate(obstacles, scene, settings, library, no_peer(), rng_state, trace, outcome)


@njit(cache=True)
def navigate(obstacles, scene, settings, library, peer, rng_state, trace, outcome):
    """Simulate one world (Table 1's do ... while loop); write its results into
    ``outcome`` (an ``OUTCOME`` record) and return the steps taken.

    ``obstacles`` = (obs_x, obs_y, obs_r) [u]; ``scene`` a ``SCENE`` record and
    ``settings`` a ``SETTINGS`` record (``sins_cli.kernels.records``); ``library``
    the tuple ``LIBRARY_ARRAYS``: ``cases`` is a transposed view of ``ct``, the
    library's storage (float64[max_cases, 8, W], see ``sins_cli.model.library``),
    learning writes through ``cases`` and retrieval reads ``ct``; ``hist`` is the
    environment's history buffer (float64[max_size, 8]), reset here: each world
    starts a fresh experience. ``rng_state`` is int64[1] (``kernels.rng``).
    ``trace`` (float64[max_steps + 1, 6 or 8]: ``model.simulate.TRACE_COLUMNS``: x, y, the
    four parameters and, given 8 columns, SINS's case in use and its match position,
    -1 before the first retrieval) is filled when ``settings.tracing`` is set.
    ``peer`` = (arms, posterior), the bandit's state (``kernels.bandit``; ``no_peer()``
    for the other kinds).
    """
    obs_x, obs_y, obs_r = obstacles
    cases, ct, lengths, meta, stats, used, hist, index = library
    world = scene[0]
    cfg = settings[0]
    out = outcome[0]
    kind = cfg.kind
    interval = cfg.control_interval
    max_steps = cfg.max_steps
    tracing = cfg.tracing
    max_step = cfg.max_step
    margin = cfg.safety_margin
    sphere = cfg.sphere_of_influence
    sensor_range = cfg.sensor_range
    density_norm = cfg.density_norm
    collision_distance = cfg.collision_distance
    goal_radius = cfg.goal_radius
    width = world.width
    height = world.height
    goal = np.empty(2)
    goal[0] = world.goal[0]
    goal[1] = world.goal[1]
    lo = np.empty(N_OUTPUTS)
    hi = np.empty(N_OUTPUTS)
    params = np.empty(N_OUTPUTS)
    copy_params(cfg.params_lo, lo)
    copy_params(cfg.params_hi, hi)
    copy_params(cfg.initial_params, params)

    pos = np.empty(2)
    pos[0] = world.start[0]
    pos[1] = world.start[1]
    if kind == RANDOM:
        draw_random_params(lo, hi, rng_state, params)
    # the peers' own state for this world: LM's ring buffers, the bandit's (context, arm) and perception
    momentum = np.zeros((3, max(cfg.lm_window, 1)))
    played = np.zeros(2, dtype=np.int64)
    probe = (np.zeros((1, N_OUTPUTS * 2)), np.zeros(2, dtype=np.int64))
    if kind == BANDIT:
        start_world(peer, rng_state, params, played)
    noise_state = np.zeros(3)
    work = np.zeros(2)
    avoid = np.zeros(2)
    avoid_and_sense(pos[0], pos[1], obs_x, obs_y, obs_r, margin, sphere, sensor_range, collision_distance, avoid)
    hist_meta = np.zeros(2, dtype=np.int64)
    hist_meta[0] = hist.shape[0] - 1
    # the history goes on from the previous world where the library's meta carries it (meta[1:3] = head,
    # length; ``model.simulate`` gives it room); otherwise each world starts an empty one (D7, D14)
    keep_history = kind == SINS and cfg.history_across_worlds and meta.shape[0] >= 3
    if keep_history and meta[2] > 0:
        hist_meta[0] = meta[1]
        hist_meta[1] = meta[2]
    env = (hist, hist_meta)
    # retrieval's state (see retrieval.retrieve_best_case), fresh for each world; the indexed memory keeps no
    # per-case sums, only its leaves' (kernels.memory, D91)
    indexed = kind == SINS and cfg.memory == MEMORY_INDEXED
    sums, clock, scratch = new_retrieval_state(1 if indexed or cfg.memory == MEMORY_COLUMNAR else cases.shape[0],
                                               ct.shape[2])
    columnar = kind == SINS and cfg.memory == MEMORY_COLUMNAR  # its sums position by position (D97, D99)
    column_sums = new_column_sums(cases.shape[0] if columnar else 1, ct.shape[2])
    if columnar:
        prepare_columns(index[-3], ct, lengths, meta)
    if indexed:
        prepare_index(index, ct, lengths, meta)
    if kind == SINS and cfg.memory == MEMORY_APPROXIMATE:
        prepare_near(index[-2], index[-1], ct, lengths, meta)
    walk = new_walk(index[2].shape[0] if indexed else 1, ct.shape[2])
    retrieval = (sums, clock, scratch, np.ones(cases.shape[0], dtype=np.bool_), np.zeros(2, dtype=np.int64), walk,
                 np.zeros(4), column_sums)
    out.retrievals = 0
    out.created = 0
    out.reinforced = 0
    out.explored = 0
    out.extended = 0

    # int64, not the literal -1: a literal would compile sins_interval (and its callees) twice
    previous_case = np.int64(-1)
    # the random system's control intervals since its last draw (it draws every random_redraw of them; 0: never
    # again after the world's first draw, D20)
    since_draw = 0
    previous_p = np.int64(-1)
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
    # the case columns only when the buffer has them (a 6-column trace stays valid)
    trace_cases = tracing and trace.shape[1] >= 8
    if tracing:
        trace[0, 0] = pos[0]
        trace[0, 1] = pos[1]
        for k in range(4):
            trace[0, 2 + k] = params[k]
        if trace_cases:
            trace[0, 6] = -1.0
            trace[0, 7] = -1.0

    while steps < max_steps:
        # execute(): move the robot with the current schema parameters (section 2.2)
        moved = execute_step(pos, params, goal, obs_x, obs_y, obs_r, width, height, max_step, avoid, noise_state,
                             rng_state, work)
        steps += 1
        distance += moved
        # sense at the new position; its repulsion drives the next step
        hit, sensed = avoid_and_sense(pos[0], pos[1], obs_x, obs_y, obs_r, margin, sphere, sensor_range,
                                      collision_distance, avoid)
        if hit:
            collisions += 1
            interval_collisions += 1
        density_sum += min(1.0, sensed / density_norm)
        motion_sum += moved / max_step
        interval_steps += 1
        if tracing:
            trace[steps, 0] = pos[0]
            trace[steps, 1] = pos[1]
            for k in range(4):
                trace[steps, 2 + k] = params[k]
            if trace_cases:
                # the case (and position) whose recommendation set the parameters of this step
                trace[steps, 6] = previous_case
                trace[steps, 7] = previous_p
        goal_dist = math.hypot(goal[0] - pos[0], goal[1] - pos[1])
        if goal_dist <= goal_radius:
            solved = True
            break
        if kind == LM:
            record_cycle(momentum, steps - 1, moved, goal_dist,
                         affecting_obstacles(pos[0], pos[1], obs_x, obs_y, obs_r, margin, sphere))
        if interval_steps < interval:
            continue

        # end of control interval
        if kind == RANDOM:
            since_draw += 1
            if cfg.random_redraw > 0 and since_draw >= cfg.random_redraw:
                draw_random_params(lo, hi, rng_state, params)
                since_draw = 0
        elif kind == SINS:
            net = math.hypot(pos[0] - x0, pos[1] - y0)
            sensed_interval = (density_sum, motion_sum, net, goal_dist0 - goal_dist, interval_steps,
                               interval_collisions)
            previous_case, previous_p = sins_interval(cfg, library, env, retrieval, previous_case, previous_p,
                                                      sensed_interval, lo, hi, params, rng_state, out)
        elif kind == LM:
            momentum_interval(cfg, momentum, steps, max_step, rng_state, params)
        elif kind == BANDIT:
            net = math.hypot(pos[0] - x0, pos[1] - y0)
            sensed_interval = (density_sum, motion_sum, net, goal_dist0 - goal_dist, interval_steps,
                               interval_collisions)
            bandit_interval(cfg, peer, probe, sensed_interval, lo, hi, params, rng_state, played)
        density_sum = 0.0
        motion_sum = 0.0
        interval_collisions = 0
        interval_steps = 0
        x0 = pos[0]
        y0 = pos[1]
        goal_dist0 = goal_dist

    if keep_history:
        meta[1] = hist_meta[0]
        meta[2] = hist_meta[1]
    out.solved = solved
    out.steps = steps
    out.distance = distance
    out.collisions = collisions
    return steps
