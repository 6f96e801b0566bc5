"""A columnar case memory: the flat scan of every case and position, laid out for SIMD, filtered in float32 and
refined exactly (D97, D99).

The flat scan (``retrieval.retrieve_best_case``) walks the library case by case; a learned library of many
cases holds mostly short ones (88% of 1,000 learned cases are 3 associations or shorter), so most of its
time goes to each case's own short loops. Here the sums are kept position by position: value d of position
q of the case in slot s is ``V[q, d, s]``, and the slots are ordered by their case's length, longest first,
so that position q's cases are the first ``count[q]`` slots. One retrieval then runs, for each q, one loop
over those slots that the compiler vectorises: the sum at q + 1 is the sum at q one interval earlier plus
the one new pair (E(0), C(q)).

Those sums are float32 (``V`` holds the values rounded to float32), twice the SIMD lanes of the flat scan's
float64, and each differs from the flat scan's sum by at most ``filter_bound`` (proved there). They only
choose which cases to compute exactly: the float32 least match gives a case whose exact SMs
(``retrieval.recompute_row``, the flat scan's values bit for bit) bound the best SM from above; every
(case, p) whose exact sum could reach that bound, by the float32 sum and ``filter_bound``, is a candidate,
and the best of the candidates' exact SMs, ties to the lowest n, then the lowest p, is the flat scan's
(n_best, p_best) and SM. The least of a position's float32 sums is an int32 minimum of their bits, exact
for sums that are never negative, and vectorised where a float minimum is not. A case that learning changed
or created is moved to its length's slots (swaps that carry the sums along), its values copied and its sums
recomputed exactly and rounded. The cost is still linear in the library's positions; what this memory
removes is the per-case overhead and half the width of every lane.

The arrays (``records.COLUMN_ARRAYS``, the tuple ``index[-3]``; ``new_columns`` makes them): ``meta``
int64[4] ([0] built, [1] slots filled, [2] searches made, a stamp), ``slot_of`` int64[max_cases] (-1: no
slot yet), ``case_at`` int64[max_cases], ``slen`` int64[max_cases] (the length each slot is laid out for),
``count`` int64[W + 1] (slots of cases longer than q), ``V`` float32[W, 8, max_cases], ``todo``
int64[max_cases] (the slots a search recomputes, then its candidates), ``least`` int32[W] (each position's
least float32 sum, as bits), ``stamp`` int64[max_cases] (the search that last made a slot a candidate),
``scale`` float64[2] ([0] the largest |value| ``V`` was given, [1] the last search's largest |value|). A
world's sums are float32[2, W + 1, max_cases] (``new_column_sums``), two buffers used in turn as the flat
scan's, and its ``clock`` counts its searches from 0 as the flat scan's does.
"""

import math

import numpy as np
from numba import njit

from sins_cli.kernels.perception import N_VALUES
from sins_cli.kernels.retrieval import SKIP_SLACK, recompute_row

CHANGED_MAX = 8  # as ``memory.CHANGED``: beyond this many changes between two searches, everything is rebuilt
UNIT = 2.0 ** -24  # float32's unit roundoff (round to nearest)
SCALE_MAX = 2.0 ** 20  # values beyond this in magnitude (never, for values in [0, 1]): every case is a candidate
INF_BITS = 0x7F800000  # the bits of float32 +inf, above those of every sum


def new_columns(max_cases: int, width: int) -> tuple:
    """The columnar memory's arrays, not yet built, for a library of ``max_cases`` cases of ``width`` stored
    positions."""
    return (np.zeros(4, dtype=np.int64), np.full(max_cases, -1, dtype=np.int64), np.zeros(max_cases, dtype=np.int64),
            np.zeros(max_cases, dtype=np.int64), np.zeros(width + 1, dtype=np.int64),
            np.zeros((width, N_VALUES, max_cases), dtype=np.float32), np.zeros(max_cases, dtype=np.int64),
            np.zeros(width, dtype=np.int32), np.zeros(max_cases, dtype=np.int64), np.zeros(2))


