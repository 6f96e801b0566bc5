"""Files written atomically: via a hidden temporary name, fsynced, renamed into place.

A reader never sees a partial file, and a finished file survives a crash of the
process or of the machine. Used by the results store, case libraries and reports.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq


def fsync_path(path: Path, directory: bool = False) -> None:
    """Flush a file (or a directory's entries) to the disk."""
    if directory and os.name != "posix":
        return  # directories cannot be opened for fsync on Windows
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_bytes(path: Path, write, make_parents: bool = True) -> None:
    """Write via a hidden temporary file, fsync it, rename it into place and fsync
    the directory: a reader never sees a partial file, and a finished file survives
    a crash of the process or of the machine (about 0.5 ms per file here)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        if make_parents:
            path.parent.mkdir(parents=True, exist_ok=True)
        write(tmp)
        fsync_path(tmp)
        os.replace(tmp, path)
        fsync_path(path.parent, directory=True)
    except OSError as exc:  # a full disk, say: the message names the file we could not write
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
    finally:
        if tmp.exists():
            tmp.unlink()


def write_text(path: Path, text: str, make_parents: bool = True) -> None:
    """A text file (UTF-8), written atomically; ``make_parents=False`` for a path the user named,
    whose directory must exist."""
    atomic_write_bytes(Path(path), lambda tmp: tmp.write_text(text, encoding="utf-8"), make_parents)


def save_figure_file(fig, path: Path, **kwargs) -> None:
    """A matplotlib figure, written atomically (the format from the final name's suffix)."""
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".") or "png"
    atomic_write_bytes(path, lambda tmp: fig.savefig(tmp, format=fmt, **kwargs))


def write_table(table: pa.Table, path: Path) -> None:
    atomic_write_bytes(path, lambda tmp: pq.write_table(table, tmp))


def write_json(data, path: Path) -> None:
    atomic_write_bytes(path, lambda tmp: tmp.write_text(json.dumps(data, indent=1, sort_keys=True, default=str)))
