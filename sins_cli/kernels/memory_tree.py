"""The approximate case memory's point tree (``kernels.memory_near``, docs/decisions.md D94): a k-d tree
over every case position.

Every case position C^n(q) is a point, keyed n * W + q (W the library's stored width). A build splits the
points at the median of the value of largest spread until a node holds at most ``LEAF`` points; each node
keeps the box of its points' values and its largest and smallest q. A box's distance to a vector (the
squared distances to its clamped values, summed in the order of ``retrieval._squared_distance``) is no
larger than any of its points', in floating point as in the reals (subtraction, squaring and addition of
non-negative numbers round monotonically). Between builds a changed point keeps its slot and its nodes'
boxes grow to hold it; a new point (a case extended or created) joins an overflow every search scans; a
point beyond its case's length (a case replaced) is skipped. The tree is rebuilt when it is missing, at a
world's start after as many case changes as it has points, or when the overflow is full.

The arrays (``records.NEAR_ARRAYS``, the tuple ``index[-2]`` of the library's index; ``new_near`` makes
them):

- ``meta`` int64[META]: [0] built, [1] points in the tree, [2] points in all (the rest is the overflow),
  [3] changes since the build, [4] nodes; for the search (``memory_near``): [5] searches, [6] matches
  computed, [7] positions measured, [8] nodes visited, [9, 10] the last choice (n, p), [11] the last
  search's neighbours
- ``slot_of`` int64[max_cases * W]: each position's slot (-1: none); ``key`` int64[P]: each slot's n * W + q
- ``pts`` float64[P, 8]: each slot's values (a copy of ``ct``); ``leaf_of`` int64[P]: its leaf (-1: overflow)
- ``nodes`` int64[NN, 5]: first and last slot + 1, the right child (-1 for a leaf; the left child is the
  next node), the largest and smallest position q it holds; ``parent`` int64[NN]; ``box`` float64[NN, 2, 8]
- ``perm`` int64[P], ``kscr`` int64[P], ``scr`` float64[P, 9]: the build's scratch; ``stack`` int64[STACK, 3]:
  the build's stack; ``nkey`` int64[NEIGHBOURS], ``nd`` float64[NEIGHBOURS]: a search's nearest
  slots and their squared distances; ``hkey`` int64[NN], ``hval`` float64[NN]: its heap of branches
- ``kcase``, ``kpos`` int64[P]: each slot's case n and position q (``key`` split, for the search's loops)
"""

import math

import numpy as np
from numba import njit

from sins_cli.kernels.perception import N_VALUES

LEAF = 8        # points per leaf after a build
OVERFLOW = 64   # new points a query scans in full before the tree is rebuilt
STACK = 128     # a query's stack (a build's depth is about log2(P / LEAF), far below)
META = 16
NEIGHBOURS = 256  # the most neighbours a search may take (``sins.memory_neighbours``)


