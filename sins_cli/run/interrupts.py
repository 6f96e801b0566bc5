"""Stop signals delivered at safe points while a stage collects its tasks.

Python raises a signal handler's exception in the main thread wherever it happens to be. Inside
``concurrent.futures`` that can be half-way through ``wait()`` acquiring its futures' locks: the
locks it took are never released, the pool's management thread then waits for good to set a
result, and the shutdown that joins it hangs with the workers already gone (a rare hang on a loaded
machine: Ctrl-C during ``executor=local``). Within ``at_safe_points()`` the handlers of ``sins``
(``cli.errors``) only record the signal; the stage loop raises it with ``stop_point()`` between
waits, which poll with ``POLL_S`` timeouts so a signal is seen promptly.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

# how often a waiting stage loop looks for a recorded signal [s]
POLL_S = 0.1

_STATE: dict = {"depth": 0, "pending": None}


def deliver(exc: BaseException) -> None:
    """From a signal handler: raise ``exc`` now, or, inside ``at_safe_points()``, at the next stop point."""
    if _STATE["depth"]:
        _STATE["pending"] = exc
        return
    raise exc


def stop_point() -> None:
    """Raise the signal recorded since the last stop point, if any."""
    exc = _STATE["pending"]
    if exc is not None:
        _STATE["pending"] = None
        raise exc


def deferring() -> bool:
    return bool(_STATE["depth"])


@contextlib.contextmanager
def at_safe_points() -> Iterator[None]:
    """Within the block, a stop signal is raised only by ``stop_point()`` (and when the block ends)."""
    _STATE["depth"] += 1
    try:
        yield
    finally:
        _STATE["depth"] -= 1
    if not _STATE["depth"]:
        stop_point()
