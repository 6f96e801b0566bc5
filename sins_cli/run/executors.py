"""Executors: where tasks run (``executor=serial|local|dask``).

Each yields ``TaskResult``s as tasks finish, in any order; the caller writes
them. Tasks are self-contained and deterministic, so the results are identical,
bit for bit, whatever the executor and however many workers.

- serial: in this process, one after the other;
- local: a process pool on this machine (``executor.workers``, 0 = all cores);
  ``worker_map`` gives pipelines the same pool for one function over many jobs;
- dask: ``dask.distributed`` on the scheduler at ``executor.address``
  (``tcp://host:8786``), or on a LocalCluster when no address is given.
"""

from __future__ import annotations

import contextlib
import signal
import time
from collections.abc import Callable, Iterator

from sins_cli.run import phases
from sins_cli.run.interrupts import POLL_S, at_safe_points, stop_point
from sins_cli.run.tasks import WARM_GROUPS, Task, TaskResult, run_task, task_groups, warm_up
from sins_cli.run.workers import pool_size


class ExecutorError(RuntimeError):
    """An executor that cannot start; the message names the problem."""


class WorkerDied(ExecutorError):
    """A local worker process that died on its own while it ran tasks (the out-of-memory killer, a crash in
    compiled code, a kill): a crash, exit 1, naming the system(s) and tasks it may have been running; the
    tasks finished before it are kept."""

    exit_code = 1


def _death(pool, wait_s: float = 1.0) -> str:
    """How a broken pool's worker ended (its exit code or signal), as a few words. The pool terminates
    (SIGTERM) the workers left once one died, so the dead one is the one whose end is another; its exit
    code is there once it is reaped, a moment after the pool saw it go (``wait_s`` at most)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    deadline = time.monotonic() + wait_s
    codes: list = []
    while True:
        codes = [c for c in (getattr(p, "exitcode", None) for p in procs) if c is not None]
        died = [c for c in codes if c != -signal.SIGTERM]
        if died or time.monotonic() > deadline or len(codes) == len(procs):
            break
        time.sleep(0.02)
    code = (died or codes or [None])[0]
    if code is None:
        return "ended"
    if code < 0:
        with contextlib.suppress(ValueError):
            return f"was killed by {signal.Signals(-code).name}"
        return f"was killed by signal {-code}"
    return f"exited with status {code}"


def worker_died(pool, jobs: list) -> WorkerDied:
    """The one line of a pool broken by a worker's death: the systems and tasks in flight (one of them ran
    in the worker that died)."""
    tasks = [t for job in jobs for t in job]
    systems = sorted({t.system for t in tasks})
    names = ", ".join(t.task_id for t in tasks[:3]) + (f" and {len(tasks) - 3} more" if len(tasks) > 3 else "")
    which = f"system {systems[0]}" if len(systems) == 1 else f"one of the systems {', '.join(systems)}"
    return WorkerDied(f"{which}: a worker process {_death(pool)} while running it (tasks in flight: {names}); "
                      f"the finished tasks are kept")


def run_serial(tasks: list[Task]) -> Iterator[TaskResult]:
    for task in tasks:
        stop_point()
        yield run_task(task)


def wait_some(futures: set, poll_s: float = POLL_S) -> tuple[set, set]:
    """(done, not done): blocks until one of ``futures`` finishes, looking for a stop signal every
    ``poll_s`` (see ``interrupts``: no signal is raised inside ``concurrent.futures``)."""
    from concurrent.futures import FIRST_COMPLETED, wait

    while True:
        done, rest = wait(futures, timeout=poll_s, return_when=FIRST_COMPLETED)
        stop_point()
        if done or not rest:
            return done, rest


def _map(pool, fn: Callable, items) -> list:
    """``pool.map`` whose waiting a stop signal ends promptly and safely."""
    from concurrent.futures.process import BrokenProcessPool

    with at_safe_points():
        futures = [pool.submit(fn, item) for item in items]
        rest = set(futures)
        while rest:
            _done, rest = wait_some(rest)
        try:
            return [f.result() for f in futures]
        except BrokenProcessPool:
            raise WorkerDied(f"{getattr(fn, '__name__', 'a job')}: a worker process {_death(pool)} while "
                             f"running it") from None


def _pool(n: int, groups: tuple = WARM_GROUPS):
    """A pool of ``n`` fresh (spawned) worker processes, each with the kernel ``groups`` warmed
    up (on an empty kernel cache the workers compile different groups at once, see ``warm_up``)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("spawn"), initializer=warm_up,
                               initargs=(groups,))


