"""Random worlds (section 3.1) in numba: ``model.world.generate_world``, draw for draw.

``generate_world`` draws from ``numpy.random.Generator(PCG64(seed))``; these kernels draw the
same doubles from ``kernels.seeds`` (PCG64 in numba) and do the same arithmetic, so a
sequence's worlds come out bit-identical in one call instead of one Python loop each. Every
``rng.uniform(low, high)`` is ``low + (high - low) * next_double`` (numpy's ``random_uniform``)
and every ``math.hypot`` is CPython's (``py_hypot``: ``vector_norm`` of Python 3.10-3.11,
which rounds differently from the C library's ``hypot``). A test checks both against Python
on random worlds.
"""

import math

import numpy as np
from numba import njit

from sins_cli.kernels.seeds import next_double

_T27 = 134217729.0  # 2 ** 27 + 1, Veltkamp's split
_DBL_MIN = 2.2250738585072014e-308

# generate_worlds' status per world
OK = 0
NO_START_GOAL = 1  # no start and goal fit (ValueError in generate_world)
FULL = 2           # more obstacles than the arrays hold (cannot happen within obstacle_bound)


@njit(cache=True, _nrt=False)
def py_hypot(a, b):
    """``math.hypot(a, b)`` exactly as CPython 3.10-3.11 computes it (for finite a, b)."""
    x0 = abs(a)
    x1 = abs(b)
    mx = x0 if x0 > x1 else x1
    if math.isinf(mx):
        return mx
    if math.isnan(x0) or math.isnan(x1):
        return math.nan
    if mx == 0.0:
        return mx
    _, max_e = math.frexp(mx)
    csum = 1.0
    frac1 = 0.0
    frac2 = 0.0
    frac3 = 0.0
    if max_e < -1023:  # subnormal: divide by the largest instead of scaling
        for x in (x0 / mx, x1 / mx):
            x = x * x
            oldcsum = csum
            csum += x
            frac1 += (oldcsum - csum) + x
        return mx * math.sqrt(csum - 1.0 + frac1)
    scale = math.ldexp(1.0, -max_e)
    for v in (x0, x1):
        x = v * scale
        t = x * _T27
        hi = t - (t - x)
        lo = x - hi
        x = hi * hi
        oldcsum = csum
        csum += x
        frac1 += (oldcsum - csum) + x
        x = 2.0 * hi * lo
        oldcsum = csum
        csum += x
        frac2 += (oldcsum - csum) + x
        frac3 += lo * lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
    x = h
    t = x * _T27
    hi = t - (t - x)
    lo = x - hi
    x = -hi * hi
    oldcsum = csum
    csum += x
    frac1 += (oldcsum - csum) + x
    x = -2.0 * hi * lo
    oldcsum = csum
    csum += x
    frac2 += (oldcsum - csum) + x
    x = -lo * lo
    oldcsum = csum
    csum += x
    frac3 += (oldcsum - csum) + x
    x = csum - 1.0 + (frac1 + frac2 + frac3)
    return (h + x / (2.0 * h)) / scale


@njit(cache=True, _nrt=False, inline="always")
def _uniform(state, low, high):
    return low + (high - low) * next_double(state)


@njit(cache=True, _nrt=False)
def place_start_goal(state, width, height, distance, border, start, goal):
    """``world.place_start_goal``: writes start and goal, returns False when none fit."""
    for _ in range(1000):
        angle = _uniform(state, 0.0, 2.0 * math.pi)
        hx = 0.5 * distance * math.cos(angle)
        hy = 0.5 * distance * math.sin(angle)
        lo_x = border + abs(hx)
        hi_x = width - border - abs(hx)
        lo_y = border + abs(hy)
        hi_y = height - border - abs(hy)
        if lo_x <= hi_x and lo_y <= hi_y:
            cx = _uniform(state, lo_x, hi_x)
            cy = _uniform(state, lo_y, hi_y)
            start[0] = cx - hx
            start[1] = cy - hy
            goal[0] = cx + hx
            goal[1] = cy + hy
            return True
    return False


