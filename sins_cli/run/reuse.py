"""Reusing finished tasks across experiments (D57): a task whose config hash another experiment has
already finished is linked from there instead of being run again.

This is exact. A task's config hash covers everything that can change its rows: its settings (a
static system's hash holds no ``sins.*``, so a reading of SINS alone leaves it unchanged), its world
sequence and segments, replication, world seed stream and traces (``tasks.task_hash``); the rows are
a deterministic function of those. The experiment's name is not in the hash and not in the files
(the store adds it from the path when reading). Every file of the source entry is checked against
its recorded digest first (``store.verify_entry``: a bad one is quarantined and the task runs), then
hard-linked (copied where links are not possible) under a hidden name and renamed into place, and
the entry, its paths rewritten, goes into the new experiment's manifest.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from sins_cli.model.files import fsync_path
from sins_cli.run import store


def finished_index(results_dir, experiments) -> dict:
    """config hash -> (experiment, task id, manifest entry) of every task the experiments' manifests list
    (the first experiment listing a hash wins)."""
    index: dict = {}
    for e in experiments:
        if not (store.experiment_dir(results_dir, e) / store.MANIFEST).is_file():
            continue
        for task_id, entry in sorted(store.load_manifest(results_dir, e)["tasks"].items()):
            index.setdefault(entry.get("config_hash"), (e, task_id, entry))
    return index


def _link(src: Path, dst: Path) -> None:
    """dst becomes src's bytes, atomically: a hard link (or a copy) under a hidden name, renamed."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.with_name(f".{dst.name}.{os.getpid()}.link")
    try:
        if tmp.exists():
            tmp.unlink()
        try:
            os.link(src, tmp)
        except OSError:
            shutil.copyfile(src, tmp)
            fsync_path(tmp)
        os.replace(tmp, dst)
        fsync_path(dst.parent, directory=True)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror or str(exc), str(dst)) from None
    finally:
        if tmp.exists():
            tmp.unlink()


def adopt(results_dir, task, source) -> dict | None:
    """Link the files of ``source`` (experiment, task id, entry) as ``task``'s and return the entry for
    ``task``'s manifest; None when a source file does not verify (it is quarantined; the task runs)."""
    src_exp, _src_id, entry = source
    entry = dict(entry)
    if not store.verify_entry(results_dir, src_exp, entry):
        return None
    root = Path(results_dir)
    new = dict(entry, file=task.file, point=task.point, sequence=task.sequence, replication=task.replication,
               system=task.system)
    _link(root / "metrics" / f"experiment={src_exp}" / entry["file"], root / "metrics" / f"experiment={task.experiment}" / task.file)
    targets = {"trace": f"traces/experiment={task.experiment}/{task.file}",
               "cases": f"cases/experiment={task.experiment}/{task.task_id}.parquet"}
    for kind, rel in targets.items():
        if kind in entry:
            _link(root / entry[kind]["file"], root / rel)
            new[kind] = dict(entry[kind], file=rel)
    return new


def adopt_shared(results_dir, tasks: list, index: dict) -> int:
    """Give the experiment of ``tasks`` every task another experiment has finished with the same hash;
    returns how many were adopted (the manifest is saved once, with their entries)."""
    if not tasks:
        return 0
    experiment = tasks[0].experiment
    manifest = store.load_manifest(results_dir, experiment)
    done = manifest["tasks"]
    adopted = 0
    for t in tasks:
        if done.get(t.task_id, {}).get("config_hash") == t.config_hash:
            continue
        source = index.get(t.config_hash)
        if source is None or source[0] == experiment:
            continue
        entry = adopt(results_dir, t, source)
        if entry is not None:
            done[t.task_id] = entry
            adopted += 1
    if adopted:
        store.save_manifest(results_dir, experiment, manifest)
    return adopted


def add_to_index(index: dict, results_dir, experiment: str) -> None:
    """The experiment's finished tasks join the index (for the conditions after it)."""
    for k, v in finished_index(results_dir, [experiment]).items():
        index.setdefault(k, v)
