"""Figures drawn in parallel: a report's figure jobs (functions of no arguments that draw and save one
figure each) run in two forked worker processes while the report's own process goes on with its
tables and claims (decision D53).

Forked, so the workers have the results already loaded and nothing is pickled but each job's
number and its return value (a ``curves.Figure``). A job only draws and writes its files: whatever
reads the store (and could quarantine a file) runs before, in the report's process. A job known only
later (the forest plot of the claims the report's process computes meanwhile) is ``submit``-ted: it is
pickled to a worker, which draws it once its first jobs are done. The results come back in the jobs'
order, so the report reads the same whichever worker finished first. Where fork is not available, with
one core, or for a single job, the jobs run here, in order (a submitted one at once).
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys

from sins_cli.run.workers import cores

WORKERS = 2
PR_SET_PDEATHSIG = 1  # prctl(2): the signal a process gets when its parent dies
_JOBS: list = []  # the jobs of the pool being started: the forked workers find them here


def _quiet_worker(parent: int) -> None:
    """A worker leaves Ctrl-C and SIGTERM to the report's process, which stops the pool, and dies with
    it: a report's process killed outright (SIGKILL) leaves no worker drawing on (and holding the results
    directory's lock, D48, which the workers inherit)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
        if sig is not None:
            signal.signal(sig, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the report's process died before the line above
        os._exit(1)


def _call(i: int):
    return _JOBS[i]()


class Pending:
    """Jobs started (``Pending(jobs)``), their results in order (``results()``); a context manager that
    stops the workers however the report ends."""

    def __init__(self, jobs: list, weights: list | None = None, workers: int | None = None):
        global _JOBS
        self.jobs = list(jobs)
        self._pool = self._async = None
        self._later = []  # the submitted jobs: their results, or AsyncResults of the pool
        # the heaviest first, so that the two workers finish together; the results keep the jobs' order
        self._order = sorted(range(len(self.jobs)), key=lambda i: -(weights[i] if weights else 0))
        workers = min(WORKERS if workers is None else workers, cores(), len(self.jobs))
        if workers > 1 and "fork" in multiprocessing.get_all_start_methods():
            _JOBS = self.jobs
            try:
                self._pool = multiprocessing.get_context("fork").Pool(workers, initializer=_quiet_worker,
                                                                     initargs=(os.getpid(),))
            finally:
                _JOBS = []
            self._async = self._pool.map_async(_call, self._order, chunksize=1)

    def submit(self, fn, *args) -> None:
        """One more job, ``fn(*args)`` (picklable: a module's function and its arguments), whose result comes
        after the first jobs' in ``results()``; it runs here at once when there is no pool."""
        if self._pool is None:
            self._later.append(fn(*args))
        else:
            self._later.append(self._pool.apply_async(fn, args))

    def results(self) -> list:
        """The jobs' results, in the jobs' order, then the submitted jobs' (an exception of a job is raised
        here)."""
        if self._pool is None:
            return [job() for job in self.jobs] + self._later
        try:
            done = self._async.get()
            later = [r.get() for r in self._later]
        finally:
            self.close()
        out = [None] * len(done)
        for i, value in zip(self._order, done):
            out[i] = value
        return out + later

    def close(self) -> None:
        if self._pool is not None:
            if self._async is not None and self._async.ready() and all(r.ready() for r in self._later
                                                                        if hasattr(r, "ready")):
                self._pool.close()
            else:
                self._pool.terminate()
            self._pool.join()
            self._pool = None

    def __enter__(self) -> "Pending":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