@njit(cache=True, _nrt=False)
def place_obstacles(state, width, height, start, goal, target, clearance, radius_min, radius_max, max_attempts,
                    allow_overlap, xs, ys, rs):
    """``generate_world``'s obstacle loop into ``xs, ys, rs`` (their capacity the most it may
    place); returns (obstacles placed, their summed area), or (-1, area) when they do not fit."""
    n = 0
    area = 0.0
    failures = 0
    capacity = xs.shape[0]
    while area < target and failures < max_attempts:
        r = _uniform(state, radius_min, radius_max)
        x = _uniform(state, 0.0, width)
        y = _uniform(state, 0.0, height)
        ok = (py_hypot(x - start[0], y - start[1]) >= r + clearance
              and py_hypot(x - goal[0], y - goal[1]) >= r + clearance)
        if ok and not allow_overlap:
            for j in range(n):
                if py_hypot(x - xs[j], y - ys[j]) < r + rs[j]:
                    ok = False
                    break
        if not ok:
            failures += 1
            continue
        if n == capacity:
            return -1, area
        xs[n] = x
        ys[n] = y
        rs[n] = r
        n += 1
        area += math.pi * r * r
    return n, area


@njit(cache=True)
def generate_worlds(pcg_states, width, height, distance, border, target, clearance, radius_min, radius_max,
                    max_attempts, allow_overlap, capacity, starts, goals, areas, status):
    """The worlds of ``pcg_states`` (uint64[n, 4], each a fresh ``PCG64(SeedSequence(ws))``, consumed):
    writes starts, goals (float64[n, 2]), areas and status (``OK``, ``NO_START_GOAL``, ``FULL``) and
    returns (offsets int64[n + 1], obs_x, obs_y, obs_r), world i's obstacles at offsets[i]:offsets[i + 1].
    ``capacity``: the most obstacles one world may have (``world.obstacle_bound``)."""
    n = pcg_states.shape[0]
    xs = np.empty(capacity)
    ys = np.empty(capacity)
    rs = np.empty(capacity)
    offsets = np.zeros(n + 1, dtype=np.int64)
    size = max(16, n * min(capacity, 32))
    obs_x = np.empty(size)
    obs_y = np.empty(size)
    obs_r = np.empty(size)
    total = np.int64(0)  # not a literal: _grown compiles once
    for i in range(n):
        state = pcg_states[i]
        count = 0
        areas[i] = 0.0
        if not place_start_goal(state, width, height, distance, border, starts[i], goals[i]):
            status[i] = NO_START_GOAL
        else:
            count, areas[i] = place_obstacles(state, width, height, starts[i], goals[i], target, clearance,
                                              radius_min, radius_max, max_attempts, allow_overlap, xs, ys, rs)
            if count < 0:
                status[i] = FULL
                count = 0
            else:
                status[i] = OK
        if total + count > obs_x.shape[0]:
            grown = max(2 * obs_x.shape[0], total + count)
            obs_x = _grown(obs_x, total, grown)
            obs_y = _grown(obs_y, total, grown)
            obs_r = _grown(obs_r, total, grown)
        for j in range(count):
            obs_x[total + j] = xs[j]
            obs_y[total + j] = ys[j]
            obs_r[total + j] = rs[j]
        total += count
        offsets[i + 1] = total
    return offsets, obs_x[:total].copy(), obs_y[:total].copy(), obs_r[:total].copy()


@njit(cache=True)
def _grown(a, used, size):
    out = np.empty(size)
    for i in range(used):  # a loop, not a slice assignment: it compiles in a fraction of the time
        out[i] = a[i]
    return out


@njit(cache=True)
def optimal_distances(starts, goals):
    """``World.optimal_distance`` of each world: ``math.hypot`` of goal - start [u]."""
    out = np.empty(starts.shape[0])
    for i in range(starts.shape[0]):
        out[i] = py_hypot(goals[i, 0] - starts[i, 0], goals[i, 1] - starts[i, 1])
    return out
