"""A columnar case memory: the flat scan of every case and position, laid out for SIMD (D97).

The flat scan (``retrieval.retrieve_best_case``) walks the library case by case; a learned library of many
cases holds mostly short ones (88% of 1,000 learned cases are 3 associations or shorter), so most of its
time goes to each case's own short loops. Here the same sums are kept position by position: value d of
position q of the case in slot s is ``V[q, d, s]``, and the slots are ordered by their case's length, longest
first, so that position q's cases are the first ``count[q]`` slots. One retrieval then runs, for each q, one
loop over those slots that the compiler vectorises: the sum at q + 1 is the sum at q one interval earlier
plus the one new pair (E(0), C(q)), the 8 squared differences added in the order of
``retrieval._squared_distance``, so every sum is the flat scan's bit for bit (D15). A case that learning
changed or created is moved to its length's slots (swaps that carry the sums along), its values copied and
its sums recomputed in full (``retrieval.recompute_row``). The best SM is the least of each position's
least sum over q + 1; the match returned is the lowest case n, then the lowest p, reaching it: exactly
the flat scan's (n_best, p_best) and SM. The cost is still linear in the library's positions; what this
memory removes is the per-case overhead.

The arrays (``records.COLUMN_ARRAYS``, the tuple ``index[-3]``; ``new_columns`` makes them): ``meta``
int64[4] ([0] built, [1] slots filled), ``slot_of`` int64[max_cases] (-1: no slot yet), ``case_at``
int64[max_cases], ``slen`` int64[max_cases] (the length each slot is laid out for), ``count`` int64[W + 1]
(slots of cases longer than q), ``V`` float64[W, 8, max_cases], ``todo`` int64[max_cases] (the slots a
search recomputes). A world's sums are float64[2, W + 1, max_cases] (``new_column_sums``), two buffers used
in turn as the flat scan's, and its ``clock`` counts its searches from 0 as the flat scan's does.
"""

import math

import numpy as np
from numba import njit

from sins_cli.kernels.perception import N_VALUES
from sins_cli.kernels.retrieval import SKIP_SLACK, recompute_row

CHANGED_MAX = 8  # as ``memory.CHANGED``: beyond this many changes between two searches, everything is rebuilt


def new_columns(max_cases: int, width: int) -> tuple:
    """The columnar memory's arrays, not yet built, for a library of ``max_cases`` cases of ``width`` stored
    positions."""
    return (np.zeros(4, dtype=np.int64), np.full(max_cases, -1, dtype=np.int64), np.zeros(max_cases, dtype=np.int64),
            np.zeros(max_cases, dtype=np.int64), np.zeros(width + 1, dtype=np.int64),
            np.zeros((width, N_VALUES, max_cases)), np.zeros(max_cases, dtype=np.int64))


@njit(cache=True)
def new_column_sums(max_cases, width):
    """A world's sums for the columnar memory: (p + 1) SM of slot s at p in [buffer, p + 1, s]. Not zeroed
    (a quarter of a millisecond per world at 1,000 cases): a search reads only what an earlier search of the
    world wrote, the first search and position 0 reading no earlier sum at all (``_shift_column``)."""
    return np.empty((2, width + 1, max_cases))


@njit(cache=True, _nrt=False)
def _copy_values(cols, ct, n, s, length):
    V = cols[5]
    for q in range(length):
        for d in range(N_VALUES):
            V[q, d, s] = ct[n, d, q]


@njit(cache=True, _nrt=False)
def build_columns(cols, ct, lengths, meta):
    """Lay the library out: slots by length, longest first, ties by case (a counting sort)."""
    cmeta, slot_of, case_at, slen, count = cols[:5]
    n_cases = meta[0]
    width = count.shape[0] - 1
    s = 0
    for length in range(width, 0, -1):
        for n in range(n_cases):
            if lengths[n] == length:
                slot_of[n] = s
                case_at[s] = n
                slen[s] = length
                _copy_values(cols, ct, n, s, length)
                s += 1
    for n in range(n_cases, slot_of.shape[0]):
        slot_of[n] = -1
    for q in range(width + 1):
        c = 0
        for k in range(s):
            c += 1 if slen[k] > q else 0
        count[q] = c
    cmeta[0] = 1
    cmeta[1] = s


