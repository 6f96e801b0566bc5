"""The on-line adaptation and learning module (sections 2.4.2-2.4.4).

A case library is plain arrays (see ``new_library`` in ``sins_cli.model.library``):

- ``cases``   float64[max_cases, max_size, 8]: C^n(q), q = 0 the oldest association
- ``lengths`` int64[max_cases]: l_C of each case (0 = slot unused)
- ``meta``    int64[1]: number of cases
- ``stats``   float64[max_cases, 4]: SM mean, SM variance, prediction mean, prediction variance
- ``used``    int64[max_cases, 2]: times retrieved (C_used), predictions recorded

The environment E is the circular history of ``sins_cli.kernels.perception``.
Choices the paper leaves open are ``docs/decisions.md`` D8-D14; each is a
kernel argument and a config value.
"""

import math

import numpy as np
from numba import njit

from sins_cli.kernels.perception import N_INPUTS, N_OUTPUTS, N_VALUES, history_row
from sins_cli.kernels.rng import next_uniform

RHO_TEXT = 0
RHO_LITERAL = 1
WEIGHTS_PRINTED = 0
WEIGHTS_RECENCY = 1
ALIGN_NEXT = 0
ALIGN_PRINTED = 1
SKIP_SLACK = 1.0 + 1e-12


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
    """(sums, clock, scratch) for ``retrieve_best_case``, fresh: ``run_world`` makes
    them at each world's start (tests and the benchmark call it alone)."""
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


@njit(cache=True, _nrt=False)
def recommended_position(lengths, n, p):
    """The case position whose outputs follow a match at p: p + 1, or the last
    association when the match is at the end of the case (D9)."""
    return min(p + 1, lengths[n] - 1)


@njit(cache=True, _nrt=False)
def adapt_schemas(cases, lengths, n, p, lo, hi, params):
    """adapt_schemas (section 2.4.3): Parameter_k = C_output_k(p_best + 1),
    mapped from [0, 1] back to each parameter's range."""
    q = recommended_position(lengths, n, p)
    for k in range(N_OUTPUTS):
        params[k] = lo[k] + cases[n, q, N_INPUTS + k] * (hi[k] - lo[k])


@njit(cache=True, _nrt=False)
def prediction_similarity(hist, hist_meta, cases, lengths, n, p):
    """How well the case predicted the situation that followed its match at p:
    sum over the inputs of (E_input(0) - C_input(p + 1))^2 (section 2.4.4, extend)."""
    q = recommended_position(lengths, n, p)
    head = hist_meta[0]
    s = 0.0
    for j in range(N_INPUTS):
        diff = hist[head, j] - cases[n, q, j]
        s += diff * diff
    return s


@njit(cache=True, _nrt=False)
def reinforce_schemas(cases, lengths, n, p, hist, hist_meta, lam, weights, align):
    """reinforce_schemas (section 2.4.4), read as an increment:

        C(i) += lambda / (i + 1) * (E(p_best - i) - C(i)),  i = 0..p_best

    for every input and output value, where E(p_best - i) exists. ``align``
    picks which situation the case is aligned to (D11): ALIGN_PRINTED uses p_best
    as printed; ALIGN_NEXT (default) uses p_best + 1, since learning happens one
    interval after retrieval and E(0) is the outcome of C(p_best + 1)'s
    recommendation. ``weights`` (D10): WEIGHTS_PRINTED divides by the case
    position + 1 as printed (the oldest association moves most);
    WEIGHTS_RECENCY divides by the age in E + 1 (the newest moves most).
    """
    if align == ALIGN_NEXT:
        top = recommended_position(lengths, n, p)
    else:
        top = p
    for q in range(top + 1):
        age = top - q
        if age >= hist_meta[1]:
            continue
        if weights == WEIGHTS_PRINTED:
            w = lam / (q + 1.0)
        else:
            w = lam / (age + 1.0)
        row = history_row(hist, hist_meta, age)
        for d in range(N_VALUES):
            cases[n, q, d] += w * (hist[row, d] - cases[n, q, d])


