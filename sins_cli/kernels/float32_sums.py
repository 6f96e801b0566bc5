"""The columnar memory's float32 arithmetic (D99, D100): the shift of its sums, their least, and the proved bound
of their error from the flat scan's float64 sums.

The shift is the search's one cost per position: for each position q, one loop over the slots that hold it,
which the compiler vectorises (eight float32 lanes of 256 bits), the least of the new sums taken in the same
loop as an integer minimum of their bits (a float32 that is never negative is ordered as its int32 bits, and
an integer minimum vectorises where a float one does not). Positions held by fewer than ``TAIL_SLOTS`` slots,
the few long cases' last positions, share one loop nest: the vectorised loops' fixed cost is most of their
time there. The arrays it reads start each row on a 64-byte boundary (``aligned_floats``).
"""

import math

import numpy as np
from numba import njit

from sins_cli.kernels.perception import N_VALUES

UNIT = 2.0 ** -24  # float32's unit roundoff (round to nearest)
SCALE_MAX = 2.0 ** 20  # values beyond this in magnitude (never, for values in [0, 1]): every case is a candidate
TAIL_SLOTS = 32  # positions held by fewer slots are shifted in one loop nest (``shift_tail``; D100)
ROW_FLOATS = 16  # float32s in 64 bytes, a cache line
INF_BITS = 0x7F800000  # the bits of float32 +inf, above those of every sum


@njit(cache=True)
def aligned_floats(d0, d1, slots):
    """An uninitialised float32[d0, d1, S] whose every row [i, j] starts on a 64-byte boundary (S: ``slots``
    rounded up to a multiple of 16), as the shift's vector loads run fastest on (unaligned rows measured up
    to 20% slower; numpy aligns large arrays to 16 bytes only). Slots from ``slots`` on are never read."""
    width = (slots + ROW_FLOATS - 1) // ROW_FLOATS * ROW_FLOATS
    n = d0 * d1 * width
    raw = np.empty(n + ROW_FLOATS, dtype=np.float32)
    start = (-raw.ctypes.data % (4 * ROW_FLOATS)) // 4
    return raw[start:start + n].reshape((d0, d1, width))


G8 = 8.0 * UNIT / (1.0 - 8.0 * UNIT)


@njit(cache=True, _nrt=False, inline="always")
def bound_terms(k, scale):
    """(r, a, b) of ``filter_bound`` for k pairs: its bound is x (1 + r) + a + b sqrt(x)."""
    delta = 4.0 * UNIT * scale * (1.0 + UNIT) + 2.0 ** -140
    gk = k * UNIT * (1.0 + 2.0 * k * UNIT)  # >= ku / (1 - ku) for ku <= 1/2
    r = (1.0 + G8 + gk + G8 * gk) * (1.0 + 1e-12) * (1.0 + 1e-9) - 1.0
    rho = (1.0 + G8) * (1.0 + gk) * (1.0 + 1e-9)
    return r, rho * 8.0 * k * delta * delta + 1e-30, rho * 2.0 * math.sqrt(8.0 * k) * delta * math.sqrt(1.0 + 1e-12)


@njit(cache=True, _nrt=False, inline="always")
def filter_bound(x, k, scale):
    """The largest float32 sum a match of k pairs can show when its exact sum (the flat scan's, float64) is at
    most x, every value of E and C within [-scale, scale]: a match whose float32 sum is above it has an exact
    sum above x.

    With u = 2^-24: rounding a value to float32 errs by at most u |v| (+ 2^-150 below float32's normal range),
    so each difference e_d - c_d, computed in float32 from rounded values, errs by at most
    delta = 4 u scale (1 + u) (+ 2^-140); a pair's 8 squared differences then differ from the exact ones by at
    most 2 sqrt(8 t) delta + 8 delta^2 in all (t the pair's exact sum), and summing them in float32, with or
    without fused multiply-adds, errs by at most g8 = 8u / (1 - 8u) of their sum. Over the k pairs of a match
    (sum S; sum_k sqrt(t_k) <= sqrt(k S)), and k float32 roundings of the running sum (gk = ku / (1 - ku): its
    k - 1 additions and the one rounding of an exact sum recomputed after a change),
    |S32 - S| <= (g8 + gk + g8 gk) S + (1 + g8)(1 + gk)(8 k delta^2 + 2 sqrt(8 k) delta sqrt(S)).
    The flat scan's float64 S is within 1e-12 of S relatively (about 9k float64 roundings), and the result
    is widened by 1e-9 for its own rounding, both far below the terms above."""
    r, a, b = bound_terms(k, scale)
    return x * (1.0 + r) + a + b * math.sqrt(x)


