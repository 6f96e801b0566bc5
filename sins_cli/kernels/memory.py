"""A case memory without the upper bound on cases: the paper's future work (section 4; docs/decisions.md D91).

The paper bounds max-cases because retrieve_best_case (section 2.4.2) scans every case at every
position. SM(E, C^n, p) = S / (p + 1), S the sum of the m + 1 terms d(E(i), C^n(p - i)), i = 0..m,
m = min(p, l_E - 1), each term a squared distance of two associations. A match with SM <= U therefore has
a term d(E(i), C^n(p - i)) <= U (p + 1) / (m + 1): no term can exceed the mean of all of them. So the
search needs, for each history entry E(i), only the case positions (n, q) within that distance of it,
found by a range query over all positions (``memory_tree``, a k-d tree), and computes the exact sums of
the matches (n, q + i) those pairs name, as ``similarity_sum`` sums them (``case_sum``). U is the best SM
found so far, first from a few matches computed outright: (0, 0), last search's best one position on
(the sequence followed one interval further) and the positions in the leaf nearest E(0). It returns
exactly the flat scan's (n_best, p_best) and SM, ties included (lowest n, then lowest p; D91).

Each history row keeps its query's answer (a hit list: every position within a radius of that row's
values, with its squared distance), so an entry's query is made once, when it is E(0), and again only
when the search needs a larger radius than its list holds (each query asks ``GROW`` times the radius
needed). A case that learning changed or created is noted (``note_change``); the next search moves its
points in the tree and puts it right in every list, so the lists always hold exactly the positions within
their radius. The index (``records.INDEX_ARRAYS``) lives with the library across a sequence, is never
saved, and is rebuilt when it is missing, after as many case changes as there are points
(``prepare_index``, at a world's start), or when the tree's overflow of new points is full:

- the tree's arrays (``memory_tree``: ``meta``, ``slot_of``, ``key``, ``pts``, ``leaf_of``, ``nodes``,
  ``parent``, ``box``, ``perm``, ``kscr``, ``scr``, ``stack``); ``meta`` also counts [5] searches, [6] matches
  computed, [13] hit-list entries read, and holds [9, 10] the last best (n, p), [11] the search's stamp,
  [14] the longest case
- ``lkey`` int64[W, P], ``ld`` float64[W, P]: each history row's hit list (keys n * W + q, distances);
  ``lmeta`` float64[W, 3]: its length, radius (-1: none) and k (``hit_list``); ``lval`` float64[W, 8]: the values it is for
- ``stamp`` int64[max_cases * W]: the search that last computed each match
- ``changed`` int64[CHANGED + 1]: the cases changed since the last search, their count first

A world's search state (``new_walk``): the cases goal-directed selection considers, their stamps.
"""

import math

import numpy as np
from numba import njit

from sins_cli.kernels.memory_tree import META, STACK, build_tree, max_nodes, nearest_first, point_distance, range_query, \
    update_point, weight
from sins_cli.kernels.perception import N_VALUES, history_row
from sins_cli.kernels.retrieval import SKIP_SLACK, _row_values

from sins_cli.kernels.codes import MEMORY_FLAT, MEMORY_INDEXED  # noqa: F401

CHANGED = 8      # cases changed between two searches the index records (learning changes at most 2)
GROW = 1.0       # a query asks this many times the radius the search needs, so later searches reuse it


def new_index(max_cases: int, width: int) -> tuple:
    """An index not yet built (``records.INDEX_ARRAYS``) for a library of ``max_cases`` cases of ``width``
    stored positions."""
    pts = max_cases * width
    nn = max_nodes(pts)
    lmeta = np.zeros((width, 3))
    lmeta[:, 1] = -1.0
    return (np.zeros(META, dtype=np.int64), np.full(pts, -1, dtype=np.int64), np.zeros(pts, dtype=np.int64),
            np.zeros((pts, N_VALUES)), np.zeros(pts, dtype=np.int64), np.zeros((nn, 5), dtype=np.int64),
            np.zeros(nn, dtype=np.int64), np.zeros((nn, 2, N_VALUES)), np.zeros(pts, dtype=np.int64),
            np.zeros(pts, dtype=np.int64), np.zeros((pts, N_VALUES + 1)), np.zeros((STACK, 3), dtype=np.int64),
            np.zeros((width, pts), dtype=np.int64), np.zeros((width, pts)), lmeta, np.zeros((width, N_VALUES)),
            np.zeros(pts, dtype=np.int64), np.zeros(CHANGED + 1, dtype=np.int64))


@njit(cache=True)
def new_walk(max_cases, width):
    """A world's search state: (the cases goal-directed selection considers, int64[max_cases]; their stamps;
    the stamp, int64[1])."""
    return (np.zeros(max_cases, dtype=np.int64), np.zeros(max_cases, dtype=np.int64),
            np.zeros(1, dtype=np.int64))


