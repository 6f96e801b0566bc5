"""A columnar case memory: the flat scan of every case and position, laid out for SIMD, filtered in float32 and
refined exactly (D97, D99, D100).

The flat scan (``retrieval.retrieve_best_case``) walks the library case by case; a learned library of many
cases holds mostly short ones (88% of 1,000 learned cases are 3 associations or shorter), so most of its
time goes to each case's own short loops. Here the sums are kept position by position: value d of position
q of the case in slot s is ``V[q, d, s]``, and the slots are ordered by their case's length, longest first,
so that position q's cases are the first ``count[q]`` slots. One retrieval then runs, for each q, one loop
over those slots that the compiler vectorises: the sum at q + 1 is the sum at q one interval earlier plus
the one new pair (E(0), C(q)).

Those sums are float32 (``V`` holds the values rounded to float32), twice the SIMD lanes of the flat scan's
float64, and each differs from the flat scan's sum by at most ``filter_bound`` (proved there; the shift, the
least and the bound are ``float32_sums``). They only choose which matches to compute exactly: the float32
least match's exact SM (``retrieval.exact_sum``, the flat scan's value bit for bit) bounds the best SM from
above; every (case, p) whose exact sum could reach the best found so far, by its float32 sum and
``filter_bound``, has its exact SM computed at that p alone, and the best of them, ties to the lowest n, then
the lowest p, is the flat scan's (n_best, p_best) and SM (D100). A case that learning changed or created is
moved to its length's slots (swaps that carry the sums along), its values copied and its sums recomputed
exactly and rounded. The cost is still linear in the library's positions; what this memory removes is the
per-case overhead and half the width of every lane.

The arrays (``records.COLUMN_ARRAYS``, the tuple ``index[-3]``; ``new_columns`` makes them): ``meta``
int64[4] ([0] built, [1] slots filled, [2] searches made, a stamp), ``slot_of`` int64[max_cases] (-1: no
slot yet), ``case_at`` int64[max_cases], ``slen`` int64[max_cases] (the length each slot is laid out for),
``count`` int64[W + 1] (slots of cases longer than q), ``V`` float32[W, 8, S] (S: max_cases rounded up to
16, ``float32_sums.aligned_floats``), ``todo`` int64[max_cases] (the slots a search recomputes, then
goal-directed selection's candidates), ``least`` int32[W] (at most each position's least float32 sum, as
bits: a sum recomputed after the shift may have replaced it), ``stamp`` int64[max_cases] (the search that
last made a slot a candidate), ``scale`` float64[2] ([0] the largest |value| ``V`` was given, [1] the last
search's largest |value|). A world's sums are float32[2, W + 1, S] (``new_column_sums``), two buffers used in
turn as the flat scan's, and its ``clock`` counts its searches from 0 as the flat scan's does.
"""

import math

import numpy as np
from numba import njit

from sins_cli.kernels.float32_sums import SCALE_MAX, TAIL_SLOTS, aligned_floats, as_float, beyond_bound, \
    bound_terms, count_within, filter_bound, first_bits, least_bits, shift_column, shift_tail
from sins_cli.kernels.perception import N_VALUES
from sins_cli.kernels.retrieval import SKIP_SLACK, exact_sum, recompute_row

CHANGED_MAX = 8  # as ``memory.CHANGED``: beyond this many changes between two searches, everything is rebuilt


def new_columns(max_cases: int, width: int) -> tuple:
    """The columnar memory's arrays, not yet built, for a library of ``max_cases`` cases of ``width`` stored
    positions."""
    V = aligned_floats(width, N_VALUES, max_cases)
    V[:] = 0.0
    return (np.zeros(4, dtype=np.int64), np.full(max_cases, -1, dtype=np.int64), np.zeros(max_cases, dtype=np.int64),
            np.zeros(max_cases, dtype=np.int64), np.zeros(width + 1, dtype=np.int64), V,
            np.zeros(max_cases, dtype=np.int64), np.zeros(width, dtype=np.int32), np.zeros(max_cases, dtype=np.int64),
            np.zeros(2))


