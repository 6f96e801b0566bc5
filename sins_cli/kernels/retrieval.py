"""Case retrieval and matching (section 2.4.2): SM(E, C, p) and retrieve_best_case.

A case library is plain arrays (see ``new_library`` in ``sins_cli.model.library``):

- ``cases``   float64[max_cases, max_size, 8]: C^n(q), q = 0 the oldest association
- ``ct``      float64[max_cases, 8, W]: the storage behind ``cases``, transposed, so that
  retrieval reads one value of all of a case's positions contiguously
- ``lengths`` int64[max_cases]: l_C of each case (0 = slot unused)
- ``meta``    int64[1]: number of cases
- ``stats``   float64[max_cases, 4]: SM mean, SM variance, prediction mean, prediction variance
- ``used``    int64[max_cases, 2]: times retrieved (C_used), predictions recorded

The environment E is the circular history of ``sins_cli.kernels.perception``. The
incremental search and its exactness are ``docs/decisions.md`` D15.
"""

import math

import numpy as np
from numba import njit

from sins_cli.kernels.perception import N_VALUES, history_row


@njit(cache=True, _nrt=False, inline="always")
def association_distance(hist, row, cases, n, q):
    """Sum over the 8 values of (E(i) - C^n(q))^2, E(i) being ``hist[row]``."""
    s = 0.0
    for d in range(N_VALUES):
        diff = hist[row, d] - cases[n, q, d]
        s += diff * diff
    return s


@njit(cache=True, _nrt=False)
def similarity_sum(hist, hist_meta, cases, n, p):
    """(p + 1) * SM(E, C^n, p): the squared differences of E(i) and C^n(p - i) for
    i = 0..min(p, l_E - 1), summed from the oldest pair (i = min(p, l_E - 1)) to the
    newest (i = 0). That order lets ``retrieve_best_case`` update the sums
    incrementally with bit-identical results (D15)."""
    s = 0.0
    top = min(p, hist_meta[1] - 1)
    if top < 0:
        return s
    cap = hist.shape[0]
    row = history_row(hist, hist_meta, top)
    for i in range(top, -1, -1):
        s += association_distance(hist, row, cases, n, p - i)
        row += 1  # E(i - 1) is the next row of the circular buffer
        if row == cap:
            row = 0
    return s


@njit(cache=True, _nrt=False)
def similarity_metric(hist, hist_meta, cases, n, p):
    """SM(E, C, p), section 2.4.2, with w_j = w_k = 1: the sum of squared
    differences of the environment's and the case's vectors aligned at position
    p, divided by p + 1. Lower is more similar."""
    return similarity_sum(hist, hist_meta, cases, n, p) / (p + 1.0)


@njit(cache=True, _nrt=False)
def update_match_stats(mean, var, used, x):
    """The running mean and variance of section 2.4.2 after one more value x.

    new mean = (used * mean + x) / (used + 1)
    new var  = (used - 1) / used * var + (new mean - mean)^2 + (x - new mean)^2 / used
    (the sample variance, ddof = 1); with used = 0 the mean is x and the
    variance 0. Returns (new mean, new var); the caller increments ``used``.
    """
    if used == 0:
        return x, 0.0
    new_mean = (used * mean + x) / (used + 1.0)
    dm = new_mean - mean
    dx = x - new_mean
    new_var = (used - 1.0) / used * var + dm * dm + dx * dx / used
    return new_mean, new_var


def padded_width(max_size):
    """Positions a library stores per case (``Library.ct``): max_size rounded up
    to a multiple of 8, so that per-position loops run on whole SIMD vectors."""
    return (max_size + 7) // 8 * 8


@njit(cache=True)
def new_retrieval_state(max_cases, width):
    """(sums, clock, scratch) for ``retrieve_best_case``, fresh: the control loop
    makes them at each world's start (tests and the benchmark call it alone)."""
    return (np.zeros((2, max_cases, width + 1)), np.zeros(1, dtype=np.int64), np.zeros((2, width + 4)))



# "sum > best * (p + 1) * SKIP_SLACK" proves sum / (p + 1) > best: the relative
# slack of 1e-12 exceeds every rounding error of the product (D15)
SKIP_SLACK = 1.0 + 1e-12


@njit(cache=True, _nrt=False, inline="always")
def _row_values(hist, row):
    """The 8 values of one history row, as a tuple."""
    return (hist[row, 0], hist[row, 1], hist[row, 2], hist[row, 3],
            hist[row, 4], hist[row, 5], hist[row, 6], hist[row, 7])


@njit(cache=True, _nrt=False, inline="always")
def _case_columns(ct, n):
    """The 8 value rows of case n in the transposed storage: column d holds value d
    of every position."""
    return (ct[n, 0], ct[n, 1], ct[n, 2], ct[n, 3], ct[n, 4], ct[n, 5], ct[n, 6], ct[n, 7])


@njit(cache=True, _nrt=False, inline="always")
def _squared_distance(e, c, q):
    """``association_distance`` of the values ``e`` and position q of the columns
    ``c``: the 8 squared differences added in the same order."""
    x = e[0] - c[0][q]
    s = x * x
    x = e[1] - c[1][q]
    s += x * x
    x = e[2] - c[2][q]
    s += x * x
    x = e[3] - c[3][q]
    s += x * x
    x = e[4] - c[4][q]
    s += x * x
    x = e[5] - c[5][q]
    s += x * x
    x = e[6] - c[6][q]
    s += x * x
    x = e[7] - c[7][q]
    s += x * x
    return s