@njit(cache=True, _nrt=False)
def note_change(index, n):
    """Record in the index that case n changed (learning or creation); past CHANGED changes the next search
    rebuilds the index."""
    changed = index[-1]
    k = changed[0]
    if k < CHANGED:
        changed[1 + k] = n
    changed[0] = k + 1


@njit(cache=True, _nrt=False)
def _rebuild(index, ct, lengths, meta):
    """The tree built again from the cases, the longest case found, every hit list dropped."""
    build_tree(index, ct, lengths, meta)
    longest = 0
    for n in range(meta[0]):
        longest = max(longest, lengths[n])
    index[0][14] = longest
    lmeta = index[14]
    for r in range(lmeta.shape[0]):
        lmeta[r, 0] = 0.0
        lmeta[r, 1] = -1.0
    index[-1][0] = 0


@njit(cache=True, _nrt=False)
def prepare_index(index, ct, lengths, meta):
    """At a world's start: (re)build the index when it is not built or when its cases changed as many times
    as it has points (its boxes have grown loose; D91)."""
    imeta = index[0]
    if imeta[0] == 0 or imeta[3] >= max(imeta[1], 64):
        _rebuild(index, ct, lengths, meta)


@njit(cache=True, _nrt=False)
def _fix_lists(index, lengths, width, n):
    """Case n in every hit list again: its old entries dropped, its positions within the list's radius
    added (the list holds exactly the positions within its radius)."""
    slot_of, pts = index[1], index[3]
    lkey, ld, lmeta, lval = index[12], index[13], index[14], index[15]
    for r in range(lmeta.shape[0]):
        radius = lmeta[r, 1]
        if radius < 0.0:
            continue
        count = np.int64(lmeta[r, 0])
        keep = 0
        for k in range(count):
            if lkey[r, k] // width != n:
                lkey[r, keep] = lkey[r, k]
                ld[r, keep] = ld[r, k]
                keep += 1
        e = _row_values(lval, r)
        for q in range(lengths[n]):
            d = point_distance(e, pts, slot_of[n * width + q])
            if d <= radius * weight(q, lmeta[r, 2]):
                lkey[r, keep] = n * width + q
                ld[r, keep] = d
                keep += 1
        lmeta[r, 0] = keep


@njit(cache=True, _nrt=False)
def apply_changes(index, ct, lengths, meta):
    """The cases changed since the last search: their points moved or added in the tree and the hit lists
    put right; a full overflow (or too many changes) rebuilds the index."""
    imeta, changed = index[0], index[-1]
    width = ct.shape[2]
    rebuild = changed[0] > CHANGED
    if not rebuild:
        for k in range(changed[0]):
            n = changed[1 + k]
            for q in range(lengths[n]):
                if not update_point(index, ct, n, q):
                    rebuild = True
                    break
            if rebuild:
                break
            imeta[14] = max(imeta[14], lengths[n])
            imeta[3] += 1
            _fix_lists(index, lengths, width, n)
    changed[0] = 0
    if rebuild:
        _rebuild(index, ct, lengths, meta)


# --- the search ----------------------------------------------------------------------------------------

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
def _consider(hist, hist_meta, ct, index, n, p, found):
    """The exact SM of match (n, p), once a search, against ``found`` = (best SM, n, p): the least wins,
    ties to the lowest n, then the lowest p."""
    stamp = index[16]
    k = n * ct.shape[2] + p
    imeta = index[0]
    if stamp[k] == imeta[11]:
        return
    stamp[k] = imeta[11]
    imeta[6] += 1
    best = found[0]
    v = case_sum(hist, hist_meta, ct, n, p, best * SKIP_SLACK * (p + 1.0))
    if v == math.inf:
        return
    sm = v / (p + 1.0)
    if sm < best or (sm == best and (n < found[1] or (n == found[1] and p < found[2]))):
        found[0] = sm
        found[1] = n
        found[2] = p


@njit(cache=True, _nrt=False)
def hit_list(hist, hist_meta, ct, lengths, index, i, bound):
    """The hit list of history row E(i) holding every position q within ``bound`` (p + 1) / (m + 1) of it
    (p = q + i, m = min(p, l_E - 1)): the kept one if it is for these values and wide enough, else a new
    query. A list holds the positions within its radius times ``weight(q, k)``, k = l_E - 1 - i when it
    was made; (p + 1) / (m + 1) <= weight(q, l_E - 1 - i), so a new list asks GROW ``bound`` with
    that k. Returns its row."""
    lkey, ld, lmeta, lval = index[12], index[13], index[14], index[15]
    r = history_row(hist, hist_meta, i)
    length = hist_meta[1]
    same = lmeta[r, 1] >= 0.0
    for d in range(N_VALUES):
        same = same and lval[r, d] == hist[r, d]
    for q in range(index[0][14] - i):
        p = q + i
        same = same and bound * (p + 1.0) / (min(p, length - 1) + 1.0) <= lmeta[r, 1] * weight(q, lmeta[r, 2])
    if not same:
        for d in range(N_VALUES):
            lval[r, d] = hist[r, d]
        radius = bound * GROW
        k_old = length - 1 - i
        lmeta[r, 0] = range_query(index, _row_values(hist, r), radius, k_old, lengths, ct.shape[2], lkey[r], ld[r])
        lmeta[r, 1] = radius
        lmeta[r, 2] = k_old
        index[0][15] += np.int64(lmeta[r, 0])
        index[0][16] += np.int64(min(radius, 10.0) * 1e6)
        index[0][17] += 1 if radius > 0.1 else 0
        index[0][18] += 1 if i > 0 else 0
        index[0][19] += 1 if k_old < 14 else 0
    return r


