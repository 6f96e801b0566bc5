"""Many worlds in one jitted call: the control loop and the shortest path over a sequence.

A sequence's worlds are packed (``kernels.worldgen.generate_worlds``): obstacles
concatenated, world i's at ``offsets[i]:offsets[i + 1]``, one ``SCENE`` record each. The
loops call the same kernels as one world at a time (``control.navigate``,
``shortest.shortest_distance``) on the same arguments, so every result is the same, bit for
bit; they only save the Python call around each world. Each world's wall time is measured
around its ``navigate`` alone (``kernels.clock``).
"""

import numpy as np
from numba import njit

from sins_cli.kernels.clock import monotonic_ns
from sins_cli.kernels.control import navigate
from sins_cli.kernels.shortest import shortest_path


@njit(cache=True)
def navigate_worlds(first, last, which, offsets, obs_x, obs_y, obs_r, scenes, settings, library, peer, rng_states,
                    trace, outcomes, n_cases, mean_length, time_ns):
    """``navigate`` on world indices ``first .. last - 1``, one library (and ``peer``) carried
    through them in order; index i runs packed world ``which[i]`` (its obstacles at
    ``offsets[which[i]]:offsets[which[i] + 1]``, its ``scenes`` record) with the system stream
    ``rng_states[i:i + 1]`` (``rng.seed_state``, advanced in place). Writes ``outcomes[i]``, the
    library's case count and mean case length after the world (``n_cases``, ``mean_length``)
    and the world's wall time [ns]."""
    lengths = library[2]
    meta = library[3]
    for i in range(first, last):
        k = which[i]
        a = offsets[k]
        b = offsets[k + 1]
        t0 = monotonic_ns()
        navigate((obs_x[a:b], obs_y[a:b], obs_r[a:b]), scenes[k:k + 1], settings, library, peer,
                 rng_states[i:i + 1], trace, outcomes[i:i + 1])
        time_ns[i] = monotonic_ns() - t0
        n = meta[0]
        n_cases[i] = n
        if n > 0:
            total = 0.0
            for c in range(n):
                total += lengths[c]
            mean_length[i] = total / n
        else:
            mean_length[i] = 0.0


@njit(cache=True)
def shortest_worlds(offsets, obs_x, obs_y, obs_r, starts, goals, width, height, out):
    """``shortest.shortest_distance`` of every packed world into ``out`` (its ``shortest_path``'s
    length, called directly: one compiled layer fewer)."""
    for i in range(out.shape[0]):
        a = offsets[i]
        b = offsets[i + 1]
        d, _ = shortest_path(obs_x[a:b], obs_y[a:b], obs_r[a:b], starts[i, 0], starts[i, 1], goals[i, 0],
                             goals[i, 1], width, height)
        out[i] = d