@njit(cache=True, _nrt=False)
def _swap(cols, sums, a, b):
    """Exchange slots a and b: their cases, lengths, values and both buffers' sums."""
    if a == b:
        return
    slot_of, case_at, slen, V = cols[1], cols[2], cols[3], cols[5]
    na, nb = case_at[a], case_at[b]
    case_at[a], case_at[b] = nb, na
    slot_of[na], slot_of[nb] = b, a
    slen[a], slen[b] = slen[b], slen[a]
    for q in range(V.shape[0]):
        for d in range(N_VALUES):
            V[q, d, a], V[q, d, b] = V[q, d, b], V[q, d, a]
    for k in range(2):
        for q in range(sums.shape[1]):
            sums[k, q, a], sums[k, q, b] = sums[k, q, b], sums[k, q, a]


@njit(cache=True, _nrt=False)
def _relayout(cols, sums, n, length):
    """Move case n (a new one gets the first free slot) to the slots of its ``length``, one length at a time:
    a case growing from L swaps with the first slot of length L, which then counts among the longer ones;
    a case shrinking from L swaps with the last slot of length L. Returns its slot."""
    cmeta, slot_of, case_at, slen, count = cols[:5]
    s = slot_of[n]
    if s < 0:
        s = cmeta[1]
        cmeta[1] += 1
        slot_of[n] = s
        case_at[s] = n
        slen[s] = 0
    while slen[s] < length:
        L = slen[s]
        first = count[L]
        _swap(cols, sums, s, first)
        s = first
        count[L] += 1
        slen[s] = L + 1
    while slen[s] > length:
        L = slen[s]
        last = count[L - 1] - 1
        _swap(cols, sums, s, last)
        s = last
        count[L - 1] -= 1
        slen[s] = L - 1
    return s


@njit(cache=True, _nrt=False)
def prepare_columns(cols, ct, lengths, meta):
    """At a world's start: build the layout when it is not built (changes noted before stay noted)."""
    if cols[0][0] == 0:
        build_columns(cols, ct, lengths, meta)


@njit(cache=True, _nrt=False)
def _apply_changes(cols, changed, sums, ct, lengths, meta):
    """The cases changed since the last search moved and copied; returns how many slots to recompute (their
    slots in ``todo``), every slot when the changes overflowed or the layout was missing."""
    cmeta, todo = cols[0], cols[6]
    k = changed[0]
    changed[0] = 0
    if cmeta[0] == 0 or k > CHANGED_MAX or cmeta[1] > meta[0]:
        build_columns(cols, ct, lengths, meta)
        for s in range(cmeta[1]):
            todo[s] = s
        return cmeta[1]
    m = 0
    for j in range(k):
        n = changed[1 + j]
        _relayout(cols, sums, n, lengths[n])
    for j in range(k):  # after every move: the slots the changed cases ended in
        n = changed[1 + j]
        s = cols[1][n]
        _copy_values(cols, ct, n, s, lengths[n])
        seen = False
        for i in range(m):
            seen = seen or todo[i] == s
        if not seen:
            todo[m] = s
            m += 1
    return m


@njit(cache=True, _nrt=False, inline="always")
def _shift_column(e, V, q, src, dst, m, first):
    """dst[s] = src[s] + (E(0) - C(q))^2 for the first m slots, the 8 squared differences added in order as in
    ``retrieval._squared_distance``; with ``first`` (position 0, or a world's first search, where the flat
    scan adds its zero sums) dst[s] = (E(0) - C(q))^2, which is 0.0 + it exactly. In two loops of few arrays each, so that each vectorises (one loop over
    ten arrays needs more overlap checks than the compiler makes); the additions stay in the same order."""
    c0, c1, c2, c3 = V[q, 0], V[q, 1], V[q, 2], V[q, 3]
    c4, c5, c6, c7 = V[q, 4], V[q, 5], V[q, 6], V[q, 7]
    e0, e1, e2, e3, e4, e5, e6, e7 = e
    for s in range(m):
        x = e0 - c0[s]
        t = x * x
        x = e1 - c1[s]
        t += x * x
        x = e2 - c2[s]
        t += x * x
        x = e3 - c3[s]
        t += x * x
        dst[s] = t
    for s in range(m):
        t = dst[s]
        x = e4 - c4[s]
        t += x * x
        x = e5 - c5[s]
        t += x * x
        x = e6 - c6[s]
        t += x * x
        x = e7 - c7[s]
        t += x * x
        dst[s] = t if first else src[s] + t


