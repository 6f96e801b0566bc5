"""A case memory without the upper bound on cases: the paper's future work (section 4; docs/decisions.md D91).

The paper bounds max-cases because retrieve_best_case (section 2.4.2) scans every case at every
position. Here the cases are grouped into leaves (a k-d split of each case's mean association, at most
``LEAF`` cases each), and each leaf keeps, for every position q, the box [lo, hi] of its cases' values
C(q). A leaf's bound at p sums the squared distances of E(i) to its box at p - i in the order
``similarity_sum`` sums a case's pairs, so it is no larger than the sum of any of its cases at p, in
floating point as in the reals: each term is smaller or equal and rounding is monotone (D91). Retrieval
visits only the leaves whose bound can reach the best SM found so far and computes those cases' sums in
``similarity_sum``'s order (``case_sum``), so it returns exactly the flat scan's (n_best, p_best) and SM,
ties included (lowest n, then lowest p). The leaves' bounds follow the history incrementally as the flat
sums do (D15); a leaf whose cases changed is made tight again and recomputed. Cost: every leaf's bound and
the sums of the cases of the leaves visited, about a third on learned libraries (``memory_curve``, D91).

The index (``records.INDEX_ARRAYS``) lives with the library across the worlds of a sequence; it is never
saved, and is rebuilt from the cases when it is missing, after as many case changes as there are cases,
or when the library has doubled since the build (``prepare_index``, at a world's start):

- ``meta``    int64[8]: leaves, built (0/1), case changes since the build, cases at the build; then
  counters for the benchmark: searches, leaves visited, leaves there were, cases visited
- ``leaf_of`` int64[max_cases]: each case's leaf (-1: none yet)
- ``members`` int64[max_leaves, CAP], ``count`` int64[max_leaves]: each leaf's cases
- ``maxlen``  int64[max_leaves]: its longest case
- ``lo``, ``hi`` float64[max_leaves, 8, W]: its boxes, value d of position q at [l, d, q]
- ``order``, ``feat``, ``ranges``: the build's scratch (int64[max_cases], float64[max_cases, 8],
  int64[max_leaves * 2 + 2, 2])
- ``columns``, ``near``: the columnar and approximate memories' arrays (``memory_columns``, D97; ``memory_tree``,
  D94), built only when that memory is used
- ``changed`` int64[CHANGED + 1]: the cases changed since the last search, their count first (kept
  across worlds: a world's last interval may change a case; either memory reads it)

A world's search state (``new_walk``): the leaves' bound sums (two buffers used in turn, as retrieval's
sums), their fresh flags, each leaf's least bound and whether this search visited it.
"""

import math

import numpy as np
from numba import njit

from sins_cli.kernels.memory_columns import new_columns
from sins_cli.kernels.memory_tree import new_near
from sins_cli.kernels.perception import N_VALUES, history_row
from sins_cli.kernels.retrieval import SKIP_SLACK, _row_values
from sins_cli.kernels.codes import MEMORY_APPROXIMATE, MEMORY_COLUMNAR, MEMORY_FLAT, MEMORY_INDEXED  # noqa: F401

LEAF = 8         # cases per leaf after a build (4 visits fewer cases but computes twice the bounds)
CAP = 2 * LEAF   # a leaf takes new cases up to this many; beyond, the index is rebuilt
CHANGED = 8      # cases changed between two searches the index records (learning changes at most 2)


def max_leaves(max_cases: int) -> int:
    """Leaves an index may hold: a build leaves more than LEAF / 2 cases in each leaf but one."""
    return max_cases // (LEAF // 2) + 2


def new_index(max_cases: int, width: int) -> tuple:
    """An index not yet built (``records.INDEX_ARRAYS``) for a library of ``max_cases`` cases of ``width``
    stored positions."""
    nl = max_leaves(max_cases)
    return (np.zeros(8, dtype=np.int64), np.full(max_cases, -1, dtype=np.int64),
            np.zeros((nl, CAP), dtype=np.int64), np.zeros(nl, dtype=np.int64), np.zeros(nl, dtype=np.int64),
            np.zeros((nl, N_VALUES, width)), np.zeros((nl, N_VALUES, width)),
            np.zeros(max_cases, dtype=np.int64), np.zeros((max_cases, N_VALUES)),
            np.zeros((2 * nl + 2, 2), dtype=np.int64), new_columns(max_cases, width), new_near(max_cases, width), np.zeros(CHANGED + 1, dtype=np.int64))


@njit(cache=True)
def new_walk(n_leaves, width):
    """A world's search state over an index of ``n_leaves`` leaves: (bound sums float64[2, n_leaves, W + 1],
    fresh flags, least bounds, visited flags)."""
    return (np.zeros((2, n_leaves, width + 1)), np.zeros(n_leaves, dtype=np.bool_), np.zeros(n_leaves),
            np.zeros(n_leaves, dtype=np.bool_))


