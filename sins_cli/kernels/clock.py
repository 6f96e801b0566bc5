"""A monotonic clock inside jitted code, for per-world wall times measured in a batch.

``monotonic_ns()`` is ``time.perf_counter_ns()`` (``clock_gettime(CLOCK_MONOTONIC)`` on
Linux) in plain Python; in a jitted function it calls the C library's ``clock_gettime``
with the same clock directly, so a loop over worlds times each world without leaving
numba (and stays cacheable: the symbol is bound by name when the code is loaded).
"""

import sys
import time

from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic, overload

CLOCK_MONOTONIC = 1  # Linux's clock id, the clock of time.perf_counter_ns


def monotonic_ns() -> int:
    """Nanoseconds of a monotonic clock (``time.perf_counter_ns``)."""
    return time.perf_counter_ns()


def clock_intrinsic(clock_id: int):
    """A jitted ``clock_gettime(clock_id)`` in nanoseconds, calling the C library directly."""
    @intrinsic
    def _clock_ns(typingctx):
        def codegen(context, builder, signature, args):
            i32 = ir.IntType(32)
            i64 = ir.IntType(64)
            timespec = ir.LiteralStructType([i64, i64])
            fnty = ir.FunctionType(i32, [i32, timespec.as_pointer()])
            fn = cgutils.get_or_insert_function(builder.module, fnty, "clock_gettime")
            ts = cgutils.alloca_once(builder, timespec)
            builder.call(fn, [ir.Constant(i32, clock_id), ts])
            sec = builder.load(cgutils.gep_inbounds(builder, ts, 0, 0))
            nsec = builder.load(cgutils.gep_inbounds(builder, ts, 0, 1))
            return builder.add(builder.mul(sec, ir.Constant(i64, 1_000_000_000)), nsec)

        return types.int64(), codegen

    return _clock_ns


_clock_gettime_ns = clock_intrinsic(CLOCK_MONOTONIC)


@overload(monotonic_ns, jit_options={"cache": True})
def _monotonic_ns_jit():
    if sys.platform.startswith("linux"):
        def impl():
            return _clock_gettime_ns()
    else:  # pragma: no cover - elsewhere: no per-world time inside the batch
        def impl():
            return 0
    return impl
