"""Where the pipeline's time goes: seconds summed per phase, always on, at a few clock reads per task.

``with phase("write"):`` adds the block's wall time (``time.perf_counter``) to the phase ``write`` of
the current accumulator: the process's own, or, within ``collecting(sums)``, ``sums`` (per thread).
Nested phases are exclusive: an outer phase counts only the time its inner phases did not, so the
phases of one thread add up to that thread's timed time. ``part(name, seconds)`` adds a time measured
elsewhere (the worlds' ``time_ms``) as an inner phase of the current one.

A task collects its phases in the process that runs it and returns them in its ``TaskResult``; the
stage loop adds them, its writer threads' and its own to its ``StageSummary`` (``sins bench`` reports
them). The sums of threads and processes that run at once overlap in time: a phase is busy time.
A command started with ``SINS_PHASES=<file>`` in its environment writes its sums there when it ends.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import multiprocessing
import os
import threading
import time
from collections.abc import Iterator


class Phases:
    """Seconds per phase name; safe to add to from several threads."""

    def __init__(self) -> None:
        self.sums: dict[str, float] = {}
        self._lock = threading.Lock()

    def add(self, name: str, seconds: float) -> None:
        with self._lock:
            self.sums[name] = self.sums.get(name, 0.0) + float(seconds)

    def merge(self, sums: dict) -> None:
        for name, seconds in (sums or {}).items():
            self.add(name, seconds)

    def as_dict(self) -> dict[str, float]:
        with self._lock:
            return dict(self.sums)


_PROCESS = Phases()  # the process's own sums (outside any ``collecting`` block)
_local = threading.local()


def current() -> Phases:
    """The accumulator ``phase`` adds to in this thread."""
    return getattr(_local, "into", None) or _PROCESS


def _stack() -> list:
    stack = getattr(_local, "stack", None)
    if stack is None:
        stack = _local.stack = []
    return stack


@contextlib.contextmanager
def phase(name: str) -> Iterator[None]:
    """The block's wall time, less its inner phases', added to ``name``."""
    stack = _stack()
    inner = [0.0]
    stack.append(inner)
    t0 = time.perf_counter()
    try:
        yield
    finally:
        seconds = time.perf_counter() - t0
        stack.pop()
        if stack:
            stack[-1][0] += seconds
        current().add(name, seconds - inner[0])


def part(name: str, seconds: float) -> None:
    """``seconds`` measured elsewhere, added to ``name`` as an inner phase of the current one."""
    stack = _stack()
    if stack:
        stack[-1][0] += seconds
    current().add(name, seconds)


@contextlib.contextmanager
def collecting(into: Phases | None = None) -> Iterator[Phases]:
    """Within the block, this thread's phases go to ``into`` (a new ``Phases`` by default), not to the
    caller's; the caller adds them where they belong (a task's to its result). To a phase around it,
    the block counts as an inner phase."""
    into = Phases() if into is None else into
    before, saved = getattr(_local, "into", None), getattr(_local, "stack", None)
    _local.into, _local.stack = into, []
    t0 = time.perf_counter()
    try:
        yield into
    finally:
        _local.into, _local.stack = before, saved
        if saved:
            saved[-1][0] += time.perf_counter() - t0


def run_in(into: Phases, name: str, fn, *args):
    """``fn(*args)`` as phase ``name`` of ``into``, in whatever thread calls it (a writer thread)."""
    with collecting(into), phase(name):
        return fn(*args)


WALLS = Phases()  # wall times of whole steps (a report), inner phases included: not phases


@contextlib.contextmanager
def wall(name: str) -> Iterator[None]:
    """The block's whole wall time added to ``WALLS[name]`` (what its phases overlap, ``sins bench``)."""
    t0 = time.perf_counter()
    try:
        yield
    finally:
        WALLS.add(name, time.perf_counter() - t0)


def take(of: Phases = _PROCESS) -> dict[str, float]:
    """The process's sums so far (or ``of``'s), which start again from nothing."""
    with of._lock:
        out, of.sums = of.sums, {}
    return out


def timed(name: str):
    """A decorator: every call of the function is phase ``name``."""
    def wrap(fn):
        import functools

        @functools.wraps(fn)
        def inner(*args, **kwargs):
            with phase(name):
                return fn(*args, **kwargs)
        return inner
    return wrap


OUT_ENV = "SINS_PHASES"


def _dump(path: str) -> None:
    """The process's phases and walls as JSON in ``path`` (``sins bench`` reads them)."""
    with open(path, "w") as f:
        json.dump({"phases": _PROCESS.as_dict(), "walls": WALLS.as_dict()}, f, sort_keys=True)


if os.environ.get(OUT_ENV) and multiprocessing.parent_process() is None:  # the command's process, no worker
    atexit.register(_dump, os.environ[OUT_ENV])