@njit(cache=True)
def new_column_sums(max_cases, width):
    """A world's float32 sums for the columnar memory: about (p + 1) SM of slot s at p in [buffer, p + 1, s].
    Not zeroed: a search reads only what an earlier search of the world wrote, the first search and position 0
    reading no earlier sum at all (``shift_column``)."""
    return aligned_floats(2, width + 1, max_cases)


@njit(cache=True, _nrt=False)
def _copy_values(cols, ct, n, s, length):
    V, scale = cols[5], cols[9]
    top = scale[0]
    for q in range(length):
        for d in range(N_VALUES):
            v = ct[n, d, q]
            V[q, d, s] = np.float32(v)
            top = max(top, abs(v))
    scale[0] = top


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


@njit(cache=True, _nrt=False)
def _search_scale(cols, e):
    """The largest |value| of the library's columns and E(0), kept for this search's bounds."""
    scale = cols[9]
    top = scale[0]
    for v in e:
        top = max(top, abs(v))
    scale[1] = top
    return top


@njit(cache=True, _nrt=False, inline="always")
def _position_top(least, q, reach, scale):
    """The largest float32 sum at position q that could be an exact sum of at most reach (q + 1)
    (``filter_bound``, widened to the next float32 up), or -inf when even the position's least sum is beyond it."""
    x = reach * SKIP_SLACK * (q + 1.0)
    if beyond_bound(as_float(least, q), x, q + 1.0, scale):
        return np.float32(-math.inf)
    return np.float32(filter_bound(x, q + 1.0, scale) * (1.0 + 2.0 ** -20))  # not below the bound


@njit(cache=True, _nrt=False)
def mark_candidates(cols, sums_new, reach):
    """The slots not yet stamped by this search (``meta[2]``) with some position q whose float32 sum could be
    an exact sum of at most reach (q + 1) (``filter_bound``): stamped, into ``todo[:k]``; returns k. With
    the scale beyond ``SCALE_MAX`` (or not a number), every slot."""
    cmeta, count, todo, least, stamp, scale = cols[0], cols[4], cols[6], cols[7], cols[8], cols[9]
    k = 0
    mark = cmeta[2]
    every = not scale[1] <= SCALE_MAX
    for q in range(count.shape[0] - 1):
        m = count[q]
        if m == 0:
            break
        col = sums_new[q + 1]
        top = np.float32(math.inf) if every else _position_top(least, q, reach, scale[1])
        if top < 0.0:
            continue
        for s in range(m):
            if (every or col[s] <= top) and stamp[s] != mark:
                stamp[s] = mark
                todo[k] = s
                k += 1
    return k


@njit(cache=True, _nrt=False, inline="always")
def _best_of_case(hist, hist_meta, ct, lengths, n, row, best, bn, bp):
    """(best, bn, bp) after case n's exact SMs (the flat scan's values): the lower SM, then the lower n, then
    the lower p."""
    recompute_row(hist, hist_meta, ct, n, lengths[n], row)
    for p in range(lengths[n]):
        best, bn, bp = _better(row[p] / (p + 1.0), n, p, best, bn, bp)
    return best, bn, bp


@njit(cache=True, _nrt=False, inline="always")
def _better(sm, n, p, best, bn, bp):
    """The better of (sm, n, p) and (best, bn, bp): the lower SM, then the lower n, then the lower p."""
    if sm < best or (sm == best and (n < bn or (n == bn and p < bp))):
        return sm, n, p
    return best, bn, bp


