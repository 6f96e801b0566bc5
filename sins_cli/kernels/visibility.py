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

from numba import njit

TWO_PI = 2.0 * math.pi
ANGLE_TOL = 1e-9
DIST_TOL = 1e-9


@njit(cache=True)
def wrap_angle(a):
    """``a`` taken into [0, 2 pi)."""
    a = a % TWO_PI
    if a >= TWO_PI:
        a = 0.0
    return a


@njit(cache=True)
def blocked_intervals(obs_x, obs_y, obs_r, width, height, starts, widths, counts, full):
    """The blocked part of each obstacle's circle, as CCW angular intervals.

    Interval k of circle i starts at ``starts[i, k]`` and spans ``widths[i, k]``
    [rad]; ``counts[i]`` intervals; ``full[i]`` when the whole circle is blocked
    (inside another disk or outside the rectangle). Arrays are sized [n, n + 4].
    """
    n = obs_x.shape[0]
    for i in range(n):
        cx = obs_x[i]
        cy = obs_y[i]
        r = obs_r[i]
        k = 0
        full[i] = False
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
                full[i] = True
            elif u < 1.0:
                h = math.acos(u)
                starts[i, k] = wrap_angle(c - h)
                widths[i, k] = 2.0 * h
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
                full[i] = True  # circle i inside disk j
                continue
            cosv = (d * d + r * r - rj * rj) / (2.0 * d * r)
            cosv = min(1.0, max(-1.0, cosv))
            h = math.acos(cosv)
            starts[i, k] = wrap_angle(math.atan2(dy, dx) - h)
            widths[i, k] = 2.0 * h
            k += 1
        counts[i] = k


@njit(cache=True)
def point_blocked(i, t, starts, widths, counts, full):
    """Is the point at angle ``t`` on circle i strictly inside a blocked interval?"""
    if full[i]:
        return True
    for k in range(counts[i]):
        o = wrap_angle(t - starts[i, k])
        if ANGLE_TOL < o < widths[i, k] - ANGLE_TOL:
            return True
    return False


@njit(cache=True)
def arc_free(i, a, span, starts, widths, counts, full):
    """Is the CCW arc of circle i from angle ``a`` over ``span`` [rad] free?"""
    if full[i]:
        return False
    if span <= ANGLE_TOL:
        return True
    for k in range(counts[i]):
        w = widths[i, k]
        if w <= ANGLE_TOL:
            continue
        o = wrap_angle(starts[i, k] - a)
        if o < span - ANGLE_TOL:
            return False  # the interval starts inside the arc
        if o + w > TWO_PI + ANGLE_TOL:
            return False  # it starts after the arc's end and wraps round into it
    return True


@njit(cache=True)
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


@njit(cache=True)
def in_rectangle(x, y, width, height):
    return -DIST_TOL <= x <= width + DIST_TOL and -DIST_TOL <= y <= height + DIST_TOL
