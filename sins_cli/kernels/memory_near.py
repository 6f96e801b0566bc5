"""An approximate case memory (``sins.memory=approximate``): the paper's future work (section 4), faster
than exact retrieval and not exact (docs/decisions.md D94).

The exact indexed memory (``kernels.memory``, D91) cannot prune enough on learned libraries. This one
computes the exact SM, as ``similarity_sum`` sums it, of only these matches: (0, 0), last search's choice
one position on (the sequence followed one interval further), and the matches (n, q) aligned so that E(0)
pairs with one of the ``NEIGHBOURS_TAKEN`` case positions C^n(q) nearest E(0) among the points of the
first ``sins.memory_leaves`` leaves of the point tree (``memory_tree``) in the order of their boxes' distance
to E(0) (best bin first: a descent always enters the nearer child and keeps the other in a heap; it stops
early once no box left is nearer than the k-th neighbour found, so with enough leaves the neighbours are the
exact ones). The best of these matches is returned (ties: the lowest n, then the lowest p). With every leaf
and no more positions than neighbours taken, every match is computed and the flat scan's case and SM are
returned (a test checks it); otherwise it may be worse, by an error ``sins bench``'s ``memory_curve`` measures (how often another case, the SM's excess,
and the runs' steps, solved worlds and collisions; D94). Goal-directed selection (D90) chooses among the
cases of these matches (``selection.goal_case_near``).
"""

import math

import numpy as np
from numba import njit

from sins_cli.kernels.memory import case_sum
from sins_cli.kernels.memory_tree import box_distance, near_changes, point_distance
from sins_cli.kernels.retrieval import SKIP_SLACK, _row_values


@njit(cache=True, _nrt=False)
def _consider(hist, hist_meta, ct, near, n, p, found):
    """The exact SM of match (n, p) (``memory.case_sum``) against ``found`` = (best SM, n, p): the least
    wins, ties to the lowest n, then the lowest p."""
    near[0][6] += 1
    best = found[0]
    v = case_sum(hist, hist_meta, ct, n, p, best * SKIP_SLACK * (p + 1.0))
    if v == math.inf:
        return
    sm = v / (p + 1.0)
    if sm < best or (sm == best and (n < found[1] or (n == found[1] and p < found[2]))):
        found[0] = sm
        found[1] = n
        found[2] = p


NEIGHBOURS_TAKEN = 32  # the positions nearest E(0) whose aligned matches a search computes (D94)


@njit(cache=True, _nrt=False, inline="always")
def _offer(near, k, d, count, k_max):
    """Slot k at squared distance d into the sorted neighbours (the farthest dropped when full)."""
    nkey, nd = near[12], near[13]
    j = min(count, k_max - 1)
    while j > 0 and nd[j - 1] > d:
        nd[j] = nd[j - 1]
        nkey[j] = nkey[j - 1]
        j -= 1
    nd[j] = d
    nkey[j] = k
    return min(count + 1, k_max)


@njit(cache=True, _nrt=False, inline="always")
def _push(hkey, hval, size, node, v):
    j = size
    while j > 0 and hval[(j - 1) // 2] > v:
        hkey[j] = hkey[(j - 1) // 2]
        hval[j] = hval[(j - 1) // 2]
        j = (j - 1) // 2
    hkey[j] = node
    hval[j] = v
    return size + 1


@njit(cache=True, _nrt=False, inline="always")
def _pop(hkey, hval, size):
    """Remove the heap's least entry (the caller read it at [0]); returns the new size."""
    size -= 1
    node = hkey[size]
    v = hval[size]
    j = 0
    while True:
        c = 2 * j + 1
        if c >= size:
            break
        if c + 1 < size and hval[c + 1] < hval[c]:
            c += 1
        if hval[c] >= v:
            break
        hkey[j] = hkey[c]
        hval[j] = hval[c]
        j = c
    hkey[j] = node
    hval[j] = v
    return size


@njit(cache=True, _nrt=False)
def nearest_bbf(near, e, lengths, width, k_max, leaves):
    """About the ``k_max`` positions nearest the values ``e``: the nearest among the points of the first
    ``leaves`` leaves in the order of their boxes' distance (best bin first: a heap of the branches not
    taken, nearest first), stopping early once no box is nearer than the k-th found."""
    imeta, _, _, pts, _, nodes, _, box = near[:8]
    hkey, hval = near[14], near[15]
    kcase, kpos = near[16], near[17]
    nd = near[13]
    count = 0
    kth = math.inf
    size = 0
    if imeta[1] > 0:
        size = _push(hkey, hval, size, 0, box_distance(e, box, 0))
    seen = 0
    while size > 0 and seen < leaves:
        node = hkey[0]
        if hval[0] >= kth:
            break
        size = _pop(hkey, hval, size)
        while nodes[node, 2] >= 0:
            imeta[8] += 1
            right = nodes[node, 2]
            dl = box_distance(e, box, node + 1)
            dr = box_distance(e, box, right)
            if dl <= dr:
                if dr < kth:
                    size = _push(hkey, hval, size, right, dr)
                node = node + 1
            else:
                if dl < kth:
                    size = _push(hkey, hval, size, node + 1, dl)
                node = right
        seen += 1
        for s in range(nodes[node, 0], nodes[node, 1]):
            if kpos[s] >= lengths[kcase[s]]:
                continue  # beyond its case's length: a case replaced by a shorter one
            imeta[7] += 1
            d = point_distance(e, pts, s)
            if d < kth:
                count = _offer(near, s, d, count, k_max)
                if count == k_max:
                    kth = nd[k_max - 1]
    for s in range(imeta[1], imeta[2]):  # the overflow
        if kpos[s] < lengths[kcase[s]]:
            d = point_distance(e, pts, s)
            if d < kth:
                count = _offer(near, s, d, count, k_max)
                if count == k_max:
                    kth = nd[k_max - 1]
    return count


@njit(cache=True, _nrt=False)
def retrieve_near(hist, hist_meta, ct, lengths, meta, index, leaves, found, out):
    """retrieve_best_case (section 2.4.2), approximately: the best of the matches the module doc names, the
    neighbours taken from at most ``leaves`` (``sins.memory_leaves``) leaves of the tree. ``index`` is the library's index tuple (this memory's arrays are
    ``index[-2]``, its changes ``index[-1]``); ``found`` is float64[3] (or longer). Writes (n, p) into
    ``out``; returns its SM (inf with no case)."""
    near = index[-2]
    near_changes(near, index[-1], ct, lengths, meta)
    imeta = near[0]
    width = ct.shape[2]
    imeta[5] += 1
    found[0] = math.inf
    found[1] = -1.0
    found[2] = -1.0
    out[0] = -1
    out[1] = -1
    imeta[11] = 0
    if meta[0] == 0:
        return math.inf
    _consider(hist, hist_meta, ct, near, 0, 0, found)
    pn = imeta[9]
    pp = imeta[10] + 1
    if 0 <= pn < meta[0] and pp < lengths[pn]:
        _consider(hist, hist_meta, ct, near, pn, pp, found)
    nkey = near[12]
    count = nearest_bbf(near, _row_values(hist, hist_meta[0]), lengths, width, NEIGHBOURS_TAKEN, leaves)
    imeta[11] = count
    for j in range(count):
        _consider(hist, hist_meta, ct, near, near[16][nkey[j]], near[17][nkey[j]], found)
    imeta[9] = np.int64(found[1])
    imeta[10] = np.int64(found[2])
    out[0] = imeta[9]
    out[1] = imeta[10]
    return found[0]
