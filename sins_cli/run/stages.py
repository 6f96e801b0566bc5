"""The generic pipeline stage: run every task of one experiment, resumably.

A stage composes its experiment's config (``conf/experiment/<name>.yaml`` plus
the user's overrides), plans its tasks, skips those the manifest lists with the
same config hash, runs the rest on the chosen executor and writes each task's
rows the moment it finishes (``sins_cli.run.store``). It knows nothing of numba.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
from concurrent.futures import ThreadPoolExecutor
import sys
import time
from dataclasses import dataclass, field

from sins_cli.run import journal, phases, store
from sins_cli.model.kinds import kind_of
from sins_cli.config import compose_config, settings_of
from sins_cli.run.encode import encode_files
from sins_cli.run.executors import run_tasks, wait_some
from sins_cli.run.interrupts import at_safe_points, stop_point
from sins_cli.run.tasks import plan_tasks


@dataclass
class StageSummary:
    experiment: str
    tasks: int
    ran: int
    skipped: int
    worlds: int
    wall_s: float
    results: str
    phases: dict = field(default_factory=dict)  # seconds per phase, of this process and its workers (run.phases)

    def line(self) -> str:
        return (f"[{self.experiment}] {self.tasks} tasks ({self.ran} run, {self.skipped} already done), "
                f"{self.worlds} worlds run, {self.wall_s:.1f} s -> {self.results}")


class _Progress:
    """A rich progress bar on a terminal; plain log lines otherwise or with quiet."""

    def __init__(self, name: str, total: int, worlds_total: int, quiet: bool):
        self.name, self.total, self.quiet = name, total, quiet
        self.done = 0
        self.worlds = 0
        self.t0 = time.perf_counter()
        self.last_log = 0.0
        self.bar = None
        if not quiet and sys.stderr.isatty():
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(TextColumn(f"[bold]{name}"), BarColumn(), MofNCompleteColumn(), _rate_column(),
                                TimeRemainingColumn(), transient=False)
            self.bar.start()
            self.task = self.bar.add_task(name, total=total, rate="-")

    def advance(self, worlds: int) -> None:
        from sins_cli.run.costs import compiled_at

        self.done += 1
        self.worlds += worlds
        # from the start, or from when the kernels were compiled (the tasks' pace is not the compiler's)
        elapsed = max(1e-9, time.perf_counter() - max(self.t0, compiled_at() or self.t0))
        rate = self.worlds / elapsed
        if self.bar is not None:
            self.bar.update(self.task, advance=1, rate=f"{rate:,.0f}")
        elif not self.quiet and (time.perf_counter() - self.last_log > 5 or self.done == self.total):
            self.last_log = time.perf_counter()
            eta = (self.total - self.done) * elapsed / self.done
            print(f"[{self.name}] {self.done}/{self.total} tasks, {rate:,.0f} worlds/s, eta {eta:.0f} s",
                  file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def _rate_column():
    """The bar's worlds per second, or ``compiling kernels`` while they compile (``costs.CompileWatch``)."""
    from rich.progress import ProgressColumn
    from rich.text import Text

    from sins_cli.run.costs import compiling

    class Rate(ProgressColumn):
        def render(self, task):
            if compiling():
                return Text("compiling kernels", style="yellow")
            return Text(f"{task.fields.get('rate', '-')} worlds/s")

    return Rate()


# the manifest is rewritten after a finished task at most this often [s] (and when the stage ends or
# stops); in between, finished tasks go to its journal (sins_cli/run/journal.py, D54)
MANIFEST_INTERVAL_S = 1.0
# threads writing finished tasks' files (D58)
WRITERS = 3


def _write_result(cfg, task, result, prov, stamps: dict) -> dict:
    """Write one task's case library, trace and rows (the rows last: their file marks the task done), as
    the worker encoded them (``run.encode``; here when it did not); returns what its manifest entry
    records of them (rows and sha256 of each, ``store.file_record``); each file's stamp goes to ``stamps``
    (D89)."""
    files = result.files or encode_files(task, result, prov)
    root = store.Path(cfg.results_dir)
    records = {}
    for kind in ("cases", "trace", "metrics"):
        if kind in files:
            store.write_bytes(files[kind].data, root / files[kind].rel)
            records[kind] = files[kind].record()
            stamps[files[kind].rel] = [files[kind].sha256, *store.stamp(root / files[kind].rel)]
    metrics = records.pop("metrics")
    return {"rows": metrics["rows"], "sha256": metrics["sha256"], **records}


def _expected_files(task) -> dict:
    """The trace and case library a task writes (paths relative to results_dir): what an entry from
    before digests were recorded is checked for on resume (``store.verify_entry``)."""
    out = {}
    if any(0 <= int(w) < task.n_worlds for w in task.trace_worlds):
        out["trace"] = f"traces/experiment={task.experiment}/{task.file}"
    if kind_of(task.settings["system"]["kind"]).case_library and task.settings["sins"]["save_cases"]:
        out["cases"] = f"cases/experiment={task.experiment}/{task.task_id}.parquet"
    return out


