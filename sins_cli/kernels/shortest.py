"""The true shortest collision-free path from start to goal (beyond the paper).

The paper's "optimal distance" is the Euclidean start-goal distance, which
ignores the obstacles. This module computes the length of the shortest path of
a point robot from the start to the goal that stays inside the world rectangle
[0, width] x [0, height] and out of the interior of every circular obstacle
(radius r, the obstacle itself: the safety margin is a soft repulsion, D1, not a
wall). Obstacles may overlap (D16).

Method (exact, up to floating point): the shortest path among disks in a convex
region is made of straight segments tangent to the disks and arcs of the disks'
boundaries (it bends only where the free space is reflex, which is on a circle;
a wall point, a notch where two circles cross or a circle meets a wall has a free
angle of at most 180 degrees and is never a bend). So it is a shortest path in
the *tangent visibility graph*:

- nodes: the start, the goal and the tangent points of every candidate segment;
- segment edges: start-goal, start/goal to each circle (2 tangents each) and the
  4 bitangents of every pair of circles (2 outer when neither contains the
  other, 2 inner when they are disjoint); a segment is kept when its ends lie in
  the rectangle and no disk's interior meets it;
- arc edges: on each circle, between angularly consecutive nodes (both ways
  round), kept when the arc is not covered by another disk nor outside the
  rectangle (the blocked part of each circle is a union of angular intervals,
  one per overlapping disk and one per wall it crosses).

Every edge is a collision-free piece, so every graph path is feasible, and the
optimum is a graph path; Dijkstra (binary heap) gives its length. A goal the
graph cannot reach (enclosed by overlapping obstacles or by obstacles and walls)
has distance ``inf``. Cost: O(n^2) candidate segments, each checked against n
disks, so O(n^3) time for n obstacles; a straight start-goal segment that is free
returns at once. Memory: candidates are made in blocks of at most 4n and only
the free ones are kept, the blocked arcs are packed (one value per wall or overlap
met), so memory grows with the graph's size, not with n^2 dense arrays; the
graph's worst case (every candidate free) is ``shortest_memory_bound(n)``, which
``world.shortest_max_obstacles`` keeps in bounds (D42). Tolerances: a segment may
touch a disk within ``DIST_TOL`` [u] and angles are compared within ``ANGLE_TOL``
[rad].

The free-space geometry (blocked arcs, free segments) is
``sins_cli.kernels.visibility``; this module builds the graph and searches it.
Every kernel is a numba ``njit`` function; ``shortest_path.py_func`` is its
plain-Python twin (a test checks they agree).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sins_cli.kernels.arrays import grown_rows, stable_order
from sins_cli.kernels.visibility import (  # noqa: F401 - the geometry, re-exported for tests and callers
    ANGLE_TOL,
    DIST_TOL,
    TWO_PI,
    arc_free,
    arc_free_in,
    blocked_intervals,
    blocked_intervals_sparse,
    grown,
    in_rectangle,
    point_blocked,
    point_blocked_in,
    segment_free,
    wrap_angle,
)

START = -1  # node "circle" index of the start
GOAL = -2   # and of the goal

# bytes per kept candidate segment in the worst case: two nodes (x, y, angle, circle: 32 each)
# and three edges (itself and up to two arcs: u, v, kind, length: 32 each), both doubled for the
# arrays' growth; each edge twice in the adjacency (24 each) and in the heap (16 each); each
# node's Dijkstra and sorting arrays (41)
BYTES_PER_SEGMENT = 2 * (2 * 32) + 2 * (3 * 32) + 3 * (2 * 24 + 2 * 16) + 2 * 41
BYTES_PER_INTERVAL = 16  # a blocked arc: its start and its span


def candidate_segments(n: int) -> int:
    """The candidate segments of n obstacles: 2 tangents from each of the start and the goal
    to each circle, 4 bitangents per pair of circles."""
    return 4 * n + 2 * n * max(n - 1, 0)


def shortest_memory_bound(n: int) -> int:
    """The most memory ``shortest_path`` can use for n obstacles [bytes]: every candidate
    segment free and every pair of circles overlapping (far more than a real world needs:
    1,000 scattered small disks use about 20 MB of the bound's 1.3 GB)."""
    return BYTES_PER_SEGMENT * candidate_segments(n) + BYTES_PER_INTERVAL * (4 * n + n * max(n - 1, 0)) + 64 * n


@njit(cache=True)
def _heap_push(keys, items, size, key, item):
    i = size
    keys[i] = key
    items[i] = item
    while i > 0:
        parent = (i - 1) // 2
        if keys[parent] <= keys[i]:
            break
        keys[parent], keys[i] = keys[i], keys[parent]
        items[parent], items[i] = items[i], items[parent]
        i = parent
    return size + 1


@njit(cache=True)
def _heap_pop(keys, items, size):
    """Remove the smallest entry; returns (key, item, new size)."""
    key = keys[0]
    item = items[0]
    size -= 1
    keys[0] = keys[size]
    items[0] = items[size]
    i = 0
    while True:
        left = 2 * i + 1
        if left >= size:
            break
        child = left
        if left + 1 < size and keys[left + 1] < keys[left]:
            child = left + 1
        if keys[i] <= keys[child]:
            break
        keys[child], keys[i] = keys[i], keys[child]
        items[child], items[i] = items[i], items[child]
        i = child
    return key, item, size


@njit(cache=True)
def _keep_free(seg, segc, ns, obs_x, obs_y, obs_r, width, height, offsets, starts, widths, full,
               node_f, node_c, nn, edge_i, edge_w, ne):
    """Add the free ones of the ``ns`` candidate segments ``seg`` (ax, ay, ta, bx, by, tb) on
    circles ``segc`` (ca, cb; -1 the start, -2 the goal) to the graph, in order: a segment is
    free when its ends are in the rectangle and on free parts of their circles and it meets no
    disk's interior; each end on a circle becomes a node. Returns the graph's arrays (grown
    when full) and counts."""
    for s in range(ns):
        ok = True
        for end in range(2):
            c = segc[s, end]
            if c >= 0:
                if not in_rectangle(seg[s, 3 * end], seg[s, 3 * end + 1], width, height) or point_blocked_in(
                        seg[s, 3 * end + 2], starts, widths, offsets[c], offsets[c + 1], full[c]):
                    ok = False
                    break
        if not ok:
            continue
        if not segment_free(seg[s, 0], seg[s, 1], seg[s, 3], seg[s, 4], segc[s, 0], segc[s, 1], obs_x, obs_y,
                            obs_r):
            continue
        if nn + 2 > node_c.shape[0]:
            node_f = grown_rows(node_f, 2 * (nn + 2))
            node_c = grown(node_c, 2 * (nn + 2))
        if ne == edge_w.shape[0]:
            edge_i = grown_rows(edge_i, 2 * ne)
            edge_w = grown(edge_w, 2 * ne)
        for end in range(2):
            c = segc[s, end]
            if c == START:
                edge_i[ne, end] = 0
            elif c == GOAL:
                edge_i[ne, end] = 1
            else:
                node_f[nn, 0] = seg[s, 3 * end]
                node_f[nn, 1] = seg[s, 3 * end + 1]
                node_f[nn, 2] = seg[s, 3 * end + 2]
                node_c[nn] = c
                edge_i[ne, end] = nn
                nn += 1
        edge_i[ne, 2] = 0
        edge_w[ne] = math.hypot(seg[s, 3] - seg[s, 0], seg[s, 4] - seg[s, 1])
        ne += 1
    return node_f, node_c, nn, edge_i, edge_w, ne


@njit(cache=True)
def shortest_path(obs_x, obs_y, obs_r, sx, sy, gx, gy, width, height):
    """The shortest collision-free path from (sx, sy) to (gx, gy) [u].

    Returns (length, path): ``path`` is float64[k, 4], one row per graph node on
    the path from start to goal: x, y, the circle it lies on (-1 start, -2 goal)
    and how it was reached from the row before (0 a straight segment, +1 a CCW
    arc, -1 a CW arc of that circle). Length ``inf`` and an empty path when the
    goal cannot be reached (or the start or goal is not in the free space).
    """
    n = obs_x.shape[0]
    empty = np.zeros((0, 4))
    # the start and the goal must be free
    if not (in_rectangle(sx, sy, width, height) and in_rectangle(gx, gy, width, height)):
        return math.inf, empty
    for k in range(n):
        if math.hypot(sx - obs_x[k], sy - obs_y[k]) < obs_r[k] - DIST_TOL:
            return math.inf, empty
        if math.hypot(gx - obs_x[k], gy - obs_y[k]) < obs_r[k] - DIST_TOL:
            return math.inf, empty
    direct = math.hypot(gx - sx, gy - sy)
    if segment_free(sx, sy, gx, gy, np.int64(-1), np.int64(-1), obs_x, obs_y, obs_r):
        path = np.zeros((2, 4))
        path[0, 0] = sx
        path[0, 1] = sy
        path[0, 2] = START
        path[1, 0] = gx
        path[1, 1] = gy
        path[1, 2] = GOAL
        return direct, path

    offsets, starts, widths, full = blocked_intervals_sparse(obs_x, obs_y, obs_r, width, height)

    # the graph, grown as free segments are found: nodes (x, y, angle) on circle node_c
    # (0 = start, 1 = goal), edges (u, v, kind: 0 segment, 1 CCW arc from u to v) of length edge_w
    cap = 64 + 8 * n
    node_f = np.zeros((cap, 3))
    node_c = np.zeros(cap, dtype=np.int64)
    node_f[0, 0] = sx
    node_f[0, 1] = sy
    node_c[0] = START
    node_f[1, 0] = gx
    node_f[1, 1] = gy
    node_c[1] = GOAL
    nn = np.int64(2)  # int64 counters, not literals: each literal type would compile _keep_free again
    edge_i = np.zeros((cap, 3), dtype=np.int64)
    edge_w = np.zeros(cap)
    ne = np.int64(0)
    # candidate segments (ax, ay, ta, bx, by, tb) on circles (ca, cb), in blocks of at most 4n
    # (the tangents from the start and the goal, then each circle's bitangents with the later
    # ones) whose free ones are kept after each block: the dense version's order, in O(n) memory
    seg = np.zeros((4 * n, 6))
    segc = np.zeros((4 * n, 2), dtype=np.int64)
    ns = np.int64(0)
    for i in range(n):
        if full[i]:
            continue
        cx = obs_x[i]
        cy = obs_y[i]
        r = obs_r[i]
        for e in range(2):  # tangents from the start (e = 0) and the goal (e = 1)
            px = sx if e == 0 else gx
            py = sy if e == 0 else gy
            d = math.hypot(px - cx, py - cy)
            if d <= r:
                continue
            base = math.atan2(py - cy, px - cx)
            a = math.acos(r / d)
            for sgn in (-1.0, 1.0):
                t = wrap_angle(base + sgn * a)
                seg[ns, 0] = px
                seg[ns, 1] = py
                seg[ns, 2] = 0.0
                seg[ns, 3] = cx + r * math.cos(t)
                seg[ns, 4] = cy + r * math.sin(t)
                seg[ns, 5] = t
                segc[ns, 0] = START if e == 0 else GOAL
                segc[ns, 1] = i
                ns += 1
    node_f, node_c, nn, edge_i, edge_w, ne = _keep_free(seg, segc, ns, obs_x, obs_y, obs_r, width, height, offsets,
                                                        starts, widths, full, node_f, node_c, nn, edge_i, edge_w, ne)
    for i in range(n):
        if full[i]:
            continue
        ns = np.int64(0)
        for j in range(i + 1, n):
            if full[j]:
                continue
            dx = obs_x[j] - obs_x[i]
            dy = obs_y[j] - obs_y[i]
            d = math.sqrt(dx * dx + dy * dy)
            ri = obs_r[i]
            rj = obs_r[j]
            base = math.atan2(dy, dx)
            for inner in range(2):
                if inner == 0:
                    if d <= abs(ri - rj):
                        continue
                    a = math.acos((ri - rj) / d)
                    shift = 0.0
                else:
                    if d <= ri + rj:
                        continue
                    a = math.acos((ri + rj) / d)
                    shift = math.pi
                for sgn in (-1.0, 1.0):
                    ti = wrap_angle(base + sgn * a)
                    tj = wrap_angle(base + sgn * a + shift)
                    seg[ns, 0] = obs_x[i] + ri * math.cos(ti)
                    seg[ns, 1] = obs_y[i] + ri * math.sin(ti)
                    seg[ns, 2] = ti
                    seg[ns, 3] = obs_x[j] + rj * math.cos(tj)
                    seg[ns, 4] = obs_y[j] + rj * math.sin(tj)
                    seg[ns, 5] = tj
                    segc[ns, 0] = i
                    segc[ns, 1] = j
                    ns += 1
        node_f, node_c, nn, edge_i, edge_w, ne = _keep_free(seg, segc, ns, obs_x, obs_y, obs_r, width, height,
                                                            offsets, starts, widths, full, node_f, node_c, nn,
                                                            edge_i, edge_w, ne)
    node_x = node_f[:nn, 0]
    node_y = node_f[:nn, 1]
    node_t = node_f[:nn, 2]

    # arcs between angularly consecutive nodes of each circle (sorted by circle, then angle)
    key = np.zeros(nn)
    for v in range(nn):
        key[v] = node_c[v] * 8.0 + node_t[v]
    order = stable_order(key)
    g0 = 0
    while g0 < nn:
        c = node_c[order[g0]]
        g1 = g0
        while g1 < nn and node_c[order[g1]] == c:
            g1 += 1
        m = g1 - g0
        if c >= 0 and m >= 2:
            for q in range(m):
                a = order[g0 + q]
                b = order[g0 + (q + 1) % m]
                span = wrap_angle(node_t[b] - node_t[a])
                if arc_free_in(node_t[a], span, starts, widths, offsets[c], offsets[c + 1], full[c]):
                    if ne == edge_w.shape[0]:
                        edge_i = grown_rows(edge_i, 2 * ne)
                        edge_w = grown(edge_w, 2 * ne)
                    edge_i[ne, 0] = a
                    edge_i[ne, 1] = b
                    edge_i[ne, 2] = 1
                    edge_w[ne] = obs_r[c] * span
                    ne += 1
        g0 = g1
    eu = edge_i[:ne, 0]
    ev = edge_i[:ne, 1]
    ek = edge_i[:ne, 2]
    ew = edge_w[:ne]

    # adjacency (both directions), then Dijkstra from the start
    deg = np.zeros(nn + 1, dtype=np.int64)
    for e in range(ne):
        deg[eu[e] + 1] += 1
        deg[ev[e] + 1] += 1
    for v in range(nn):
        deg[v + 1] += deg[v]
    fill = deg[:nn].copy()
    adj_to = np.zeros(2 * ne, dtype=np.int64)
    adj_w = np.zeros(2 * ne)
    adj_sign = np.zeros(2 * ne, dtype=np.int64)
    for e in range(ne):
        u = eu[e]
        v = ev[e]
        adj_to[fill[u]] = v
        adj_w[fill[u]] = ew[e]
        adj_sign[fill[u]] = ek[e]
        fill[u] += 1
        adj_to[fill[v]] = u
        adj_w[fill[v]] = ew[e]
        adj_sign[fill[v]] = -ek[e]
        fill[v] += 1
    dist = np.full(nn, math.inf)
    prev = np.full(nn, -1, dtype=np.int64)
    prev_sign = np.zeros(nn, dtype=np.int64)
    done = np.zeros(nn, dtype=np.bool_)
    hkeys = np.zeros(2 * ne + 1)
    hitems = np.zeros(2 * ne + 1, dtype=np.int64)
    size = _heap_push(hkeys, hitems, np.int64(0), 0.0, np.int64(0))
    dist[0] = 0.0
    while size > 0:
        du, u, size = _heap_pop(hkeys, hitems, size)
        if done[u]:
            continue
        done[u] = True
        if u == 1:
            break
        for q in range(deg[u], deg[u + 1]):
            v = adj_to[q]
            nd = du + adj_w[q]
            if nd < dist[v]:
                dist[v] = nd
                prev[v] = u
                prev_sign[v] = adj_sign[q]
                size = _heap_push(hkeys, hitems, size, nd, v)
    if not done[1]:
        return math.inf, empty
    k = 1
    v = 1
    while v != 0:
        v = prev[v]
        k += 1
    path = np.zeros((k, 4))
    v = 1
    for q in range(k - 1, -1, -1):
        path[q, 0] = node_x[v]
        path[q, 1] = node_y[v]
        path[q, 2] = node_c[v]
        path[q, 3] = prev_sign[v]
        v = prev[v]
    return dist[1], path


@njit(cache=True)
def shortest_distance(obs_x, obs_y, obs_r, sx, sy, gx, gy, width, height):
    """Only the length of ``shortest_path`` [u] (``inf`` when unreachable)."""
    d, _ = shortest_path(obs_x, obs_y, obs_r, sx, sy, gx, gy, width, height)
    return d


# --- plain-Python helpers ------------------------------------------------------------------------

def shortest_of_world(world) -> float:
    """The shortest collision-free start-goal distance of a ``World`` [u]."""
    return float(shortest_distance(world.obs_x, world.obs_y, world.obs_r, float(world.start[0]),
                                   float(world.start[1]), float(world.goal[0]), float(world.goal[1]),
                                   float(world.width), float(world.height)))


def polyline(world, path: np.ndarray, points_per_radian: float = 12.0) -> np.ndarray:
    """The shortest path as an (m, 2) polyline, arcs drawn as short chords (for figures)."""
    if path.shape[0] == 0:
        return np.zeros((0, 2))
    pts = [path[0, :2]]
    for q in range(1, path.shape[0]):
        c, sign = int(path[q, 2]), int(path[q, 3])
        if sign != 0 and c >= 0 and int(path[q - 1, 2]) == c:
            cx, cy, r = world.obs_x[c], world.obs_y[c], world.obs_r[c]
            a0 = math.atan2(path[q - 1, 1] - cy, path[q - 1, 0] - cx)
            a1 = math.atan2(path[q, 1] - cy, path[q, 0] - cx)
            span = (a1 - a0) % TWO_PI if sign > 0 else -((a0 - a1) % TWO_PI)
            k = max(2, int(math.ceil(abs(span) * points_per_radian)) + 1)
            for t in np.linspace(0.0, 1.0, k)[1:]:
                pts.append(np.array([cx + r * math.cos(a0 + t * span), cy + r * math.sin(a0 + t * span)]))
        else:
            pts.append(path[q, :2])
    return np.array(pts)


def path_of_world(world) -> tuple[float, np.ndarray]:
    """(length, polyline) of the shortest path of a ``World``."""
    d, path = shortest_path(world.obs_x, world.obs_y, world.obs_r, float(world.start[0]), float(world.start[1]),
                            float(world.goal[0]), float(world.goal[1]), float(world.width), float(world.height))
    return float(d), polyline(world, path)
