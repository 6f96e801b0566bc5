"""The manifest's journal: every finished task's entry, appended the moment its files are written.

Rewriting the whole manifest after every task made a stage quadratic in its task count, so the
stage rewrites it at most once a second (D54). Between two rewrites each finished task's entry
is appended to ``_manifest.journal`` beside the manifest, one JSON line, flushed and fsynced
(a line is small, so this costs far less than the manifest), and the next rewrite of the
manifest empties the journal. Reading a manifest replays its journal, so a stage killed by
SIGKILL or a crash still skips every task it finished, as before. A torn last line (a kill
during the append) is ignored: its task runs again.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from sins_cli.model.files import fsync_path

JOURNAL = "_manifest.journal"


def journal_path(root: Path) -> Path:
    return Path(root) / JOURNAL


def append(root: Path, task_id: str, entry: dict) -> None:
    """Append one finished task's manifest entry, durably (the file, and its directory when new)."""
    path = journal_path(root)
    new = not path.exists()
    line = json.dumps({"task": task_id, "entry": entry}, sort_keys=True) + "\n"
    with open(path, "ab") as fh:
        fh.write(line.encode("utf-8"))
        fh.flush()
        os.fsync(fh.fileno())
    if new:
        fsync_path(path.parent, directory=True)


def replay(root: Path, tasks: dict) -> int:
    """Add the journal's entries to a manifest's tasks (later lines win); returns how many were read.
    Lines that are not a complete {"task", "entry"} object are skipped."""
    path = journal_path(root)
    try:
        raw = path.read_bytes()
    except OSError:
        return 0
    n = 0
    for line in raw.split(b"\n"):
        try:
            item = json.loads(line)
        except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
            continue
        if isinstance(item, dict) and isinstance(item.get("task"), str) and isinstance(item.get("entry"), dict):
            tasks[item["task"]] = item["entry"]
            n += 1
    return n


def clear(root: Path) -> None:
    """Empty the journal once the manifest holds its entries."""
    try:
        journal_path(root).unlink()
    except FileNotFoundError:
        pass