@njit(cache=True)
def new_column_sums(max_cases, width):
    """A world's float32 sums for the columnar memory: about (p + 1) SM of slot s at p in [buffer, p + 1, s].
    Not zeroed: a search reads only what an earlier search of the world wrote, the first search and position 0
    reading no earlier sum at all (``_shift_column``)."""
    return np.empty((2, width + 1, max_cases), dtype=np.float32)


G8 = 8.0 * UNIT / (1.0 - 8.0 * UNIT)


@njit(cache=True, _nrt=False, inline="always")
def _bound_terms(k, scale):
    """(r, a, b) of ``filter_bound`` for k pairs: its bound is x (1 + r) + a + b sqrt(x)."""
    delta = 4.0 * UNIT * scale * (1.0 + UNIT) + 2.0 ** -140
    gk = k * UNIT * (1.0 + 2.0 * k * UNIT)  # >= ku / (1 - ku) for ku <= 1/2
    r = (1.0 + G8 + gk + G8 * gk) * (1.0 + 1e-12) * (1.0 + 1e-9) - 1.0
    rho = (1.0 + G8) * (1.0 + gk) * (1.0 + 1e-9)
    return r, rho * 8.0 * k * delta * delta + 1e-30, rho * 2.0 * math.sqrt(8.0 * k) * delta * math.sqrt(1.0 + 1e-12)


@njit(cache=True, _nrt=False, inline="always")
def filter_bound(x, k, scale):
    """The largest float32 sum a match of k pairs can show when its exact sum (the flat scan's, float64) is at
    most x, every value of E and C within [-scale, scale]: a match whose float32 sum is above it has an exact
    sum above x.

    With u = 2^-24: rounding a value to float32 errs by at most u |v| (+ 2^-150 below float32's normal range),
    so each difference e_d - c_d, computed in float32 from rounded values, errs by at most
    delta = 4 u scale (1 + u) (+ 2^-140); a pair's 8 squared differences then differ from the exact ones by at
    most 2 sqrt(8 t) delta + 8 delta^2 in all (t the pair's exact sum), and summing them in float32, with or
    without fused multiply-adds, errs by at most g8 = 8u / (1 - 8u) of their sum. Over the k pairs of a match
    (sum S; sum_k sqrt(t_k) <= sqrt(k S)), and k float32 roundings of the running sum (gk = ku / (1 - ku): its
    k - 1 additions and the one rounding of an exact sum recomputed after a change),
    |S32 - S| <= (g8 + gk + g8 gk) S + (1 + g8)(1 + gk)(8 k delta^2 + 2 sqrt(8 k) delta sqrt(S)).
    The flat scan's float64 S is within 1e-12 of S relatively (about 9k float64 roundings), and the result
    is widened by 1e-9 for its own rounding, both far below the terms above."""
    r, a, b = _bound_terms(k, scale)
    return x * (1.0 + r) + a + b * math.sqrt(x)


@njit(cache=True, _nrt=False, inline="always")
def _beyond_bound(v, x, k, scale):
    """Whether the float32 sum v is above ``filter_bound(x, k, scale)``: first against a bound without the
    square root (sqrt(x) <= (x + 1) / 2), which most positions are above."""
    r, a, b = _bound_terms(k, scale)
    if v > x * (1.0 + r) + a + b * 0.5 * (x + 1.0):
        return True
    return v > x * (1.0 + r) + a + b * math.sqrt(x)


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


@njit(cache=True, _nrt=False, fastmath={"contract"})
def _shift_column(e, V, q, src, dst, m, first):
    """dst[s] = src[s] + (E(0) - C(q))^2 for the first m slots, in float32 (``e`` float32 values; the bound
    ``filter_bound`` allows fused multiply-adds); with ``first`` (position 0, or a world's first search, where
    the flat scan adds its zero sums) dst[s] = (E(0) - C(q))^2. In two loops of few arrays each, so that each
    vectorises (one loop over ten arrays needs more overlap checks than the compiler makes)."""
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
def least_bits(a, m):
    """The bits of the least of a[:m] (float32, never negative, so ordered as their int32 bits: an integer
    minimum the compiler vectorises, where a float one it does not); those of +inf for m = 0."""
    b = a.view(np.int32)
    lo = np.int32(INF_BITS)
    for s in range(m):
        v = b[s]
        lo = v if v < lo else lo
    return lo