@contextlib.contextmanager
def worker_map(workers: int) -> Iterator[Callable]:
    """``pmap(fn, items) -> list``, in the items' order, for pipelines that map one
    function over many jobs (a calibration's geometries, an ablation's variants):
    in this process with ``workers`` <= 1, else on a local pool of spawned workers
    kept for the whole ``with`` block. ``fn`` must be a module-level function; each
    job is deterministic, so the results do not depend on the number of workers."""
    if workers <= 1:
        yield lambda fn, items: [fn(item) for item in items]
        return
    old_handler = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        pool = _pool(workers)
        pool.submit(warm_up).result()  # spawn the workers now, with SIGINT ignored
    finally:
        signal.signal(signal.SIGINT, old_handler)
    stop = True
    try:
        yield lambda fn, items: _map(pool, fn, items)
        stop = False
    finally:
        _close(pool, stop)


# a pool kept across run_local calls inside ``shared_pool()`` (a run of many stages starts its workers once)
_SHARED: dict = {}


@contextlib.contextmanager
def shared_pool() -> Iterator[None]:
    """Within the block, ``run_local`` keeps its process pool from one call to the next, so a run of many
    stages (the robustness grid) spawns and warms its workers once. The pool is shut down when the block
    ends, however it ends; an interrupted or failed call shuts it down at once. Results do not depend on
    it: every task is self-contained."""
    _SHARED["on"] = True
    stop = True
    try:
        yield
        stop = False
    finally:
        _SHARED.pop("on", None)
        _drop_shared(stop)


def _drop_shared(stop: bool = False) -> None:
    got = _SHARED.pop("pool", None)
    if got is not None:
        _close(got[1], stop)


# how long stopped workers get to end after SIGTERM before they are killed [s]
STOP_GRACE_S = 2.0


def _close(pool, stop: bool) -> None:
    """Shut a process pool down. A run that finished waits for its idle workers; one that stops (an
    interrupt, an error, an abandoned run) ends its workers first: they are busy with tasks whose results
    nobody will collect, and a shutdown that waits for them (or a second Ctrl-C cutting it short) left the
    process waiting for good at exit. Meanwhile SIGINT is ignored, so the clean-up, bounded by
    ``STOP_GRACE_S``, is not cut short either.

    A worker stopped while it was sending a result leaves half a message in the pool's result pipe, and
    the pool's reading thread, inside that message, would wait for its rest for good (and the shutdown,
    and the interpreter's exit, for that thread). Once every worker has ended, the pipe's last writer, this
    process's own end, is closed: the half-read message ends in an end of file, the pool sees itself
    broken and its thread ends. Should it not end even so, the shutdown does not wait for it (D105)."""
    if not stop:
        pool.shutdown(wait=True, cancel_futures=True)
        return
    with _sigint_ignored():
        procs = list((getattr(pool, "_processes", None) or {}).values())
        thread = getattr(pool, "_executor_manager_thread", None)
        results = getattr(pool, "_result_queue", None)
        for proc in procs:
            with contextlib.suppress(Exception):
                proc.terminate()
        for proc in procs:
            with contextlib.suppress(Exception):
                proc.join(STOP_GRACE_S)
                if proc.is_alive():
                    proc.kill()
                    proc.join(STOP_GRACE_S)
        if results is not None and not any(_alive(p) for p in procs):
            with contextlib.suppress(Exception):
                results._writer.close()  # noqa: SLF001 - no worker is left to complete a message
        pool.shutdown(wait=False, cancel_futures=True)
        if thread is not None:
            thread.join(STOP_GRACE_S * 5)
            if thread.is_alive():
                _forget(thread)
            elif results is not None:
                with contextlib.suppress(Exception):
                    results.close()


def _alive(proc) -> bool:
    try:
        return proc.is_alive()
    except Exception:  # noqa: BLE001 - a process never started, or closed
        return False