@njit(cache=True, _nrt=False)
def reject_value(collisions, velocity, max_velocity, alpha, beta, rho_mode):
    """rho of explore_schemas (section 2.4.4):
    rho = min(1, alpha * collisions + beta * term), with term = 1 - v / v_max
    (RHO_TEXT: lack of movement is what is bad, D8) or v / v_max (RHO_LITERAL,
    as printed)."""
    ratio = velocity / max_velocity
    if rho_mode == RHO_TEXT:
        term = 1.0 - ratio
    else:
        term = ratio
    return min(1.0, alpha * collisions + beta * term)


@njit(cache=True, _nrt=False)
def explore_schemas(cases, lengths, n, p, rho, rng_state, case_range):
    """explore_schemas (section 2.4.4): move the outputs at p_best + 1 towards a
    random value, C = (1 - rho) C + rho random. With ``case_range`` false the
    random value is uniform over the allowed range (0-1 normalised); with it
    true it is uniform between the case's own minimum and maximum of that
    output, as the paper prints random(min C_output_k, max C_output_k) (D29)."""
    q = recommended_position(lengths, n, p)
    for k in range(N_OUTPUTS):
        r = next_uniform(rng_state)
        if case_range:
            lo = cases[n, 0, N_INPUTS + k]
            hi = lo
            for i in range(1, lengths[n]):
                v = cases[n, i, N_INPUTS + k]
                lo = v if v < lo else lo
                hi = v if v > hi else hi
            r = lo + r * (hi - lo)
        cases[n, q, N_INPUTS + k] = (1.0 - rho) * cases[n, q, N_INPUTS + k] + rho * r


@njit(cache=True, _nrt=False)
def extend_case(cases, lengths, n):
    """extend_case (section 2.4.4): duplicate the case's last association,
    C(p_best + 2) = C(p_best + 1). The caller checks the trigger and max-size."""
    last = lengths[n] - 1
    for d in range(N_VALUES):
        cases[n, last + 1, d] = cases[n, last, d]
    lengths[n] = last + 2


@njit(cache=True, _nrt=False)
def create_case(cases, lengths, meta, stats, used, hist, hist_meta):
    """create_case (section 2.4.4): a new case of one association, C(0) = E(0).
    Returns its index; the caller checks that the library has room."""
    n = meta[0]
    replace_case(cases, lengths, stats, used, hist, hist_meta, n)
    meta[0] = n + 1
    return n


@njit(cache=True, _nrt=False)
def replace_case(cases, lengths, stats, used, hist, hist_meta, n):
    """Write case n afresh as one association, C(0) = E(0), with no past
    (create_case's body; also the replacement of a full library's case, D31)."""
    head = hist_meta[0]
    for d in range(N_VALUES):
        cases[n, 0, d] = hist[head, d]
    lengths[n] = 1
    for s in range(4):
        stats[n, s] = 0.0
    used[n, 0] = 0
    used[n, 1] = 0


@njit(cache=True, _nrt=False)
def least_used_case(used, meta):
    """The case retrieved fewest times (ties: the lowest index), for replacement (D31)."""
    best = 0
    for n in range(1, meta[0]):
        if used[n, 0] < used[best, 0]:
            best = n
    return best


@njit(cache=True, _nrt=False)
def is_poor_match(stats, used, n, sm, min_uses):
    """The relative similarity criterion for create_case: the match is worse than
    the case's past mean by more than one standard deviation. A case retrieved
    fewer than ``min_uses`` times (at least 1) has too little past to compare
    with and is kept (D12, D30)."""
    if used[n, 0] < max(1, min_uses):
        return False
    return sm > stats[n, 0] + math.sqrt(stats[n, 1])


@njit(cache=True, _nrt=False)
def is_good_prediction(stats, used, n, pred):
    """The relative similarity criterion for extend_case: the prediction is within
    one standard deviation of the case's mean predictive similarity (a first
    prediction counts as good, D12)."""
    if used[n, 1] == 0:
        return True
    return pred <= stats[n, 2] + math.sqrt(stats[n, 3])
