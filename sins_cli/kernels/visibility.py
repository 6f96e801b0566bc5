"""Free space among circular obstacles: the pieces of the tangent visibility graph.

Which parts of each obstacle's circle are blocked (by another disk or by a wall of
the world rectangle), whether an arc of a circle or a straight segment is free, and
whether a point is in the rectangle. ``sins_cli.kernels.shortest`` builds the graph
from these and searches it; its docstring gives the method. Tolerances: a segment
may touch a disk within ``DIST_TOL`` [u] and angles are compared within
``ANGLE_TOL`` [rad]. Every kernel is a numba ``njit`` function with a ``.py_func`` twin.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

TWO_PI = 2.0 * math.pi
ANGLE_TOL = 1e-9
DIST_TOL = 1e-9


@njit(cache=True, _nrt=False)
def wrap_angle(a):
    """``a`` taken into [0, 2 pi)."""
    a = a % TWO_PI
    if a >= TWO_PI:
        a = 0.0
    return a


@njit(cache=True)
def circle_blocked(i, obs_x, obs_y, obs_r, width, height, starts, widths):
    """The blocked part of obstacle i's circle, as CCW angular intervals.

    Writes interval k's start to ``starts[k]`` and its span to ``widths[k]`` [rad] (both
    sized at least n + 4: one interval per wall and per other disk at most); returns (the
    number of intervals, whether the whole circle is blocked: inside another disk or
    outside the rectangle).
    """
    n = obs_x.shape[0]
    cx = obs_x[i]
    cy = obs_y[i]
    r = obs_r[i]
    k = 0
    full = False
    for w in range(4):
        if w == 0:
            u = cx / r
            c = math.pi
        elif w == 1:
            u = (width - cx) / r
            c = 0.0
        elif w == 2:
            u = cy / r
            c = 1.5 * math.pi
        else:
            u = (height - cy) / r
            c = 0.5 * math.pi
        if u <= -1.0:
            full = True
        elif u < 1.0:
            h = math.acos(u)
            starts[k] = wrap_angle(c - h)
            widths[k] = 2.0 * h
            k += 1
    for j in range(n):
        if j == i:
            continue
        dx = obs_x[j] - cx
        dy = obs_y[j] - cy
        d = math.sqrt(dx * dx + dy * dy)
        rj = obs_r[j]
        if d >= r + rj:
            continue
        if d + rj <= r + DIST_TOL:
            continue  # disk j inside disk i (or the same disk): circle i is untouched
        if d + r <= rj + DIST_TOL:
            full = True  # circle i inside disk j
            continue
        cosv = (d * d + r * r - rj * rj) / (2.0 * d * r)
        cosv = min(1.0, max(-1.0, cosv))
        h = math.acos(cosv)
        starts[k] = wrap_angle(math.atan2(dy, dx) - h)
        widths[k] = 2.0 * h
        k += 1
    return k, full


@njit(cache=True)
def blocked_intervals(obs_x, obs_y, obs_r, width, height, starts, widths, counts, full):
    """``circle_blocked`` of every obstacle, into dense arrays: interval k of circle i starts
    at ``starts[i, k]`` and spans ``widths[i, k]`` [rad]; ``counts[i]`` intervals; ``full[i]``
    when the whole circle is blocked. Arrays are sized [n, n + 4] (n^2 memory: for small
    worlds and tests; ``shortest_path`` uses ``blocked_intervals_sparse``)."""
    for i in range(obs_x.shape[0]):
        counts[i], full[i] = circle_blocked(i, obs_x, obs_y, obs_r, width, height, starts[i], widths[i])


@njit(cache=True)
def blocked_intervals_sparse(obs_x, obs_y, obs_r, width, height):
    """``circle_blocked`` of every obstacle, packed: circle i's intervals are
    ``starts[offsets[i]:offsets[i + 1]]`` and ``widths[...]``; returns (offsets, starts,
    widths, full). Memory: n + 4 scratch values and one value per wall or overlap met."""
    n = obs_x.shape[0]
    s_buf = np.zeros(n + 4)
    w_buf = np.zeros(n + 4)
    offsets = np.zeros(n + 1, dtype=np.int64)
    full = np.zeros(n, dtype=np.bool_)
    starts = np.zeros(4 * n + 4)
    widths = np.zeros(4 * n + 4)
    total = 0
    for i in range(n):
        k, full[i] = circle_blocked(i, obs_x, obs_y, obs_r, width, height, s_buf, w_buf)
        if total + k > starts.shape[0]:
            starts = grown(starts, 2 * (total + k))
            widths = grown(widths, 2 * (total + k))
        for q in range(k):  # loops, not slice assignments: these compile in a fraction of the time
            starts[total + q] = s_buf[q]
            widths[total + q] = w_buf[q]
        total += k
        offsets[i + 1] = total
    return offsets, starts, widths, full


@njit(cache=True)
def grown(a, capacity):
    """A copy of the 1-D array ``a`` with room for ``capacity`` entries (the first len(a) kept)."""
    out = np.zeros(capacity, dtype=a.dtype)
    for i in range(a.shape[0]):
        out[i] = a[i]
    return out


@njit(cache=True, _nrt=False)
def point_blocked_in(t, starts, widths, lo, hi, full):
    """Is the point at angle ``t`` on a circle strictly inside one of its blocked intervals
    ``starts[lo:hi]``, ``widths[lo:hi]`` (``full``: the whole circle is blocked)? Indices, not a
    slice: a view per call would cost the shortest path a fifth of its time (D27)."""
    if full:
        return True
    for k in range(lo, hi):
        o = wrap_angle(t - starts[k])
        if ANGLE_TOL < o < widths[k] - ANGLE_TOL:
            return True
    return False


@njit(cache=True, _nrt=False)
def arc_free_in(a, span, starts, widths, lo, hi, full):
    """Is the CCW arc from angle ``a`` over ``span`` [rad] free of a circle's blocked intervals
    ``starts[lo:hi]``, ``widths[lo:hi]`` (``full``: the whole circle is blocked)?"""
    if full:
        return False
    if span <= ANGLE_TOL:
        return True
    for k in range(lo, hi):
        w = widths[k]
        if w <= ANGLE_TOL:
            continue
        o = wrap_angle(starts[k] - a)
        if o < span - ANGLE_TOL:
            return False  # the interval starts inside the arc
        if o + w > TWO_PI + ANGLE_TOL:
            return False  # it starts after the arc's end and wraps round into it
    return True


@njit(cache=True)
def point_blocked(i, t, starts, widths, counts, full):
    """Is the point at angle ``t`` on circle i strictly inside a blocked interval (dense arrays)?"""
    return point_blocked_in(t, starts[i], widths[i], 0, counts[i], full[i])


@njit(cache=True)
def arc_free(i, a, span, starts, widths, counts, full):
    """Is the CCW arc of circle i from angle ``a`` over ``span`` [rad] free (dense arrays)?"""
    return arc_free_in(a, span, starts[i], widths[i], 0, counts[i], full[i])


@njit(cache=True, _nrt=False)
def segment_free(ax, ay, bx, by, ia, ib, obs_x, obs_y, obs_r):
    """Does the segment miss the interior of every disk but ia and ib (its tangent disks)?"""
    ex = bx - ax
    ey = by - ay
    ll = ex * ex + ey * ey
    for k in range(obs_x.shape[0]):
        if k == ia or k == ib:
            continue
        px = obs_x[k] - ax
        py = obs_y[k] - ay
        s = 0.0
        if ll > 0.0:
            s = (px * ex + py * ey) / ll
            s = min(1.0, max(0.0, s))
        qx = px - s * ex
        qy = py - s * ey
        if math.sqrt(qx * qx + qy * qy) < obs_r[k] - DIST_TOL:
            return False
    return True


@njit(cache=True, _nrt=False)
def in_rectangle(x, y, width, height):
    return -DIST_TOL <= x <= width + DIST_TOL and -DIST_TOL <= y <= height + DIST_TOL