@njit(cache=True, _nrt=False, inline="always")
def beyond_bound(v, x, k, scale):
    """Whether the float32 sum v is above ``filter_bound(x, k, scale)``: first against a bound without the
    square root (sqrt(x) <= (x + 1) / 2), which most positions are above."""
    r, a, b = bound_terms(k, scale)
    if v > x * (1.0 + r) + a + b * 0.5 * (x + 1.0):
        return True
    return v > x * (1.0 + r) + a + b * math.sqrt(x)


@njit(cache=True, _nrt=False, fastmath={"contract"})
def shift_column(e, V, q, src, dst, m, first):
    """dst[s] = src[s] + (E(0) - C(q))^2 for the first m slots, in float32 (``e`` float32 values; the bound
    ``filter_bound`` allows fused multiply-adds); with ``first`` (position 0, or a world's first search, where
    the flat scan adds its zero sums) dst[s] = (E(0) - C(q))^2. Returns the bits of the least dst[s] (+inf's
    for m = 0): float32 sums are never negative, so ordered as their int32 bits, an integer minimum the
    compiler vectorises where a float one it does not. In two loops of few arrays each, so that each
    vectorises (one loop over ten arrays needs more overlap checks than the compiler makes)."""
    c0, c1, c2, c3 = V[q, 0], V[q, 1], V[q, 2], V[q, 3]
    c4, c5, c6, c7 = V[q, 4], V[q, 5], V[q, 6], V[q, 7]
    e0, e1, e2, e3, e4, e5, e6, e7 = e
    for s in range(m):
        x = e0 - c0[s]
        t = x * x
        x = e1 - c1[s]
        t += x * x
        x = e2 - c2[s]
        t += x * x
        x = e3 - c3[s]
        t += x * x
        dst[s] = t
    bits = dst.view(np.int32)
    lo = np.int32(INF_BITS)
    for s in range(m):
        t = dst[s]
        x = e4 - c4[s]
        t += x * x
        x = e5 - c5[s]
        t += x * x
        x = e6 - c6[s]
        t += x * x
        x = e7 - c7[s]
        t += x * x
        dst[s] = t if first else src[s] + t
        b = bits[s]
        lo = b if b < lo else lo
    return lo


@njit(cache=True, _nrt=False, fastmath={"contract"})
def shift_tail(e, V, old, new, count, q0, start, least):
    """``shift_column`` for every position from q0 on, in one loop nest, each position's least bits into
    ``least``: the positions held by fewer than ``TAIL_SLOTS`` slots, where the vectorised loops' fixed cost
    would be most of their time."""
    for q in range(q0, V.shape[0]):
        m = count[q]
        if m == 0:
            break
        first = start or q == 0
        src = old[q]
        dst = new[q + 1]
        bits = dst.view(np.int32)
        lo = np.int32(INF_BITS)
        for s in range(m):
            t = np.float32(0.0)
            for d in range(N_VALUES):
                x = e[d] - V[q, d, s]
                t += x * x
            dst[s] = t if first else src[s] + t
            b = bits[s]
            lo = b if b < lo else lo
        least[q] = lo


@njit(cache=True, _nrt=False, inline="always")
def least_bits(a, m):
    """The bits of the least of a[:m] (float32, never negative): an integer minimum, as in ``shift_column``."""
    b = a.view(np.int32)
    lo = np.int32(INF_BITS)
    for s in range(m):
        v = b[s]
        lo = v if v < lo else lo
    return lo


@njit(cache=True, _nrt=False, inline="always")
def as_float(bits, k):
    """Entry k of the int32 array ``bits`` read as the float32 it holds."""
    return bits.view(np.float32)[k]


@njit(cache=True, _nrt=False, inline="always")
def count_within(col, m, top):
    """How many of col[:m] are at most ``top`` (a loop the compiler vectorises)."""
    c = 0
    for s in range(m):
        c += 1 if col[s] <= top else 0
    return c


@njit(cache=True, _nrt=False, inline="always")
def first_bits(bits, m, target):
    """The first s < m with bits[s] == target (m if none), as an integer minimum the compiler vectorises."""
    lo = np.int32(m)
    for s in range(m):
        k = np.int32(s) if bits[s] == target else np.int32(m)
        lo = k if k < lo else lo
    return lo
