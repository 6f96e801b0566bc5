"""Goal-directed selection of a case: the paper's future work (section 4; docs/decisions.md D90).

"In our current implementation, the system always uses the sequence of associations most similar to the
current environment [...] One such criterion we are currently exploring is selecting the sequence of
associations that is likely to result in a desired environmental configuration." With
``sins.selection=goal``, once retrieve_best_case has found the most similar match (n_best, p_best) and the
relative similarity criterion has accepted it (not a poor match, section 2.4.4), SINS chooses, among the
matches that criterion accepts as well, the one whose predicted next situation, the inputs of the
association it recommends (C_input(p + 1), D9), is nearest the desired one ``sins.goal_target``:

- a match (n, p) is accepted when SM(E, C^n, p) is within the best case's bound (mean + one standard
  deviation of its past SMs, ``acceptance_bound``) and within case n's own bound; a case with too little
  past to be judged (fewer than ``create_min_uses`` uses, D30) is judged by the best match's SM itself, so
  it is accepted only at a tie with the best;
- the goal distance is sum_j (C_input_j(q) - target_j)^2 over the four inputs, q = p + 1 (or the last
  association); ties go to the lower SM, then the lowest n, then the lowest p. The best match is always
  accepted, so there is always a choice.
"""

import math

from numba import njit

from sins_cli.kernels.learning import recommended_position
from sins_cli.kernels.perception import N_INPUTS
from sins_cli.kernels.memory import case_sum
from sins_cli.kernels.memory_columns import goal_candidates
from sins_cli.kernels.retrieval import SKIP_SLACK, recompute_row

from sins_cli.kernels.codes import SELECT_GOAL, SELECT_SIMILAR  # noqa: F401


@njit(cache=True, _nrt=False)
def acceptance_bound(stats, used, n, sm_best, min_uses):
    """The largest SM the poor-match criterion (``learning.is_poor_match``) accepts for case n: the mean
    plus one standard deviation of its past SMs; ``sm_best`` for a case with too little past (D90)."""
    if used[n, 0] < max(1, min_uses):
        return sm_best
    return stats[n, 0] + math.sqrt(stats[n, 1])


@njit(cache=True, _nrt=False)
def goal_distance(ct, lengths, n, p, target):
    """Sum over the four inputs of (C_input_j(q) - target_j)^2, q the association a match at p recommends
    (D9): how far the situation the case predicts is from the desired one."""
    q = recommended_position(lengths, n, p)
    s = 0.0
    for j in range(N_INPUTS):
        diff = ct[n, j, q] - target[j]
        s += diff * diff
    return s


@njit(cache=True, _nrt=False)
def consider_case(ct, lengths, stats, used, min_uses, sm_best, reach, target, n, row, pick):
    """Every accepted match of case n (``row[p]`` = (p + 1) SM at p, as retrieval sums it) against the
    choice so far ``pick`` = (goal distance, SM, n, p): the least goal distance wins, then the lower SM,
    the lowest n, the lowest p."""
    length = lengths[n]
    own = min(reach, acceptance_bound(stats, used, n, sm_best, min_uses))
    slack = own * SKIP_SLACK
    for p in range(length):
        v = row[p]
        if v > slack * (p + 1.0):
            continue
        sm = v / (p + 1.0)
        if sm > own:
            continue
        g = goal_distance(ct, lengths, n, p, target)
        if g < pick[0] or (g == pick[0] and (sm < pick[1] or (sm == pick[1] and (
                n < pick[2] or (n == pick[2] and p < pick[3]))))):
            pick[0] = g
            pick[1] = sm
            pick[2] = n
            pick[3] = p


@njit(cache=True, _nrt=False)
def goal_case_near(hist, hist_meta, ct, lengths, index, best_case, row, stats, used, min_uses, sm_best, reach, target,
                   pick):
    """The goal-directed choice over the approximate memory (``kernels.memory_near``, D94), after
    ``retrieve_near`` this interval: among the accepted matches of the best case and of the cases of the
    positions that search found nearest E(0) (not every case: the choice is approximate too)."""
    _start_pick(pick)
    near = index[-2]
    nkey = near[12]
    width = ct.shape[2]
    count = near[0][11]
    for j in range(-1, count):
        n = best_case if j < 0 else near[16][nkey[j]]
        seen = j >= 0 and n == best_case
        for i in range(j):
            seen = seen or near[16][nkey[i]] == n
        if seen:
            continue
        for p in range(lengths[n]):
            row[p] = case_sum(hist, hist_meta, ct, n, p, reach * SKIP_SLACK * (p + 1.0))
        consider_case(ct, lengths, stats, used, min_uses, sm_best, reach, target, n, row, pick)


@njit(cache=True, _nrt=False)
def _start_pick(pick):
    pick[0] = math.inf
    pick[1] = math.inf
    pick[2] = -1.0
    pick[3] = -1.0


@njit(cache=True, _nrt=False)
def goal_case_flat(sums, ct, lengths, meta, stats, used, min_uses, sm_best, reach, target, pick):
    """The goal-directed choice over the flat memory: ``sums`` (float64[max_cases, W + 1]) is the buffer the
    last ``retrieve_best_case`` wrote, (p + 1) SM of case n at p in column p + 1."""
    _start_pick(pick)
    for n in range(meta[0]):
        consider_case(ct, lengths, stats, used, min_uses, sm_best, reach, target, n, sums[n, 1:], pick)


@njit(cache=True, _nrt=False)
def goal_case_indexed(hist, hist_meta, ct, lengths, index, walk, row, stats, used, min_uses, sm_best, reach, target,
                      pick):
    """The goal-directed choice over the indexed memory (``kernels.memory``), after ``retrieve_indexed`` this
    interval: only the leaves whose bound reaches ``reach`` can hold an accepted match; their cases' SMs are
    computed as the flat scan computes them, so the choice is the flat memory's."""
    _start_pick(pick)
    members, count = index[2], index[3]
    least = walk[2]
    for leaf in range(index[0][0]):
        if least[leaf] > reach * SKIP_SLACK:
            continue
        for k in range(count[leaf]):
            n = members[leaf, k]
            for p in range(lengths[n]):
                row[p] = case_sum(hist, hist_meta, ct, n, p, reach * SKIP_SLACK * (p + 1.0))
            consider_case(ct, lengths, stats, used, min_uses, sm_best, reach, target, n, row, pick)


@njit(cache=True, _nrt=False)
def goal_case_columns(hist, hist_meta, cols, sums, clock, ct, lengths, meta, row, stats, used, min_uses, sm_best, reach,
                      target, pick):
    """The goal-directed choice over the columnar memory (``kernels.memory_columns``, D97, D99), after
    ``retrieve_columns`` this interval: only the cases whose float32 sums could reach ``reach`` can hold an
    accepted match; their SMs are computed as the flat scan computes them, so the choice is the flat memory's."""
    _start_pick(pick)
    case_at, todo = cols[2], cols[6]
    for j in range(goal_candidates(cols, sums, clock, reach)):
        n = case_at[todo[j]]
        recompute_row(hist, hist_meta, ct, n, lengths[n], row)
        consider_case(ct, lengths, stats, used, min_uses, sm_best, reach, target, n, row, pick)
