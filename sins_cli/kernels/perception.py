"""perceive (section 2.4.1): the environment's history of associations.

An association is 8 normalised values: the four inputs (Obstacle-Density,
Absolute-Motion, Relative-Motion, Motion-Towards-Goal) averaged over the last
control interval, then the four outputs (Obstacle-Gain, Goal-Gain, Noise-Gain,
Noise-Persistence) used during it, each mapped to [0, 1] by its allowed range.
The sensors are defined in ``docs/decisions.md`` (D7).

The history is a circular buffer (the paper's footnote 1): ``hist`` is
float64[capacity, 8] and ``hist_meta`` int64[2] = (head, length); E(0), the
newest association, sits at row ``head`` and E(i) at ``(head - i) % capacity``.
"""

from numba import njit

N_INPUTS = 4
N_OUTPUTS = 4
N_VALUES = N_INPUTS + N_OUTPUTS


@njit(cache=True, _nrt=False)
def clip01(x):
    if x < 0.0:
        return 0.0
    if x > 1.0:
        return 1.0
    return x


@njit(cache=True, _nrt=False)
def normalise_params(params, lo, hi, out):
    """Schema parameters -> output values in [0, 1] by their allowed ranges."""
    for k in range(N_OUTPUTS):
        out[k] = clip01((params[k] - lo[k]) / (hi[k] - lo[k]))


@njit(cache=True, _nrt=False)
def denormalise_params(values, lo, hi, params):
    """Output values in [0, 1] -> schema parameters."""
    for k in range(N_OUTPUTS):
        params[k] = lo[k] + values[k] * (hi[k] - lo[k])


@njit(cache=True, _nrt=False, inline="always")
def history_row(hist, hist_meta, i):
    """Row index of E(i), i control intervals back (0 = newest, 0 <= i < capacity)."""
    row = hist_meta[0] - i
    if row < 0:
        row += hist.shape[0]
    return row


@njit(cache=True, _nrt=False)
def perceive(hist, hist_meta, density_sum, motion_sum, net_displacement, goal_progress,
             steps_in_interval, max_step, params, lo, hi):
    """Shift the history one interval back and write the new association E(0).

    density_sum: sum over the interval of per-step obstacle density in [0, 1];
    motion_sum: sum of per-step distance moved / max_step;
    net_displacement: |position now - position at the interval's start| [u];
    goal_progress: goal distance at the start minus goal distance now [u].
    """
    cap = hist.shape[0]
    head = (hist_meta[0] + 1) % cap
    hist_meta[0] = head
    if hist_meta[1] < cap:
        hist_meta[1] += 1
    t = float(steps_in_interval)
    reach = t * max_step
    hist[head, 0] = clip01(density_sum / t)
    hist[head, 1] = clip01(motion_sum / t)
    hist[head, 2] = clip01(net_displacement / reach)
    hist[head, 3] = clip01(0.5 * (goal_progress / reach + 1.0))
    for k in range(N_OUTPUTS):
        hist[head, N_INPUTS + k] = clip01((params[k] - lo[k]) / (hi[k] - lo[k]))