@njit(cache=True, _nrt=False, inline="always")
def _as_float(bits, k):
    """Entry k of the int32 array ``bits`` read as the float32 it holds."""
    return bits.view(np.float32)[k]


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
def _count_within(col, m, top):
    """How many of col[:m] are at most ``top`` (a loop the compiler vectorises)."""
    c = 0
    for s in range(m):
        c += 1 if col[s] <= top else 0
    return c


@njit(cache=True, _nrt=False)
def mark_candidates(cols, sums_new, reach, known):
    """The slots not yet stamped by this search (``meta[2]``) with some position q whose float32 sum could be
    an exact sum of at most reach (q + 1) (``filter_bound``): stamped, into ``todo[:k]``; returns k. With
    the scale beyond ``SCALE_MAX`` (or not a number), every slot. A position whose only such sum is the slot
    ``known``'s (stamped already; -1 for none) is not looked at slot by slot."""
    cmeta, count, todo, least, stamp, scale = cols[0], cols[4], cols[6], cols[7], cols[8], cols[9]
    k = 0
    mark = cmeta[2]
    every = not scale[1] <= SCALE_MAX
    for q in range(count.shape[0] - 1):
        m = count[q]
        if m == 0:
            break
        col = sums_new[q + 1]
        top = np.float32(math.inf)
        if not every:
            x = reach * SKIP_SLACK * (q + 1.0)
            if _beyond_bound(_as_float(least, q), x, q + 1.0, scale[1]):
                continue
            tau = filter_bound(x, q + 1.0, scale[1])
            top = np.float32(tau * (1.0 + 2.0 ** -20))  # not below tau: a float32 sum <= tau is <= top
            if 0 <= known < m and col[known] <= top and _count_within(col, m, top) == 1:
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
        sm = row[p] / (p + 1.0)
        if sm < best or (sm == best and (n < bn or (n == bn and p < bp))):
            best = sm
            bn = n
            bp = p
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
    _search_scale(cols, (hist[head, 0], hist[head, 1], hist[head, 2], hist[head, 3],
                         hist[head, 4], hist[head, 5], hist[head, 6], hist[head, 7]))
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
            new[p + 1, s] = np.float32(row[p])
    # the float32 least match: its case's exact SMs bound the best from above
    top = math.inf
    tq = -1
    for q in range(width):
        m = count[q]
        if m == 0:
            break
        least[q] = least_bits(new[q + 1], m)
        v = _as_float(least, q) / (q + 1.0)
        if v < top:
            top = v
            tq = q
    out[0] = -1
    out[1] = -1
    if count[0] == 0:
        return math.inf
    s = 0
    if tq >= 0:  # (none only when no float32 sum is finite: every slot is then a candidate)
        bits = new[tq + 1].view(np.int32)
        while bits[s] != least[tq]:
            s += 1
    cols[8][s] = cmeta[2]
    best, bn, bp = _best_of_case(hist, hist_meta, ct, lengths, case_at[s], row, math.inf, case_at.shape[0], width)
    for j in range(mark_candidates(cols, new, best, s)):  # every match the upper bound leaves
        best, bn, bp = _best_of_case(hist, hist_meta, ct, lengths, case_at[todo[j]], row, best, bn, bp)
    out[0] = bn
    out[1] = bp
    return best


@njit(cache=True, _nrt=False)
def goal_candidates(cols, sums, clock, reach):
    """After this interval's ``retrieve_columns``: the slots (in ``todo[:k]``) of every case that could hold
    a match of SM at most ``reach``; returns k. A new stamp, so that the search's own candidates count again."""
    cols[0][2] += 1
    return mark_candidates(cols, sums[(clock[0] - 1) & 1], reach, -1)