@njit(cache=True, _nrt=False)
def note_change(index, n):
    """Record in the index that case n changed (learning or creation); past CHANGED changes the next search
    rebuilds the index."""
    changed = index[-1]
    k = changed[0]
    if k < CHANGED:
        changed[1 + k] = n
    changed[0] = k + 1


# --- the leaves ----------------------------------------------------------------------------------------

@njit(cache=True, _nrt=False)
def tighten_leaf(index, ct, lengths, leaf):
    """The boxes of one leaf, exactly its cases' smallest and largest value at every position."""
    _, _, members, count, maxlen, lo, hi = index[:7]
    longest = 0
    for k in range(count[leaf]):
        longest = max(longest, lengths[members[leaf, k]])
    maxlen[leaf] = longest
    for d in range(N_VALUES):
        for q in range(longest):
            lo[leaf, d, q] = math.inf
            hi[leaf, d, q] = -math.inf
    for k in range(count[leaf]):
        n = members[leaf, k]
        for d in range(N_VALUES):
            for q in range(lengths[n]):
                v = ct[n, d, q]
                if v < lo[leaf, d, q]:
                    lo[leaf, d, q] = v
                if v > hi[leaf, d, q]:
                    hi[leaf, d, q] = v


@njit(cache=True, _nrt=False)
def _before(feat, dim, a, b):
    """The build's order: case a before case b by their mean value ``dim``, then by index (a total order)."""
    fa = feat[a, dim]
    fb = feat[b, dim]
    return fa < fb or (fa == fb and a < b)


@njit(cache=True, _nrt=False)
def _sift(order, start, root, end, feat, dim):
    while True:
        child = 2 * root + 1
        if child >= end:
            return
        if child + 1 < end and _before(feat, dim, order[start + child], order[start + child + 1]):
            child += 1
        if _before(feat, dim, order[start + root], order[start + child]):
            t = order[start + root]
            order[start + root] = order[start + child]
            order[start + child] = t
            root = child
        else:
            return