@njit(cache=True, _nrt=False, inline="always")
def recompute_row(hist, hist_meta, ct, n, length, row_out):
    """Every ``similarity_sum`` of one case, on the transposed storage ``ct``, into
    ``row_out[p]`` (float64[W + 4]): for each E(i), oldest first, add its pair with
    C(p - i) to every position p >= i, all positions of a row at once (one SIMD
    lane each). The terms reach each sum in the same order and each term sums its
    8 squared differences in the same order, so the values are identical."""
    for p in range(length + 4):
        row_out[p] = 0.0
    top = min(length - 1, hist_meta[1] - 1)
    if top < 0:
        return
    cap = hist.shape[0]
    row = history_row(hist, hist_meta, top)
    c = _case_columns(ct, n)
    for i in range(top, -1, -1):
        e = _row_values(hist, row)
        dst = row_out[i:]
        for q in range(length - i):
            dst[q] += _squared_distance(e, c, q)
        row += 1
        if row == cap:
            row = 0


@njit(cache=True, _nrt=False)
def exact_sum(hist, hist_meta, ct, n, p):
    """(p + 1) SM of case n at p, on the transposed storage: ``recompute_row``'s value at p bit for bit (its
    pairs, oldest first, each summing its 8 squared differences in the same order), at the cost of the p + 1
    pairs of one position."""
    top = min(p, hist_meta[1] - 1)
    s = 0.0
    if top < 0:
        return s
    cap = hist.shape[0]
    row = history_row(hist, hist_meta, top)
    c = _case_columns(ct, n)
    for i in range(top, -1, -1):
        s += _squared_distance(_row_values(hist, row), c, p - i)
        row += 1
        if row == cap:
            row = 0
    return s


@njit(cache=True, _nrt=False, inline="always")
def shift_row(hist, head, ct, n, length, src, dst):
    """The incremental step for a case unchanged since the previous interval:
    dst[p + 1] = src[p] + (E(0) - C(p))^2, i.e. the sum at p is the sum at p - 1 one
    interval earlier (src[0] is always 0) plus the one new pair, summed over the 8
    values in order as in ``association_distance``; one position per SIMD lane."""
    e = _row_values(hist, head)
    c = _case_columns(ct, n)
    out = dst[1:]
    for p in range((length + 3) // 4 * 4):
        out[p] = src[p] + _squared_distance(e, c, p)


@njit(cache=True, _nrt=False)
def retrieve_best_case(hist, hist_meta, ct, lengths, meta, fresh, incremental, sums, clock, scratch, out):
    """retrieve_best_case (section 2.4.2): the (n_best, p_best) minimising
    SM(E, C^n, p) over every case n and every position 0 <= p <= l_C - 1, by
    exhaustive search; ties go to the lowest n, then the lowest p. Call it once
    per control interval, after ``perceive``. Writes (n_best, p_best) into ``out``
    and returns the best SM (inf with an empty library).

    ``ct`` is the library's transposed storage (``sins_cli.model.library.Library``).
    ``sums`` (float64[2, max_cases, W + 1], zero at a world's start) holds
    (p + 1) * SM of every case and position at column p + 1, in two buffers used
    in turn (``clock``, int64[1], counts the searches); column 0 stays 0. With
    ``incremental`` true, a case whose ``fresh[n]`` flag is set was unchanged
    since the previous search, so its sum at p follows from its sum at p - 1 one
    interval earlier plus the one new pair (E(0), C(p)) (``shift_row``); other
    cases are recomputed in full (``recompute_row``). The minimum SM is the
    minimum over p of (the minimum sum at p) / (p + 1), division being monotone;
    the first (n, p) reaching it is then found by a scan that divides only where
    the sum can reach it. ``scratch`` is float64[2, W + 4]. The results are
    identical to ``similarity_metric`` everywhere (D15).
    """
    head = hist_meta[0]
    cur = clock[0] & 1
    clock[0] += 1
    old = sums[1 - cur]
    new = sums[cur]
    lane = scratch[0]
    row = scratch[1]
    width = ct.shape[2]
    for p in range(width):
        lane[p] = math.inf
    for n in range(meta[0]):
        length = lengths[n]
        dst = new[n]
        if incremental and fresh[n]:
            shift_row(hist, head, ct, n, length, old[n], dst)
        else:
            recompute_row(hist, hist_meta, ct, n, length, row)
            for p in range(length):
                dst[p + 1] = row[p]
        fresh[n] = True
        sums_n = dst[1:]
        for p in range(length):
            v = sums_n[p]
            lane[p] = v if v < lane[p] else lane[p]
    best = math.inf
    for p in range(width):
        sm = lane[p] / (p + 1.0)
        best = sm if sm < best else best
    out[0] = -1
    out[1] = -1
    if best == math.inf:
        return best
    bound = best * SKIP_SLACK
    for n in range(meta[0]):
        sums_n = new[n, 1:]
        length = lengths[n]
        near = 0
        for p in range(length):
            near += 1 if sums_n[p] <= bound * (p + 1.0) else 0
        if near == 0:
            continue
        for p in range(length):
            v = sums_n[p]
            if v <= bound * (p + 1.0) and v / (p + 1.0) == best:
                out[0] = n
                out[1] = p
                return best
    return best
