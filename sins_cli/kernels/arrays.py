"""Array helpers of the shortest path: a 2-D array grown, and a stable argsort.

Both are written as loops: numba compiles a slice assignment (``out[:n] = a``) or its own
``np.argsort(kind="mergesort")`` in seconds each, these loops in a fraction of that, with the
same results.
"""

import math

import numpy as np
from numba import njit


@njit(cache=True)
def grown_rows(a, capacity):
    """A copy of the 2-D array ``a`` with room for ``capacity`` rows (the first len(a) kept)."""
    out = np.zeros((capacity, a.shape[1]), dtype=a.dtype)
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            out[i, j] = a[i, j]
    return out


@njit(cache=True)
def stable_order(key):
    """``np.argsort(key, kind="mergesort")`` (NaN last, as numba's): a bottom-up merge sort.
    A stable sort by one strict weak order has one result, whatever the algorithm; this one
    compiles in a fraction of numba's sort's time."""
    n = key.shape[0]
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        order[i] = i
    tmp = np.empty(n, dtype=np.int64)
    width = 1
    while width < n:
        lo = 0
        while lo < n:
            mid = min(lo + width, n)
            hi = min(lo + 2 * width, n)
            i = lo
            j = mid
            k = lo
            while i < mid and j < hi:
                a = key[order[j]]
                b = key[order[i]]
                if a < b or (math.isnan(b) and not math.isnan(a)):  # the right one strictly first
                    tmp[k] = order[j]
                    j += 1
                else:
                    tmp[k] = order[i]
                    i += 1
                k += 1
            while i < mid:
                tmp[k] = order[i]
                i += 1
                k += 1
            while j < hi:
                tmp[k] = order[j]
                j += 1
                k += 1
            lo = hi
        order, tmp = tmp, order
        width *= 2
    return order
