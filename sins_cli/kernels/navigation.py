"""The navigation module (section 2.2): three motor schemas and one robot step.

AVOID-STATIC-OBSTACLE, MOVE-TO-GOAL and NOISE each produce a velocity vector;
their gain-weighted sum is clipped to the robot's maximum step (AuRA, Arkin 1989).
The schema shapes follow the same lab's MissionLab/TeamBots code, as recorded in
``docs/decisions.md`` (D1-D4). Units: world units [u] and steps.

Obstacles are three arrays (``obs_x``, ``obs_y``, ``obs_r``) [u]; the robot is a
point. Every kernel is a numba ``njit`` function with a ``.py_func`` twin.
"""

import math

from numba import njit

from sins_cli.kernels.rng import next_uniform

# "Infinite" repulsion inside radius + safety margin (MissionLab uses a very large
# constant); it only has to dominate every other term before the clip to max step.
INFINITE_REPULSION = 1.0e6


@njit(cache=True, _nrt=False)
def repulsion_magnitude(d, radius, safety_margin, sphere_of_influence):
    """AVOID-STATIC-OBSTACLE's magnitude for one obstacle at centre distance d:
    ``INFINITE_REPULSION`` for d <= r + m, ``(S - (d - r - m)) / S`` for
    r + m < d <= r + m + S, 0 beyond (D1)."""
    inner = radius + safety_margin
    if d > inner + sphere_of_influence:
        return 0.0
    if d <= inner:
        return INFINITE_REPULSION
    return (sphere_of_influence - (d - inner)) / sphere_of_influence


@njit(cache=True, _nrt=False)
def avoid_static_obstacle(px, py, obs_x, obs_y, obs_r, safety_margin, sphere_of_influence, out):
    """AVOID-STATIC-OBSTACLE before its gain: the summed repulsion of all
    obstacles (``repulsion_magnitude`` each), directed away from each centre.
    Writes the vector into ``out[0:2]``. (The control loop computes it together
    with the obstacle sensors in ``avoid_and_sense``.)"""
    avoid_and_sense(px, py, obs_x, obs_y, obs_r, safety_margin, sphere_of_influence, 0.0, safety_margin, out)


@njit(cache=True, _nrt=False)
def move_to_goal(px, py, gx, gy, out):
    """MOVE-TO-GOAL before its gain: the unit vector from the robot to the goal."""
    dx = gx - px
    dy = gy - py
    d = math.sqrt(dx * dx + dy * dy)
    if d > 0.0:
        out[0] = dx / d
        out[1] = dy / d
    else:
        out[0] = 0.0
        out[1] = 0.0


@njit(cache=True, _nrt=False)
def noise(noise_state, persistence, rng_state, out):
    """NOISE before its gain: a unit vector in a random direction, held for
    ``persistence`` steps [steps, integer >= 1].

    ``noise_state`` is float64[3]: (x, y, steps left). A new direction is drawn
    when no steps are left.
    """
    if noise_state[2] <= 0.0:
        angle = 2.0 * math.pi * next_uniform(rng_state)
        noise_state[0] = math.cos(angle)
        noise_state[1] = math.sin(angle)
        noise_state[2] = persistence
    noise_state[2] -= 1.0
    out[0] = noise_state[0]
    out[1] = noise_state[1]


@njit(cache=True, _nrt=False)
def clip_to_max_step(vx, vy, max_step, out):
    """Clip the resultant velocity to the robot's maximum step [u/step]."""
    mag = math.sqrt(vx * vx + vy * vy)
    if mag > max_step:
        vx = vx * max_step / mag
        vy = vy * max_step / mag
    out[0] = vx
    out[1] = vy


@njit(cache=True, _nrt=False)
def inside_any_obstacle(px, py, obs_x, obs_y, obs_r):
    """True when the point lies strictly inside an obstacle."""
    for i in range(obs_x.shape[0]):
        dx = px - obs_x[i]
        dy = py - obs_y[i]
        if dx * dx + dy * dy < obs_r[i] * obs_r[i]:
            return True
    return False