@njit(cache=True, _nrt=False)
def _refine(hist, hist_meta, ct, cols, sums_new, tq, ts, best, bn, bp):
    """(best, bn, bp) after the exact SM of every (slot, p) whose float32 sum could be an exact sum of at most
    best (p + 1), ``filter_bound`` of the best found so far; (ts, tq) is the pair that gave ``best``. A position
    whose least float32 sum is beyond the bound of the longest match (which bounds every shorter one's) is passed
    over without computing its own bound."""
    case_at, count, least, scale = cols[2], cols[4], cols[7], cols[9][1]
    width = count.shape[0] - 1
    r, a, b = bound_terms(width, scale)
    for q in range(width):
        m = count[q]
        if m == 0:
            break
        x = best * SKIP_SLACK * (q + 1.0)
        if as_float(least, q) > x * (1.0 + r) + a + b * 0.5 * (x + 1.0):
            continue
        top = _position_top(least, q, best, scale)
        if top < 0.0:
            continue
        col = sums_new[q + 1]
        if q == tq and col[ts] <= top and count_within(col, m, top) == 1:
            continue  # the one pair within reach is the one that gave best
        for s in range(m):
            if col[s] <= top:
                n = case_at[s]
                best, bn, bp = _better(exact_sum(hist, hist_meta, ct, n, q) / (q + 1.0), n, q, best, bn, bp)
    return best, bn, bp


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
    cmeta, case_at, count, V, todo, least = cols[0], cols[2], cols[4], cols[5], cols[6], cols[7]
    cmeta[2] += 1
    width = V.shape[0]
    head = hist_meta[0]
    e = (np.float32(hist[head, 0]), np.float32(hist[head, 1]), np.float32(hist[head, 2]), np.float32(hist[head, 3]),
         np.float32(hist[head, 4]), np.float32(hist[head, 5]), np.float32(hist[head, 6]), np.float32(hist[head, 7]))
    top = _search_scale(cols, (hist[head, 0], hist[head, 1], hist[head, 2], hist[head, 3],
                               hist[head, 4], hist[head, 5], hist[head, 6], hist[head, 7]))
    start = clock[0] == 1  # a world's first search: its sums start from nothing
    q = 0
    while q < width and count[q] >= TAIL_SLOTS:
        least[q] = shift_column(e, V, q, old[q], new[q + 1], count[q], start or q == 0)
        q += 1
    shift_tail(e, V, old, new, count, q, start, least)
    for j in range(redo):  # each least then at most the least sum (a replaced sum may have been it)
        s = todo[j]
        n = case_at[s]
        length = lengths[n]
        recompute_row(hist, hist_meta, ct, n, length, row)
        for p in range(length):
            new[p + 1, s] = np.float32(row[p])
            least[p] = min(least[p], new[p + 1].view(np.int32)[s])
    out[0] = -1
    out[1] = -1
    if count[0] == 0:
        return math.inf
    best, bn, bp = math.inf, case_at.shape[0], width
    if not top <= SCALE_MAX:  # beyond the bound's scale: every case computed exactly
        for s in range(count[0]):
            best, bn, bp = _best_of_case(hist, hist_meta, ct, lengths, case_at[s], row, best, bn, bp)
        out[0] = bn
        out[1] = bp
        return best
    # the float32 least match: its exact SM bounds the best from above
    least_sm = math.inf
    tq = -1
    for q in range(width):
        if count[q] == 0:
            break
        v = as_float(least, q) / (q + 1.0)
        if v < least_sm:
            least_sm = v
            tq = q
    ts = -1
    if tq >= 0:  # (none only when no float32 sum is finite: every sum then passes the bound)
        m = count[tq]
        bits = new[tq + 1].view(np.int32)
        ts = first_bits(bits, m, least[tq])
        if ts == m:  # the least was a sum a recomputed case replaced: its position's least, exactly
            least[tq] = least_bits(new[tq + 1], m)
            ts = first_bits(bits, m, least[tq])
        bn = case_at[ts]
        bp = tq
        best = exact_sum(hist, hist_meta, ct, bn, tq) / (tq + 1.0)
    best, bn, bp = _refine(hist, hist_meta, ct, cols, new, tq, ts, best, bn, bp)
    out[0] = bn
    out[1] = bp
    return best


@njit(cache=True, _nrt=False)
def goal_candidates(cols, sums, clock, reach):
    """After this interval's ``retrieve_columns``: the slots (in ``todo[:k]``) of every case that could hold
    a match of SM at most ``reach``; returns k. A new stamp, so that the search's own candidates count again."""
    cols[0][2] += 1
    return mark_candidates(cols, sums[(clock[0] - 1) & 1], reach)