def max_nodes(points: int) -> int:
    """Nodes a build may make: each leaf holds more than LEAF / 2 points."""
    return 2 * (points // (LEAF // 2) + 1) + 1


@njit(cache=True, _nrt=False, inline="always")
def point_distance(e, pts, s):
    """Squared distance of the values ``e`` to slot s, summed in the order of ``association_distance``."""
    x = e[0] - pts[s, 0]
    t = x * x
    x = e[1] - pts[s, 1]
    t += x * x
    x = e[2] - pts[s, 2]
    t += x * x
    x = e[3] - pts[s, 3]
    t += x * x
    x = e[4] - pts[s, 4]
    t += x * x
    x = e[5] - pts[s, 5]
    t += x * x
    x = e[6] - pts[s, 6]
    t += x * x
    x = e[7] - pts[s, 7]
    t += x * x
    return t


@njit(cache=True, _nrt=False, inline="always")
def box_distance(e, box, node):
    """Squared distance of ``e`` to a node's box, no larger than to any point of the box (module doc)."""
    s = 0.0
    for d in range(N_VALUES):
        g = e[d] - min(max(e[d], box[node, 0, d]), box[node, 1, d])
        s += g * g
    return s


@njit(cache=True, _nrt=False)
def _select(perm, pts, a, b, k, dim):
    """Reorder perm[a:b] so that perm[k] holds the point of rank k - a by value ``dim`` (ties by slot), the
    ones before it no larger, the ones after no smaller (Hoare's selection, in place)."""
    lo = a
    hi = b - 1
    while lo < hi:
        piv = perm[(lo + hi) // 2]
        pv = pts[piv, dim]
        i = lo
        j = hi
        while i <= j:
            while pts[perm[i], dim] < pv or (pts[perm[i], dim] == pv and perm[i] < piv):
                i += 1
            while pts[perm[j], dim] > pv or (pts[perm[j], dim] == pv and perm[j] > piv):
                j -= 1
            if i <= j:
                t = perm[i]
                perm[i] = perm[j]
                perm[j] = t
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            return


@njit(cache=True, _nrt=False)
def _node_box(box, nodes, node, pts, perm, a, b):
    """The box of perm[a:b] into ``box[node]``, its largest q into ``nodes[node, 3]``; returns the value of
    largest spread to split (ties: the lowest)."""
    qlo = math.inf
    qhi = -math.inf
    for k in range(a, b):
        qlo = min(qlo, pts[perm[k], N_VALUES])
        qhi = max(qhi, pts[perm[k], N_VALUES])
    nodes[node, 3] = np.int64(qhi)
    nodes[node, 4] = np.int64(qlo)
    dim = 0
    spread = -1.0
    for d in range(N_VALUES):
        lo = math.inf
        hi = -math.inf
        for k in range(a, b):
            v = pts[perm[k], d]
            lo = min(lo, v)
            hi = max(hi, v)
        box[node, 0, d] = lo
        box[node, 1, d] = hi
        if hi - lo > spread:
            spread = hi - lo
            dim = d
    return dim


@njit(cache=True, _nrt=False)
def build_tree(index, ct, lengths, meta):
    """Every position of the library's cases into the tree, in slots 0..P-1 in tree order (module doc)."""
    near = index
    imeta, slot_of, key, pts, leaf_of, nodes, parent, box, perm, kscr, scr, stack = index[:12]
    width = ct.shape[2]
    for k in range(slot_of.shape[0]):
        slot_of[k] = -1
    total = 0
    for n in range(meta[0]):
        for q in range(lengths[n]):
            for d in range(N_VALUES):
                scr[total, d] = ct[n, d, q]
            scr[total, N_VALUES] = q
            kscr[total] = n * width + q
            perm[total] = total
            total += 1
    count = 0
    top = 0
    if total > 0:
        stack[0, 0] = 0
        stack[0, 1] = total
        stack[0, 2] = -1
        top = 1
    while top > 0:
        top -= 1
        a = stack[top, 0]
        b = stack[top, 1]
        par = stack[top, 2]
        node = count
        count += 1
        parent[node] = par
        if par >= 0 and node != par + 1:
            nodes[par, 2] = node  # the right child: the left one is always the next node
        nodes[node, 0] = a
        nodes[node, 1] = b
        nodes[node, 2] = -1
        dim = _node_box(box, nodes, node, scr, perm, a, b)
        if b - a <= LEAF:
            for k in range(a, b):
                leaf_of[k] = node
            continue
        mid = (a + b) // 2
        _select(perm, scr, a, b, mid, dim)
        stack[top, 0] = mid  # the right half waits; the left one is split first, as the next node
        stack[top, 1] = b
        stack[top, 2] = node
        stack[top + 1, 0] = a
        stack[top + 1, 1] = mid
        stack[top + 1, 2] = node
        top += 2
    for k in range(total):
        s = perm[k]
        for d in range(N_VALUES):
            pts[k, d] = scr[s, d]
        key[k] = kscr[s]
        near[16][k] = kscr[s] // width
        near[17][k] = kscr[s] % width
        slot_of[kscr[s]] = k
    imeta[0] = 1
    imeta[1] = total
    imeta[2] = total
    imeta[3] = 0
    imeta[4] = count


@njit(cache=True, _nrt=False)
def update_point(index, ct, n, q):
    """Position q of case n after a change: its slot's values copied again and its nodes' boxes grown to
    hold them, or a new slot in the overflow. Returns False when the overflow is full (rebuild)."""
    imeta, slot_of, key, pts, leaf_of, _, parent, box = index[:8]
    width = ct.shape[2]
    s = slot_of[n * width + q]
    if s < 0:
        s = imeta[2]
        if s - imeta[1] >= OVERFLOW or s >= key.shape[0]:
            return False
        imeta[2] = s + 1
        slot_of[n * width + q] = s
        key[s] = n * width + q
        index[16][s] = n
        index[17][s] = q
        leaf_of[s] = -1
    for d in range(N_VALUES):
        pts[s, d] = ct[n, d, q]
    node = leaf_of[s]
    while node >= 0:
        for d in range(N_VALUES):
            v = pts[s, d]
            if v < box[node, 0, d]:
                box[node, 0, d] = v
            if v > box[node, 1, d]:
                box[node, 1, d] = v
        node = parent[node]
    return True


def new_near(max_cases: int, width: int) -> tuple:
    """The approximate memory's arrays, not yet built, for a library of ``max_cases`` cases of ``width``
    stored positions."""
    pts = max_cases * width
    nn = max_nodes(pts)
    return (np.zeros(META, dtype=np.int64), np.full(pts, -1, dtype=np.int64), np.zeros(pts, dtype=np.int64),
            np.zeros((pts, N_VALUES)), np.zeros(pts, dtype=np.int64), np.zeros((nn, 5), dtype=np.int64),
            np.zeros(nn, dtype=np.int64), np.zeros((nn, 2, N_VALUES)), np.zeros(pts, dtype=np.int64),
            np.zeros(pts, dtype=np.int64), np.zeros((pts, N_VALUES + 1)), np.zeros((STACK, 3), dtype=np.int64),
            np.zeros(NEIGHBOURS, dtype=np.int64), np.zeros(NEIGHBOURS), np.zeros(nn, dtype=np.int64), np.zeros(nn),
            np.zeros(pts, dtype=np.int64), np.zeros(pts, dtype=np.int64))


@njit(cache=True, _nrt=False)
def prepare_near(near, changed, ct, lengths, meta):
    """At a world's start: (re)build the tree when it is not built or when its cases changed as many times
    as it has points (its boxes have grown loose)."""
    imeta = near[0]
    if imeta[0] == 0 or imeta[3] >= max(imeta[1], 64):
        build_tree(near, ct, lengths, meta)
        changed[0] = 0


@njit(cache=True, _nrt=False)
def near_changes(near, changed, ct, lengths, meta):
    """The cases changed since the last search (``memory.note_change``'s list ``changed``): their points
    moved or added; a full overflow (or more changes than the list holds) rebuilds the tree."""
    rebuild = changed[0] > changed.shape[0] - 1
    if not rebuild:
        for k in range(changed[0]):
            n = changed[1 + k]
            for q in range(lengths[n]):
                if not update_point(near, ct, n, q):
                    rebuild = True
                    break
            if rebuild:
                break
            near[0][3] += 1
    changed[0] = 0
    if rebuild:
        build_tree(near, ct, lengths, meta)