def _forget(thread) -> None:
    """A pool thread that would not end is not joined at the interpreter's exit (``concurrent.futures``
    joins every pool's thread then): the command exits all the same."""
    from concurrent.futures import process

    with contextlib.suppress(Exception):
        process._threads_wakeups.pop(thread, None)  # noqa: SLF001


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored within the block (where signals can be set: the main thread)."""
    try:
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _local_pool(n: int, needed: set):
    """(pool, whether this call owns it): the shared pool inside ``shared_pool()``, else a fresh one."""
    if not _SHARED.get("on"):
        return _pool(n, tuple(g for g in WARM_GROUPS if g in needed)), True
    got = _SHARED.get("pool")
    if got is None or got[0] != n:
        _drop_shared()
        _SHARED["pool"] = (n, _pool(n, WARM_GROUPS))
    return _SHARED["pool"][1], False


def run_batch(tasks: list[Task]) -> list[TaskResult]:
    """Tasks one after the other in one worker (``batches``)."""
    return [run_task(t) for t in tasks]


# a local pool's jobs per worker, at least, when tasks that share their worlds are batched
JOBS_PER_WORKER = 4


def batches(tasks: list[Task], workers: int) -> list[list[Task]]:
    """The tasks as jobs for ``workers`` workers: the tasks that see the same worlds (one world seed
    stream, sequence and replication: the systems and grid points of a sequence) go to one worker
    together, so it generates those worlds and computes their shortest paths once (``packed``'s cache)
    for all of them; a group is cut into smaller jobs when there would be fewer than
    ``JOBS_PER_WORKER`` jobs per worker. Tasks are self-contained, so the jobs change no result."""
    groups: dict = {}
    for t in tasks:
        groups.setdefault((t.stream, t.sequence, t.replication), []).append(t)
    size = max(1, -(-len(tasks) // (JOBS_PER_WORKER * max(1, workers))))
    jobs = [group[i:i + size] for group in groups.values() for i in range(0, len(group), size)]
    # the longest first (a denser world takes longer), so the last jobs are short and no worker waits long
    return sorted(jobs, key=lambda job: -sum(_cost(t) for t in job))


def _cost(task: Task) -> float:
    """A rough relative cost of a task: its worlds, a dense one counting more."""
    return sum(int(s["worlds"]) * (0.2 + float(s["clutter"])) for s in task.segments)


def run_local(tasks: list[Task], workers: int) -> Iterator[TaskResult]:
    """The tasks on a local pool. Its workers' time that no task used (spawning and warming them up, the
    results' way back, waiting for work or for the last task) is phase ``workers_idle``: the workers
    times the wall time from the first submission to the last result, less the tasks' phases."""
    t0 = time.perf_counter()
    busy = 0.0
    n = min(pool_size(workers), max(1, len(tasks)))
    if _SHARED.get("on"):
        n = pool_size(workers)  # the same pool for every call, whatever its number of tasks
    if n == 1:
        yield from run_serial(tasks)
        return
    needed = {g for t in tasks for g in task_groups(t.settings)}
    pool, own = _local_pool(n, needed)
    from concurrent.futures.process import BrokenProcessPool

    pending: dict = {}  # future -> its job
    queue = batches(tasks, n)
    # workers are spawned by the first submissions: they inherit an ignored SIGINT (through
    # their imports too), so Ctrl-C interrupts only this process, which shuts the pool down
    old_handler = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        while queue and len(pending) < 2 * n:
            job = queue.pop(0)
            pending[pool.submit(run_batch, job)] = job
    finally:
        signal.signal(signal.SIGINT, old_handler)
    finished = False
    try:
        # keep a bounded number of jobs in flight so an interrupt leaves little half-done
        while queue or pending:
            while queue and len(pending) < 2 * n:
                job = queue.pop(0)
                pending[pool.submit(run_batch, job)] = job
            done, _rest = wait_some(set(pending))
            for fut in done:
                try:
                    results = fut.result()
                except BrokenProcessPool:
                    raise worker_died(pool, list(pending.values())) from None
                del pending[fut]
                for result in results:
                    busy += sum(result.phases.values())
                    yield result
        finished = True
        phases.current().add("workers_idle", max(0.0, n * (time.perf_counter() - t0) - busy))
    finally:
        if own:
            _close(pool, stop=not finished)
        elif not finished:  # interrupted or failed: the shared pool goes too
            _drop_shared(stop=True)


def run_dask(tasks: list[Task], workers: int, address: str | None, timeout: float = 10.0) -> Iterator[TaskResult]:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as exc:  # pragma: no cover - dask is a dependency
        raise ExecutorError(f"executor.name: dask is not installed ({exc})") from None
    cluster = None
    try:
        if address:
            client = Client(address, timeout=f"{timeout}s")
        else:
            cluster = LocalCluster(n_workers=pool_size(workers), threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
    except (OSError, TimeoutError) as exc:
        if cluster is not None:
            cluster.close()
        raise ExecutorError(f"executor.address: cannot reach the dask scheduler at {address!r}: {exc}") from None
    from distributed import KilledWorker

    try:
        client.run(warm_up)
        futures = {client.submit(run_task, t, pure=False, key=f"sins-{t.experiment}-{t.task_id}-{t.config_hash}"): t
                   for t in tasks}
        arriving = as_completed(list(futures))
        while not arriving.is_empty():
            if not arriving.has_ready():
                stop_point()
                time.sleep(POLL_S)
                continue
            fut = next(arriving)
            try:
                result = fut.result()
            except KilledWorker:  # the scheduler gave up on it: every worker that ran it died
                task = futures[fut]
                raise WorkerDied(f"system {task.system}: the dask workers running task {task.task_id} died "
                                 f"(each time it ran); the finished tasks are kept") from None
            yield result
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_tasks(tasks: list[Task], executor: dict) -> Iterator[TaskResult]:
    name = executor["name"]
    if name == "serial":
        return run_serial(tasks)
    if name == "local":
        return run_local(tasks, int(executor.get("workers") or 0))
    if name == "dask":
        return run_dask(tasks, int(executor.get("workers") or 0), executor.get("address"),
                        float(executor.get("timeout") or 10.0))
    raise ExecutorError(f"executor.name: unknown executor {name!r}")
