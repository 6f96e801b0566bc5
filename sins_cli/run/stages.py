"""The generic pipeline stage: run every task of one experiment, resumably.

A stage composes its experiment's config (``conf/experiment/<name>.yaml`` plus
the user's overrides), plans its tasks, skips those the manifest lists with the
same config hash, runs the rest on the chosen executor and writes each task's
rows the moment it finishes (``sins_cli.run.store``). It knows nothing of numba.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pyarrow as pa

from sins_cli.run import store
from sins_cli.model.library import Library, library_of_arrays, save_library
from sins_cli.config import compose_config, settings_of
from sins_cli.run.executors import run_tasks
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

            self.bar = Progress(TextColumn(f"[bold]{name}"), BarColumn(), MofNCompleteColumn(),
                                TextColumn("{task.fields[rate]} worlds/s"), TimeRemainingColumn(), transient=False)
            self.bar.start()
            self.task = self.bar.add_task(name, total=total, rate="-")

    def advance(self, worlds: int) -> None:
        self.done += 1
        self.worlds += worlds
        elapsed = max(1e-9, time.perf_counter() - self.t0)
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


def _library_from(arrays: dict, max_size: int) -> Library:
    return library_of_arrays(arrays)


def _write_result(cfg, task, result, prov) -> None:
    root = store.experiment_dir(cfg.results_dir, task.experiment)
    meta = {"task": task.task_id, "config_hash": task.config_hash, "settings": task.settings,
            "segments": task.segments, "provenance": prov}
    if result.library is not None and task.settings["sins"]["save_cases"]:
        save_library(_library_from(result.library, int(task.settings["sins"]["max_size"])),
                     store.Path(cfg.results_dir) / "cases" / f"experiment={task.experiment}" / f"{task.task_id}.parquet",
                     extra_meta={"task": task.task_id, "config_hash": task.config_hash})
    if result.traces:
        frames = []
        for index, arr in sorted(result.traces.items()):
            frames.append(pd.DataFrame({"world_index": index, "step": np.arange(arr.shape[0]), "x": arr[:, 0],
                                        "y": arr[:, 1], "obstacle_gain": arr[:, 2], "goal_gain": arr[:, 3],
                                        "noise_gain": arr[:, 4], "noise_persistence": arr[:, 5]}))
        tr = pd.concat(frames, ignore_index=True)
        tr.insert(0, "point", task.point)
        tr.insert(1, "replication", task.replication)
        store.write_table(pa.Table.from_pandas(tr, preserve_index=False),
                          store.Path(cfg.results_dir) / "traces" / f"experiment={task.experiment}" / task.file)
    store.write_table(store.rows_table(result.rows, meta), root / task.file)


def run_stage(experiment: str, overrides: list[str], quiet: bool | None = None) -> StageSummary:
    """Run (or resume) every task of ``experiment``; returns a summary."""
    overrides = [o for o in overrides if not o.startswith("experiment=")] + [f"experiment={experiment}"]
    cfg = compose_config(overrides)
    store.check_writable(cfg.results_dir)
    return run_planned(cfg, plan_tasks(cfg, overrides), cfg.quiet if quiet is None else quiet)


def run_planned(cfg, tasks: list, quiet: bool) -> StageSummary:
    """The stage loop over tasks planned (and possibly edited) by the caller: skip the tasks the
    manifest lists with the same config hash, run the rest, write each as it finishes."""
    t0 = time.perf_counter()
    experiment = cfg.experiment.name
    store.check_writable(cfg.results_dir)
    manifest = store.load_manifest(cfg.results_dir, experiment)
    prov = store.provenance(settings_of(cfg), int(cfg.seed))
    manifest["provenance"] = prov
    done = manifest["tasks"]
    planned_ids = {t.task_id for t in tasks}
    # tasks of an earlier plan (another grid or replication count) stay on disk but leave the manifest
    for stale in [k for k in done if k not in planned_ids]:
        del done[stale]
    todo = [t for t in tasks if cfg.overwrite or done.get(t.task_id, {}).get("config_hash") != t.config_hash]
    worlds = sum(t.n_worlds for t in todo)
    progress = _Progress(experiment, len(todo), worlds, quiet)
    by_id = {t.task_id: t for t in todo}
    store.save_manifest(cfg.results_dir, experiment, manifest)
    try:
        for result in run_tasks(todo, dict(cfg.executor)):
            task = by_id[result.task_id]
            _write_result(cfg, task, result, prov)
            done[task.task_id] = {"config_hash": task.config_hash, "file": task.file, "rows": len(result.rows),
                                  "system": task.system, "point": task.point, "sequence": task.sequence,
                                  "replication": task.replication, "wall_s": round(result.wall_s, 3)}
            store.save_manifest(cfg.results_dir, experiment, manifest)
            progress.advance(task.n_worlds)
    finally:
        progress.close()
    return StageSummary(experiment, len(tasks), len(todo), len(tasks) - len(todo), worlds,
                        time.perf_counter() - t0, str(store.experiment_dir(cfg.results_dir, experiment)))
