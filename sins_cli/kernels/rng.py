"""A small explicit random stream for numba kernels.

numba's ``np.random`` keeps hidden per-thread state; the kernels instead carry
their state in a one-element int64 array, seeded from a ``SeedSequence``, so a
world replays identically in the jitted kernel and its ``.py_func`` twin and in
any process. The generator is Marsaglia's xorshift32 (period 2**32 - 1), ample
for noise directions and exploration draws of a world of at most a few
thousand steps.
"""

from numba import njit

_M32 = 0xFFFFFFFF


@njit(cache=True, _nrt=False)
def next_uniform(state):
    """Advance ``state`` (int64[1], nonzero, < 2**32) and return a float in [0, 1)."""
    x = state[0]
    x ^= (x << 13) & _M32
    x ^= x >> 17
    x ^= (x << 5) & _M32
    state[0] = x
    return x / 4294967296.0


def seed_state(seed_sequence):
    """An int64[1] state for ``next_uniform`` from a ``numpy.random.SeedSequence``."""
    import numpy as np

    value = int(seed_sequence.generate_state(1, dtype=np.uint32)[0])
    if value == 0:
        value = 0x9E3779B9
    return np.array([value], dtype=np.int64)