@njit(cache=True, _nrt=False, inline="always")
def least_of(a, m):
    """The least of a[:m], in eight running minima that the compiler keeps apart (a minimum does not depend on
    the order it is taken in, so the result is the scan's)."""
    b0 = b1 = b2 = b3 = b4 = b5 = b6 = b7 = math.inf
    k = 0
    while k + 8 <= m:
        v = a[k]
        b0 = v if v < b0 else b0
        v = a[k + 1]
        b1 = v if v < b1 else b1
        v = a[k + 2]
        b2 = v if v < b2 else b2
        v = a[k + 3]
        b3 = v if v < b3 else b3
        v = a[k + 4]
        b4 = v if v < b4 else b4
        v = a[k + 5]
        b5 = v if v < b5 else b5
        v = a[k + 6]
        b6 = v if v < b6 else b6
        v = a[k + 7]
        b7 = v if v < b7 else b7
        k += 8
    while k < m:
        v = a[k]
        b0 = v if v < b0 else b0
        k += 1
    return min(min(min(b0, b1), min(b2, b3)), min(min(b4, b5), min(b6, b7)))


@njit(cache=True, _nrt=False)
def retrieve_columns(hist, hist_meta, ct, lengths, meta, cols, changed, sums, clock, row, out):
    """retrieve_best_case (section 2.4.2) over the columnar layout: the flat scan's (n_best, p_best) and SM,
    ties to the lowest n, then the lowest p. ``changed`` is the library's list of changed cases
    (``memory.note_change``), ``sums`` a world's (``new_column_sums``), ``row`` float64[W + 4]. Writes
    (n_best, p_best) into ``out``; returns the best SM (inf with no case)."""
    cur = clock[0] & 1
    clock[0] += 1
    old = sums[1 - cur]
    new = sums[cur]
    redo = _apply_changes(cols, changed, sums, ct, lengths, meta)
    case_at, count, V, todo = cols[2], cols[4], cols[5], cols[6]
    width = V.shape[0]
    head = hist_meta[0]
    e = (hist[head, 0], hist[head, 1], hist[head, 2], hist[head, 3],
         hist[head, 4], hist[head, 5], hist[head, 6], hist[head, 7])
    start = clock[0] == 1  # a world's first search: its sums start from nothing
    for q in range(width):
        m = count[q]
        if m == 0:
            break
        _shift_column(e, V, q, old[q], new[q + 1], m, start or q == 0)
    for j in range(redo):
        s = todo[j]
        n = case_at[s]
        length = lengths[n]
        recompute_row(hist, hist_meta, ct, n, length, row)
        for p in range(length):
            new[p + 1, s] = row[p]
    best = math.inf
    for q in range(width):
        m = count[q]
        if m == 0:
            break
        least = least_of(new[q + 1], m)
        row[q] = least  # the recomputed rows are in ``new`` now: ``row`` holds each position's least sum
        sm = least / (q + 1.0)
        best = sm if sm < best else best
    out[0] = -1
    out[1] = -1
    if best == math.inf:
        return best
    bound = best * SKIP_SLACK
    bn = case_at.shape[0]
    bp = width
    for q in range(width):
        m = count[q]
        if m == 0:
            break
        col = new[q + 1]
        reach = bound * (q + 1.0)
        if row[q] > reach:
            continue
        for s in range(m):
            v = col[s]
            if v <= reach and v / (q + 1.0) == best:
                n = case_at[s]
                if n < bn or (n == bn and q < bp):
                    bn = n
                    bp = q
    out[0] = bn
    out[1] = bp
    return best


@njit(cache=True, _nrt=False)
def column_row(cols, sums, clock, n, length, row):
    """Case n's sums of the last search, (p + 1) SM at p in ``row[p]`` (for goal-directed selection)."""
    new = sums[(clock[0] - 1) & 1]
    s = cols[1][n]
    for p in range(length):
        row[p] = new[p + 1, s]
