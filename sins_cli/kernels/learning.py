"""Adaptation and learning (sections 2.4.3-2.4.4): adapt_schemas, and the four ways
SINS learns (reinforce_schemas, explore_schemas, extend_case, create_case) with the
relative similarity criteria that choose between them (Table 1).

The case library's arrays are described in ``sins_cli.kernels.retrieval``; the
environment E is the circular history of ``sins_cli.kernels.perception``. Choices
the paper leaves open are ``docs/decisions.md`` D8-D14 and D29-D31; each is a
kernel argument and a config value.
"""

import math

from numba import njit

from sins_cli.kernels.perception import N_INPUTS, N_OUTPUTS, N_VALUES, history_row
from sins_cli.kernels.retrieval import update_match_stats
from sins_cli.kernels.rng import next_uniform

from sins_cli.kernels.codes import (ALIGN_NEXT, ALIGN_PRINTED, RHO_LITERAL, RHO_TEXT,  # noqa: F401
                                    WEIGHTS_PRINTED, WEIGHTS_RECENCY)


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
def create_case(cases, lengths, meta, stats, used, hist, hist_meta, copies=False):
    """create_case (section 2.4.4): a new case, C(0) = E(0) (or, with ``copies``, the whole environment history,
    D141). Returns its index; the caller checks that the library has room."""
    n = meta[0]
    replace_case(cases, lengths, stats, used, hist, hist_meta, n, copies)
    meta[0] = n + 1
    return n


@njit(cache=True, _nrt=False)
def replace_case(cases, lengths, stats, used, hist, hist_meta, n, copies=False):
    """Write case n afresh with no past (create_case's body; also the replacement of a full library's case,
    D31): one association, C(0) = E(0); with ``copies`` (D141) "the sequence of associations in the current
    environmental representation" copied, oldest first, C(j) = E(L - 1 - j) for the history's L associations
    (at most max-size), so that the current situation is the case's last position."""
    length = 1
    if copies:
        length = max(1, min(hist_meta[1], hist.shape[0]))
    for j in range(length):
        row = history_row(hist, hist_meta, length - 1 - j)
        for d in range(N_VALUES):
            cases[n, j, d] = hist[row, d]
    lengths[n] = length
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


# --- the decisions of Table 1 -------------------------------------------------------------------

@njit(cache=True, _nrt=False)
def is_good_outcome(collisions, velocity, good_motion, max_step):
    """Table 1's "outcome was good" (section 2.4.4: collisions are undesirable, as is
    lack of movement): no virtual collision over the interval and a mean velocity
    [u/step] of at least ``good_motion`` x max_step (D13)."""
    return collisions == 0 and velocity >= good_motion * max_step


@njit(cache=True, _nrt=False)
def at_end_of_sequence(lengths, n, p):
    """Table 1's "at end of sequence": the match at p recommended the case's last association."""
    return recommended_position(lengths, n, p) == lengths[n] - 1


@njit(cache=True, _nrt=False)
def record_prediction(hist, hist_meta, cases, lengths, stats, used, n, p):
    """Judge and record how well case n, matched at p one interval ago, predicted the
    situation E(0) that followed (section 2.4.4, extend): returns Table 1's
    "prediction is good" (``is_good_prediction``, against the case's past), then adds
    the prediction to the case's running mean and variance."""
    pred = prediction_similarity(hist, hist_meta, cases, lengths, n, p)
    good = is_good_prediction(stats, used, n, pred)
    m, v = update_match_stats(stats[n, 2], stats[n, 3], used[n, 1], pred)
    stats[n, 2] = m
    stats[n, 3] = v
    used[n, 1] += 1
    return good


@njit(cache=True, _nrt=False)
def record_match(stats, used, n, sm, min_uses, after_update=False):
    """Judge and record the best match (section 2.4.2): returns Table 1's "best case is
    not a good match" (``is_poor_match`` against the case's past; true with no case,
    n = -1), then adds SM to the case's running mean and variance and counts the use.
    With ``after_update`` the test reads the statistics with this match already in them
    (Table 1's order: retrieve_best_case updates them before create is decided); a case
    used fewer than ``min_uses`` times before is kept either way."""
    if n < 0:
        return True
    past = used[n, 0]
    poor = is_poor_match(stats, used, n, sm, min_uses)
    m, v = update_match_stats(stats[n, 0], stats[n, 1], used[n, 0], sm)
    stats[n, 0] = m
    stats[n, 1] = v
    used[n, 0] += 1
    if after_update:
        return past >= max(1, min_uses) and sm > m + math.sqrt(v)
    return poor


@njit(cache=True, _nrt=False)
def learn_new_case(cases, lengths, meta, stats, used, hist, hist_meta, n_best, replacement, copies=False):
    """create_case (section 2.4.4) where the library has room; in a full library, with
    ``replacement``, the least used case is rewritten instead (D31). Returns the new
    case's index, or -1 when no case was made (a full library, no replacement)."""
    if meta[0] < cases.shape[0]:
        return create_case(cases, lengths, meta, stats, used, hist, hist_meta, copies)
    if n_best >= 0 and replacement:
        n = least_used_case(used, meta)
        replace_case(cases, lengths, stats, used, hist, hist_meta, n, copies)
        return n
    return -1
