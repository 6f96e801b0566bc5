"""How many worker processes a command uses: the one place the default (one per core) is computed.

``executor.workers=0`` means one worker per core; the serial executor runs every task in the command's own
process. The local pool, the dask cluster, the run's estimate and ``sins bench`` read the count from here,
and every cap on a pool of this machine's (the report's pool, the store's reading threads) reads ``cores``.
"""

from __future__ import annotations

import os


def cores() -> int:
    """This machine's cores (``os.cpu_count``; 1 where it cannot tell)."""
    return os.cpu_count() or 1


def pool_size(n: int | None) -> int:
    """A pool of ``n`` workers; 0 (or none) is one per core."""
    return n if n and n > 0 else cores()


def workers_of(executor) -> int:
    """The workers an ``executor`` config (its ``name`` and ``workers``) runs tasks on: 1 for the serial
    executor, else its ``workers`` (0 or left out: one per core)."""
    return 1 if executor["name"] == "serial" else pool_size(int(executor.get("workers") or 0))