@njit(cache=True, _nrt=False)
def sense_obstacles(px, py, obs_x, obs_y, obs_r, collision_distance, sensor_range):
    """(virtual collision, obstacles sensed) at the robot's position.

    A virtual collision is the robot within radius + ``collision_distance`` of
    some obstacle's centre (counted once per step, D5; the collision distance is
    the safety margin unless ``robot.collision_distance`` sets it, D28); an
    obstacle is sensed when its surface is within ``sensor_range`` [u].
    """
    collision = False
    sensed = 0
    for i in range(obs_x.shape[0]):
        dx = px - obs_x[i]
        dy = py - obs_y[i]
        d = math.sqrt(dx * dx + dy * dy)
        if d <= obs_r[i] + collision_distance:
            collision = True
        if d - obs_r[i] <= sensor_range:
            sensed += 1
    return collision, sensed


@njit(cache=True, _nrt=False)
def avoid_and_sense(px, py, obs_x, obs_y, obs_r, safety_margin, sphere_of_influence, sensor_range,
                    collision_distance, out):
    """``avoid_static_obstacle`` and ``sense_obstacles`` at one position in one pass
    over the obstacles (one square root each): writes the repulsion into ``out``
    and returns (virtual collision, obstacles sensed). Same arithmetic, same results."""
    vx = 0.0
    vy = 0.0
    collision = False
    sensed = 0
    reach = max(max(safety_margin + sphere_of_influence, sensor_range), collision_distance)
    for i in range(obs_x.shape[0]):
        dx = px - obs_x[i]
        dy = py - obs_y[i]
        d2 = dx * dx + dy * dy
        # an obstacle certainly beyond every range adds nothing: skip its square root
        # (the 1e-9 slack keeps the skip exact under rounding)
        far = (obs_r[i] + reach) * (1.0 + 1e-9)
        if d2 > far * far:
            continue
        d = math.sqrt(d2)
        if d <= obs_r[i] + collision_distance:
            collision = True
        if d - obs_r[i] <= sensor_range:
            sensed += 1
        mag = repulsion_magnitude(d, obs_r[i], safety_margin, sphere_of_influence)
        if mag == 0.0:
            continue
        if d > 0.0:
            vx += mag * dx / d
            vy += mag * dy / d
        else:
            vx += mag
    out[0] = vx
    out[1] = vy
    return collision, sensed


@njit(cache=True, _nrt=False)
def execute_step(pos, params, goal, obs_x, obs_y, obs_r, width, height, max_step, avoid, noise_state,
                 rng_state, work):
    """Move the robot one step with schema parameters ``params`` and return the
    distance moved [u].

    ``params`` = (Obstacle-Gain, Goal-Gain, Noise-Gain, Noise-Persistence);
    ``avoid`` is AVOID-STATIC-OBSTACLE's vector at the current position (before
    its gain). The resultant is clipped to ``max_step``; a move that would leave
    the world is clamped to its border, and one that would end inside an
    obstacle is halved up to four times, then refused (D4), so the robot never
    ends a step inside an obstacle or outside the world. ``work`` is float64[2].
    """
    px = pos[0]
    py = pos[1]
    vx = params[0] * avoid[0]
    vy = params[0] * avoid[1]
    move_to_goal(px, py, goal[0], goal[1], work)
    vx += params[1] * work[0]
    vy += params[1] * work[1]
    persistence = max(1.0, math.floor(params[3] + 0.5))
    noise(noise_state, persistence, rng_state, work)
    vx += params[2] * work[0]
    vy += params[2] * work[1]
    clip_to_max_step(vx, vy, max_step, work)
    sx = work[0]
    sy = work[1]
    for _ in range(5):
        nx = min(max(px + sx, 0.0), width)
        ny = min(max(py + sy, 0.0), height)
        if not inside_any_obstacle(nx, ny, obs_x, obs_y, obs_r):
            pos[0] = nx
            pos[1] = ny
            mx = nx - px
            my = ny - py
            return math.sqrt(mx * mx + my * my)
        sx *= 0.5
        sy *= 0.5
    return 0.0
