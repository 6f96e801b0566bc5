"""A contextual bandit, a peer of SINS: Thompson sampling (Thompson 1933; Chapelle & Li
2011) over a fixed set of schema-parameter vectors, one Beta posterior per (context,
arm) (D46).

The context is SINS's perception of the control interval just ended (section 2.4.1,
``perception.perceive``): its four inputs, each cut into ``bins`` equal bins of [0, 1],
so ``bins**4`` contexts, plus one more, ``start_context``, for a world's first interval
when nothing has been perceived yet. At the end of each control interval the arm
played during it is credited with Table 1's outcome (``learning.is_good_outcome``, the
signal SINS learns from: a success adds one to its alpha, a failure to its beta), then
each arm's success rate is drawn from its Beta posterior in the new context and the
arm with the largest draw sets the schema parameters of the next interval.

The state is two arrays: ``arms`` float64[n_arms, 4] (the parameter vectors, the
kernels' order) and ``posterior`` float64[n_contexts, n_arms, 2] (alpha, beta),
carried across the worlds of a sequence as SINS's case library is. The draws use the
system's own random stream (``kernels.rng``).
"""

import math

from numba import njit

from sins_cli.kernels.learning import is_good_outcome
from sins_cli.kernels.perception import N_INPUTS, perceive
from sins_cli.kernels.rng import next_uniform


def n_contexts(bins: int) -> int:
    """Contexts of ``bins`` bins per input, with the start context."""
    return bins ** N_INPUTS + 1


@njit(cache=True, _nrt=False)
def start_context(posterior):
    """The context of a world's first interval: the last one."""
    return posterior.shape[0] - 1


@njit(cache=True, _nrt=False)
def context_of(inputs, bins):
    """The context of four perceived inputs in [0, 1] (an association's first values):
    input k in bin min(floor(x * bins), bins - 1), the bins read as digits base ``bins``."""
    context = 0
    scale = 1
    for k in range(N_INPUTS):
        b = min(int(math.floor(inputs[k] * bins)), bins - 1)
        context += max(b, 0) * scale
        scale *= bins
    return context


@njit(cache=True, _nrt=False)
def next_normal(rng_state):
    """A standard normal draw (Box-Muller, one of the pair)."""
    u1 = 1.0 - next_uniform(rng_state)  # in (0, 1]: its log is finite
    u2 = next_uniform(rng_state)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@njit(cache=True, _nrt=False)
def next_gamma(shape, rng_state):
    """A Gamma(shape, 1) draw (Marsaglia & Tsang 2000; shape < 1 by the boost u**(1/shape))."""
    boost = 1.0
    if shape < 1.0:
        boost = (1.0 - next_uniform(rng_state)) ** (1.0 / shape)
        shape += 1.0
    d = shape - 1.0 / 3.0
    c = 1.0 / math.sqrt(9.0 * d)
    while True:
        x = next_normal(rng_state)
        v = 1.0 + c * x
        if v <= 0.0:
            continue
        v = v * v * v
        u = 1.0 - next_uniform(rng_state)
        if math.log(u) < 0.5 * x * x + d - d * v + d * math.log(v):
            return boost * d * v


@njit(cache=True, _nrt=False)
def next_beta(a, b, rng_state):
    """A Beta(a, b) draw, as Gamma(a) / (Gamma(a) + Gamma(b))."""
    x = next_gamma(a, rng_state)
    y = next_gamma(b, rng_state)
    return x / (x + y)


@njit(cache=True, _nrt=False)
def choose_arm(posterior, context, rng_state):
    """Thompson sampling: the arm whose draw from its Beta posterior in ``context`` is largest
    (the first of equal draws)."""
    best = 0
    best_draw = -1.0
    for arm in range(posterior.shape[1]):
        draw = next_beta(posterior[context, arm, 0], posterior[context, arm, 1], rng_state)
        if draw > best_draw:
            best = arm
            best_draw = draw
    return best


@njit(cache=True, _nrt=False)
def credit_arm(posterior, context, arm, good):
    """The Beta posterior's update: a good outcome adds one to alpha, a bad one to beta."""
    if good:
        posterior[context, arm, 0] += 1.0
    else:
        posterior[context, arm, 1] += 1.0


@njit(cache=True, _nrt=False)
def play_arm(arms, arm, params):
    """The schema parameters of ``arm``."""
    for k in range(arms.shape[1]):
        params[k] = arms[arm, k]


@njit(cache=True, _nrt=False)
def start_world(peer, rng_state, params, previous):
    """A world's first choice: an arm for ``start_context``; ``previous`` (int64[2]) becomes
    (that context, the arm)."""
    arms, posterior = peer
    context = start_context(posterior)
    arm = choose_arm(posterior, context, rng_state)
    play_arm(arms, arm, params)
    previous[0] = context
    previous[1] = arm


@njit(cache=True, _nrt=False)
def bandit_interval(cfg, peer, probe, interval, lo, hi, params, rng_state, previous):
    """The end of one control interval: perceive it, credit the arm played in its context
    with its outcome, choose the next arm in the context just perceived.

    ``peer`` = (arms, posterior); ``probe`` = (hist, hist_meta), a one-row history that
    ``perceive`` writes the interval's association into; ``interval`` = (density_sum,
    motion_sum, net displacement [u], goal progress [u], steps, virtual collisions), as
    ``control.sins_interval`` takes it; ``previous`` = (context, arm) of the interval
    just ended, then of the next.
    """
    arms, posterior = peer
    hist, hist_meta = probe
    density_sum, motion_sum, net, progress, steps, collisions = interval
    perceive(hist, hist_meta, density_sum, motion_sum, net, progress, steps, cfg.max_step, params, lo, hi)
    good = is_good_outcome(collisions, net / steps, cfg.good_motion, cfg.max_step)
    credit_arm(posterior, previous[0], previous[1], good)
    context = context_of(hist[hist_meta[0]], cfg.bandit_bins)
    arm = choose_arm(posterior, context, rng_state)
    play_arm(arms, arm, params)
    previous[0] = context
    previous[1] = arm