STALE = ".stale"


def set_aside_unlisted(results_dir, experiment: str, tasks: dict, planned: list) -> int:
    """Move every metrics file, trace and case library of ``experiment`` that no entry of ``tasks`` lists
    and no ``planned`` task is about to write again (a task the plan no longer has, or one a manifest
    forgot) to ``results_dir/.stale/<same path>``, so a plain read of ``metrics/`` holds the manifest's
    tasks alone; one line says how many. Returns it."""
    root = store.Path(results_dir)
    listed = {rel for e in tasks.values() for _kind, rel, _rec in store.entry_files(experiment, e)}
    listed |= {rel for t in planned for rel in (f"metrics/experiment={experiment}/{t.file}",
                                                 *_expected_files(t).values())}
    moved = 0
    for pattern in (f"metrics/experiment={experiment}/system=*/*.parquet",
                    f"traces/experiment={experiment}/system=*/*.parquet", f"cases/experiment={experiment}/*.parquet"):
        for path in sorted(root.glob(pattern)):
            rel = path.relative_to(root).as_posix()
            if rel in listed:
                continue
            dest = root / STALE / rel
            with contextlib.suppress(OSError):
                dest.parent.mkdir(parents=True, exist_ok=True)
                store.os.replace(path, dest)
                moved += 1
    if moved:
        store.warn(f"note: [{experiment}] {moved} file(s) of tasks its manifest no longer lists moved to "
                   f"{STALE}/ under results_dir (out of the dataset)")
    return moved


def _without_provenance(manifest: dict) -> str:
    return json.dumps({k: v for k, v in manifest.items() if k != "provenance"}, sort_keys=True, default=str)


def run_stage(experiment: str, overrides: list[str], quiet: bool | None = None, tasks: list | None = None) -> StageSummary:
    """Run (or resume) every task of ``experiment``; returns a summary. ``tasks``: the plan's tasks for
    these overrides when the caller has them already (``plan_run``), else they are planned here."""
    overrides = [o for o in overrides if not o.startswith("experiment=")] + [f"experiment={experiment}"]
    cfg = compose_config(overrides)
    store.check_writable(cfg.results_dir)
    return run_planned(cfg, plan_tasks(cfg, overrides) if tasks is None else tasks,
                       cfg.quiet if quiet is None else quiet)


def _check_python_driven(tasks: list) -> None:
    """A controller or a policy runs its first world here once per system, before anything is written."""
    seen = set()
    for t in tasks:
        kind = kind_of(t.settings["system"]["kind"])
        if kind.code is None and not kind.internal and t.system not in seen:
            from sins_cli.run.adaptive import check_first_world

            seen.add(t.system)
            check_first_world(t)


def run_planned(cfg, tasks: list, quiet: bool, on_task=None) -> StageSummary:
    """The stage loop over tasks planned (and possibly edited) by the caller: skip the tasks the
    manifest lists with the same config hash, run the rest, write each as it finishes. Its summary
    carries the seconds of its phases (its tasks', its writer threads' and its own, ``run.phases``),
    which also go to the caller's. ``on_task(task)`` is called as each task is recorded done (a caller's
    progress bar)."""
    outer = phases.current()
    with phases.collecting() as sums:
        summary = _run_planned(cfg, tasks, quiet, sums, on_task)
    summary.phases = sums.as_dict()
    outer.merge(summary.phases)
    phases.WALLS.add("stages", summary.wall_s)
    return summary


