"""One world's control loop timed by the CPU clock of its thread, inside jitted code (the timing run, D65).

``thread_cpu_ns()`` is ``time.thread_time_ns()`` in plain Python; in a jitted function it calls the
C library's ``clock_gettime(CLOCK_THREAD_CPUTIME_ID)`` directly (Linux), so the time of a world
counts only what this thread computed: neither the Python call around the kernel nor another
process that shares the core. ``navigate_timed`` runs one world of a packed sequence, as
``batch.navigate_worlds`` does for many, and records both its CPU time and its wall time [ns].
"""

import sys
import time

from numba import njit
from numba.extending import overload

from sins_cli.kernels.clock import clock_intrinsic, monotonic_ns
from sins_cli.kernels.control import navigate

CLOCK_THREAD_CPUTIME_ID = 3  # Linux's clock id, the clock of time.thread_time_ns


def thread_cpu_ns() -> int:
    """Nanoseconds of CPU time of the calling thread (``time.thread_time_ns``)."""
    return time.thread_time_ns()


_thread_cputime_ns = clock_intrinsic(CLOCK_THREAD_CPUTIME_ID)


@overload(thread_cpu_ns, jit_options={"cache": True})
def _thread_cpu_ns_jit():
    if sys.platform.startswith("linux"):
        def impl():
            return _thread_cputime_ns()
    else:  # pragma: no cover - elsewhere: no CPU time inside the kernel (the rows get 0)
        def impl():
            return 0
    return impl


@njit(cache=True)
def navigate_timed(i, which, offsets, obs_x, obs_y, obs_r, scenes, settings, library, peer, rng_states, trace,
                   outcomes, cpu_ns, wall_ns):
    """``navigate`` on world index ``i`` of a packed sequence (as ``batch.navigate_worlds`` with
    ``first = i``, ``last = i + 1``); writes ``outcomes[i]`` and the world's CPU time and wall time
    [ns], both measured around ``navigate`` alone."""
    k = which[i]
    a = offsets[k]
    b = offsets[k + 1]
    w0 = monotonic_ns()
    c0 = thread_cpu_ns()
    navigate((obs_x[a:b], obs_y[a:b], obs_r[a:b]), scenes[k:k + 1], settings, library, peer, rng_states[i:i + 1],
             trace, outcomes[i:i + 1])
    cpu_ns[i] = thread_cpu_ns() - c0
    wall_ns[i] = monotonic_ns() - w0