@njit(cache=True, _nrt=False)
def _sort_range(order, a, b, feat, dim):
    """Heap sort of order[a:b] by ``_before``, in place (no allocation)."""
    m = b - a
    for root in range(m // 2 - 1, -1, -1):
        _sift(order, a, root, m, feat, dim)
    for end in range(m - 1, 0, -1):
        t = order[a]
        order[a] = order[a + end]
        order[a + end] = t
        _sift(order, a, 0, end, feat, dim)


@njit(cache=True, _nrt=False)
def build_index(index, ct, lengths, meta):
    """Group the library's cases into leaves: split the cases at the median of the mean value with the
    largest spread (ties: the lowest value index) until a group has at most LEAF cases; then make each
    leaf's boxes tight."""
    imeta, leaf_of, members, count, maxlen, lo, hi, order, feat, ranges = index[:10]
    n_cases = meta[0]
    for n in range(n_cases):
        length = lengths[n]
        for d in range(N_VALUES):
            s = 0.0
            for q in range(length):
                s += ct[n, d, q]
            feat[n, d] = s / length
        order[n] = n
    for n in range(n_cases, leaf_of.shape[0]):
        leaf_of[n] = -1
    leaves = 0
    top = 0
    if n_cases > 0:
        ranges[0, 0] = 0
        ranges[0, 1] = n_cases
        top = 1
    while top > 0:
        top -= 1
        a = ranges[top, 0]
        b = ranges[top, 1]
        if b - a <= LEAF:
            count[leaves] = b - a
            for k in range(b - a):
                members[leaves, k] = order[a + k]
                leaf_of[order[a + k]] = leaves
            tighten_leaf(index, ct, lengths, leaves)
            leaves += 1
            continue
        dim = 0
        spread = -1.0
        for d in range(N_VALUES):
            mn = math.inf
            mx = -math.inf
            for k in range(a, b):
                v = feat[order[k], d]
                mn = min(mn, v)
                mx = max(mx, v)
            if mx - mn > spread:
                spread = mx - mn
                dim = d
        _sort_range(order, a, b, feat, dim)
        mid = (a + b) // 2
        ranges[top, 0] = mid  # the upper half waits; the lower one is split first
        ranges[top, 1] = b
        ranges[top + 1, 0] = a
        ranges[top + 1, 1] = mid
        top += 2
    imeta[0] = leaves
    imeta[1] = 1
    imeta[2] = 0
    imeta[3] = n_cases
    index[-1][0] = 0  # the changes noted before (``changed``, the last array) are in the leaves now


@njit(cache=True, _nrt=False)
def _box_distance0(index, leaf, ct, n):
    """Squared distance of case n's first association to the leaf's box at position 0."""
    lo = index[5]
    hi = index[6]
    s = 0.0
    for d in range(N_VALUES):
        e = ct[n, d, 0]
        g = e - min(max(e, lo[leaf, d, 0]), hi[leaf, d, 0])
        s += g * g
    return s


@njit(cache=True, _nrt=False)
def insert_case(index, ct, lengths, n):
    """Put a new case in the leaf whose first box is nearest its first association, among the leaves with
    room (ties: the lowest leaf); returns the leaf, or -1 when no leaf has room."""
    imeta, leaf_of, members, count = index[:4]
    best = -1
    best_d = math.inf
    for leaf in range(imeta[0]):
        if count[leaf] >= CAP:
            continue
        d = _box_distance0(index, leaf, ct, n)
        if d < best_d:
            best_d = d
            best = leaf
    if best < 0:
        return -1
    members[best, count[best]] = n
    count[best] += 1
    leaf_of[n] = best
    tighten_leaf(index, ct, lengths, best)
    return best


@njit(cache=True, _nrt=False)
def prepare_index(index, ct, lengths, meta):
    """At a world's start: (re)build the index when it is not built, when its cases changed as many times as
    there are cases, or when the library has doubled since the build (D91)."""
    imeta = index[0]
    n = meta[0]
    if imeta[1] == 0 or imeta[2] >= max(n, LEAF) or n >= 2 * max(imeta[3], LEAF):
        build_index(index, ct, lengths, meta)


@njit(cache=True, _nrt=False)
def apply_changes(index, walk, ct, lengths, meta):
    """The cases changed since the last search: new ones placed in a leaf, their leaves made tight again and
    their bounds recomputed; a leaf with no room (or too many changes) rebuilds the index."""
    imeta, leaf_of, changed = index[0], index[1], index[-1]
    fresh = walk[1]
    rebuild = changed[0] > CHANGED
    if not rebuild:
        for k in range(changed[0]):
            n = changed[1 + k]
            leaf = leaf_of[n]
            if leaf < 0:
                leaf = insert_case(index, ct, lengths, n)
                if leaf < 0:
                    rebuild = True
                    break
            else:
                tighten_leaf(index, ct, lengths, leaf)
            fresh[leaf] = False
            imeta[2] += 1
    changed[0] = 0
    if rebuild:
        build_index(index, ct, lengths, meta)
        for leaf in range(fresh.shape[0]):
            fresh[leaf] = False


# --- the search ----------------------------------------------------------------------------------------

@njit(cache=True, _nrt=False, inline="always")
def _box_columns(a, leaf):
    return (a[leaf, 0], a[leaf, 1], a[leaf, 2], a[leaf, 3], a[leaf, 4], a[leaf, 5], a[leaf, 6], a[leaf, 7])


@njit(cache=True, _nrt=False, inline="always")
def _box_distance(e, lo, hi, q):
    """Squared distance of the values ``e`` to the box at position q, summed over the 8 values in the order of
    ``retrieval._squared_distance``; each term is at most that of any point of the box (D91)."""
    g = e[0] - min(max(e[0], lo[0][q]), hi[0][q])
    s = g * g
    g = e[1] - min(max(e[1], lo[1][q]), hi[1][q])
    s += g * g
    g = e[2] - min(max(e[2], lo[2][q]), hi[2][q])
    s += g * g
    g = e[3] - min(max(e[3], lo[3][q]), hi[3][q])
    s += g * g
    g = e[4] - min(max(e[4], lo[4][q]), hi[4][q])
    s += g * g
    g = e[5] - min(max(e[5], lo[5][q]), hi[5][q])
    s += g * g
    g = e[6] - min(max(e[6], lo[6][q]), hi[6][q])
    s += g * g
    g = e[7] - min(max(e[7], lo[7][q]), hi[7][q])
    s += g * g
    return s


@njit(cache=True, _nrt=False)
def leaf_bounds(hist, hist_meta, index, walk, clock):
    """Every leaf's bound sums at this interval (column p + 1 bounds (p + 1) SM of its cases at p) and its
    least bound over p, divided by p + 1; a fresh leaf shifts its sums one interval as ``shift_row`` does,
    any other is recomputed as ``recompute_row`` sums (D15)."""
    imeta, _, _, _, maxlen, lo, hi = index[:7]
    sums, fresh, least, _ = walk
    cur = clock[0] & 1
    clock[0] += 1
    old = sums[1 - cur]
    new = sums[cur]
    head = hist_meta[0]
    cap = hist.shape[0]
    e0 = _row_values(hist, head)
    for leaf in range(imeta[0]):
        length = maxlen[leaf]
        lo_c = _box_columns(lo, leaf)
        hi_c = _box_columns(hi, leaf)
        dst = new[leaf]
        if fresh[leaf]:
            src = old[leaf]
            for p in range(length):
                dst[p + 1] = src[p] + _box_distance(e0, lo_c, hi_c, p)
        else:
            for p in range(length):
                dst[p + 1] = 0.0
            top = min(length - 1, hist_meta[1] - 1)
            row = history_row(hist, hist_meta, top)
            for i in range(top, -1, -1):
                e = _row_values(hist, row)
                for q in range(length - i):
                    dst[i + q + 1] += _box_distance(e, lo_c, hi_c, q)
                row += 1
                if row == cap:
                    row = 0
            fresh[leaf] = True
        m = math.inf
        for p in range(length):
            v = dst[p + 1] / (p + 1.0)
            m = v if v < m else m
        least[leaf] = m
    return cur


@njit(cache=True, _nrt=False)
def case_sum(hist, hist_meta, ct, n, p, limit):
    """(p + 1) SM(E, C^n, p) summed as ``similarity_sum`` sums it (the same value, bit for bit), or inf as
    soon as the partial sum exceeds ``limit``: the terms are not negative, so the sum would too."""
    cap = hist.shape[0]
    top = min(p, hist_meta[1] - 1)
    row = hist_meta[0] - top
    if row < 0:
        row += cap
    s = 0.0
    for i in range(top, -1, -1):
        q = p - i
        x = hist[row, 0] - ct[n, 0, q]
        t = x * x
        x = hist[row, 1] - ct[n, 1, q]
        t += x * x
        x = hist[row, 2] - ct[n, 2, q]
        t += x * x
        x = hist[row, 3] - ct[n, 3, q]
        t += x * x
        x = hist[row, 4] - ct[n, 4, q]
        t += x * x
        x = hist[row, 5] - ct[n, 5, q]
        t += x * x
        x = hist[row, 6] - ct[n, 6, q]
        t += x * x
        x = hist[row, 7] - ct[n, 7, q]
        t += x * x
        s += t
        if s > limit:
            return math.inf
        row += 1
        if row == cap:
            row = 0
    return s


@njit(cache=True, _nrt=False)
def _visit_leaf(hist, hist_meta, ct, lengths, index, leaf, found):
    """Exact SM of every case of one leaf at every position where it can reach the best so far, computed as
    the flat scan computes it; keeps in ``found`` = (best SM, n, p) the least, ties to the lowest n, then
    the lowest p."""
    members, count = index[2], index[3]
    for k in range(count[leaf]):
        n = members[leaf, k]
        for p in range(lengths[n]):
            best = found[0]
            v = case_sum(hist, hist_meta, ct, n, p, best * SKIP_SLACK * (p + 1.0))
            if v == math.inf:
                continue
            sm = v / (p + 1.0)
            if sm < best or (sm == best and (n < found[1] or (n == found[1] and p < found[2]))):
                found[0] = sm
                found[1] = n
                found[2] = p


@njit(cache=True, _nrt=False)
def retrieve_indexed(hist, hist_meta, ct, lengths, meta, index, walk, clock, found, out):
    """retrieve_best_case (section 2.4.2) over the index: the (n_best, p_best) minimising SM(E, C^n, p), ties
    to the lowest n, then the lowest p, as the flat scan (``retrieval.retrieve_best_case``) returns it.
    Applies the changes noted since the last search, updates the leaves' bounds, then visits the leaves
    in the order of their least bounds while one can reach the best SM found. ``found`` is float64[3] (or
    longer). Writes (n_best, p_best) into ``out``; returns the best SM (inf with no case)."""
    apply_changes(index, walk, ct, lengths, meta)
    leaf_bounds(hist, hist_meta, index, walk, clock)
    least, seen = walk[2], walk[3]
    imeta = index[0]
    n_leaves = imeta[0]
    found[0] = math.inf
    found[1] = -1.0
    found[2] = -1.0
    imeta[4] += 1
    imeta[6] += n_leaves
    for leaf in range(n_leaves):
        seen[leaf] = False
    # the leaves in the order of their bounds, while a bound can reach the best found: the fewest visits
    while True:
        nxt = -1
        m = math.inf
        for leaf in range(n_leaves):
            if not seen[leaf] and least[leaf] < m:
                m = least[leaf]
                nxt = leaf
        if nxt < 0 or not m <= found[0] * SKIP_SLACK:
            break
        seen[nxt] = True
        _visit_leaf(hist, hist_meta, ct, lengths, index, nxt, found)
        imeta[5] += 1
        imeta[7] += index[3][nxt]
    out[0] = np.int64(found[1])
    out[1] = np.int64(found[2])
    return found[0]