def _run_planned(cfg, tasks: list, quiet: bool, sums, on_task=None) -> StageSummary:
    t0 = time.perf_counter()
    experiment = cfg.experiment.name
    _check_python_driven(tasks)
    store.check_writable(cfg.results_dir)
    with phases.phase("manifest"):
        manifest = store.load_manifest(cfg.results_dir, experiment)
        stamps = store.load_stamps(cfg.results_dir, experiment)
    old_prov = manifest.get("provenance")
    as_read = _without_provenance(manifest)
    prov = store.provenance(settings_of(cfg), int(cfg.seed))
    manifest["provenance"] = prov
    done = manifest["tasks"]
    planned_ids = {t.task_id for t in tasks}
    # tasks of an earlier plan (another grid or replication count) leave the manifest, and their files the
    # dataset (to results_dir/.stale/): every file under metrics/ is one its manifest lists
    for stale in [k for k in done if k not in planned_ids]:
        del done[stale]
    manifest["planned"] = sorted(planned_ids)
    # a finished task is skipped only if its files are the ones it wrote (D43); the others run again
    with phases.phase("manifest"):
        for t in tasks:
            entry = done.get(t.task_id)
            if (entry is not None and not cfg.overwrite and entry["config_hash"] == t.config_hash
                    and not store.verify_entry(cfg.results_dir, experiment, entry, _expected_files(t), stamps)):
                del done[t.task_id]
    todo = [t for t in tasks if cfg.overwrite or done.get(t.task_id, {}).get("config_hash") != t.config_hash]
    worlds = sum(t.n_worlds for t in todo)
    root = store.experiment_dir(cfg.results_dir, experiment)
    if (not todo and old_prov is not None and _without_provenance(manifest) == as_read
            and not journal.journal_path(root).exists()):
        # nothing to run and nothing to forget: the manifest stays as it is, provenance included (it
        # says where the results came from), so a report of unchanged results is reused (D53)
        manifest["provenance"] = old_prov
        set_aside_unlisted(cfg.results_dir, experiment, done, tasks)
        return StageSummary(experiment, len(tasks), 0, len(tasks), 0, time.perf_counter() - t0, str(root))
    progress = _Progress(experiment, len(todo), worlds, quiet)
    # each task's files are encoded where it runs, with this run's provenance (run.encode)
    todo = [dataclasses.replace(t, provenance=prov) for t in todo]
    by_id = {t.task_id: t for t in todo}
    with phases.phase("manifest"):
        store.save_manifest(cfg.results_dir, experiment, manifest, stamps)
        set_aside_unlisted(cfg.results_dir, experiment, done, tasks)  # once the manifest no longer lists them
    state = {"unsaved": False, "saved_at": -MANIFEST_INTERVAL_S}

    def record(task, records, wall_s) -> None:
        """A task whose files are written: its manifest entry (journal, or a manifest rewrite)."""
        done[task.task_id] = {"config_hash": task.config_hash, "file": task.file, "system": task.system,
                              "point": task.point, "sequence": task.sequence, "replication": task.replication,
                              "wall_s": round(wall_s, 3), **records}
        state["unsaved"] = True
        if time.perf_counter() - state["saved_at"] >= MANIFEST_INTERVAL_S:
            with phases.phase("manifest"):
                store.save_manifest(cfg.results_dir, experiment, manifest, stamps)
            state["unsaved"], state["saved_at"] = False, time.perf_counter()
        else:  # until the next rewrite, the entry is in the journal: a crash loses no finished task
            with phases.phase("journal"):
                journal.append(store.experiment_dir(cfg.results_dir, experiment), task.task_id,
                               done[task.task_id])
        progress.advance(task.n_worlds)
        if on_task is not None:
            on_task(task)

    # a task's files are written by a few threads (Parquet encoding and fsync release the GIL), so the
    # loop keeps collecting results meanwhile; an entry is recorded only once its files are written (D58)
    writing: dict = {}

    def harvest(block: bool) -> None:
        if not writing:
            return
        ready = wait_some(set(writing))[0] if block else [f for f in writing if f.done()]
        for fut in sorted(ready, key=lambda f: writing[f][2]):
            task, wall_s, _order = writing.pop(fut)
            record(task, fut.result(), wall_s)

    writers = ThreadPoolExecutor(max_workers=WRITERS, thread_name_prefix="sins-write")
    try:
        # a stop signal is raised only between waits (see run.interrupts: never inside concurrent.futures)
        with at_safe_points():
            for order, result in enumerate(run_tasks(todo, dict(cfg.executor))):
                task = by_id[result.task_id]
                sums.merge(result.phases)  # the task's, in the process that ran it
                writing[writers.submit(phases.run_in, sums, "write", _write_result, cfg, task, result,
                                       prov, stamps)] = (task, result.wall_s, order)
                harvest(block=len(writing) >= 2 * WRITERS)
                stop_point()
            while writing:
                harvest(block=True)
    except BaseException:
        # an interrupted stage keeps every task it finished: the writes under way complete and are recorded
        with contextlib.suppress(BaseException):
            for fut in list(writing):
                with contextlib.suppress(Exception):
                    fut.result()
            for fut in [f for f in writing if f.done() and f.exception() is None]:
                task, wall_s, _order = writing.pop(fut)
                done[task.task_id] = {"config_hash": task.config_hash, "file": task.file, "system": task.system,
                                      "point": task.point, "sequence": task.sequence,
                                      "replication": task.replication, "wall_s": round(wall_s, 3),
                                      **fut.result()}
                state["unsaved"] = True
        if state["unsaved"]:
            with contextlib.suppress(OSError):
                store.save_manifest(cfg.results_dir, experiment, manifest, stamps)
        raise
    finally:
        writers.shutdown(wait=True)
        progress.close()
    if state["unsaved"]:
        with phases.phase("manifest"):
            store.save_manifest(cfg.results_dir, experiment, manifest, stamps)
    return StageSummary(experiment, len(tasks), len(todo), len(tasks) - len(todo), worlds,
                        time.perf_counter() - t0, str(store.experiment_dir(cfg.results_dir, experiment)))