@njit(cache=True, _nrt=False, inline="always")
def _entries(hist_meta, index):
    """The history rows a match can pair with a case position: min(l_E, the longest case)."""
    return min(hist_meta[1], index[0][14])


@njit(cache=True, _nrt=False)
def retrieve_indexed(hist, hist_meta, ct, lengths, meta, index, walk, clock, found, out):
    """retrieve_best_case (section 2.4.2) through the index: the (n_best, p_best) minimising SM(E, C^n, p),
    ties to the lowest n, then the lowest p, exactly as the flat scan (``retrieval.retrieve_best_case``)
    returns it (module doc). ``walk`` and ``clock`` are unused (the flat memory's signature); ``found`` is
    float64[3] (or longer). Writes (n_best, p_best) into ``out``; returns the best SM (inf with no case)."""
    apply_changes(index, ct, lengths, meta)
    imeta = index[0]
    width = ct.shape[2]
    imeta[5] += 1
    imeta[11] += 1
    found[0] = math.inf
    found[1] = -1.0
    found[2] = -1.0
    out[0] = -1
    out[1] = -1
    if meta[0] == 0:
        return math.inf
    _consider(hist, hist_meta, ct, index, 0, 0, found)
    pn = imeta[9]
    pp = imeta[10] + 1
    if 0 <= pn < meta[0] and pp < lengths[pn]:
        _consider(hist, hist_meta, ct, index, pn, pp, found)
    first = nearest_first(index, _row_values(hist, hist_meta[0]), lengths, width)
    if first >= 0:
        _consider(hist, hist_meta, ct, index, first // width, 0, found)
    last = hist_meta[1] - 1
    lkey, ld, lmeta = index[12], index[13], index[14]
    imeta[21] += np.int64(min(found[0], 10.0) * 1e6)
    for i in range(_entries(hist_meta, index)):
        r = hit_list(hist, hist_meta, ct, lengths, index, i, found[0] * SKIP_SLACK)
        imeta[13] += np.int64(lmeta[r, 0])
        for k in range(np.int64(lmeta[r, 0])):
            n = lkey[r, k] // width
            p = lkey[r, k] % width + i
            if p >= lengths[n] or ld[r, k] > found[0] * (p + 1.0) / (min(p, last) + 1.0) * SKIP_SLACK:
                continue
            _consider(hist, hist_meta, ct, index, n, p, found)
    imeta[20] += np.int64(min(found[0], 10.0) * 1e6)
    imeta[9] = np.int64(found[1])
    imeta[10] = np.int64(found[2])
    out[0] = np.int64(found[1])
    out[1] = np.int64(found[2])
    return found[0]


@njit(cache=True, _nrt=False)
def candidate_cases(hist, hist_meta, ct, lengths, meta, index, walk, reach):
    """The cases that may hold a match with SM <= ``reach`` (every other case's matches are all farther),
    into ``walk[0]``; returns how many. As in ``retrieve_indexed``, such a match has a term within
    reach (p + 1) / (m + 1)."""
    cases, cstamp, wmeta = walk
    wmeta[0] += 1
    width = ct.shape[2]
    count = 0
    if hist_meta[1] == 0:  # no history: every SM is 0
        for n in range(meta[0]):
            cases[n] = n
        return meta[0]
    last = hist_meta[1] - 1
    lkey, ld, lmeta = index[12], index[13], index[14]
    for i in range(_entries(hist_meta, index)):
        r = hit_list(hist, hist_meta, ct, lengths, index, i, reach * SKIP_SLACK)
        for k in range(np.int64(lmeta[r, 0])):
            n = lkey[r, k] // width
            p = lkey[r, k] % width + i
            if p >= lengths[n] or ld[r, k] > reach * (p + 1.0) / (min(p, last) + 1.0) * SKIP_SLACK:
                continue
            if cstamp[n] != wmeta[0]:
                cstamp[n] = wmeta[0]
                cases[count] = n
                count += 1
    return count
