"""Files written atomically: via a hidden temporary name, fsynced, renamed into place; and
input files read within a limit.

A reader never sees a partial file, and a finished file survives a crash of the
process or of the machine. Used by the results store, case libraries and reports.
Every input file a user names (a world file, a suite or its list, a map and its image) is
read by ``read_regular``: regular files only (a device, a FIFO or a socket is refused without
blocking), and a size limit applied before a byte is read.
"""

from __future__ import annotations

import json
import os
import stat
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


def atomic_write_bytes(path: Path, write, make_parents: bool = True, keep_suffix: bool = False) -> None:
    """Write via a hidden temporary file, fsync it, rename it into place and fsync
    the directory: a reader never sees a partial file, and a finished file survives
    a crash of the process or of the machine (about 0.5 ms per file here). With
    ``keep_suffix`` the temporary ends in the final name's suffix, for writers that
    choose their format by it (an animation's)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp" + (path.suffix if keep_suffix else ""))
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


def write_bytes(data: bytes, path: Path) -> None:
    """Bytes (a file encoded elsewhere, ``run.tables.parquet_bytes``) written atomically (``atomic_write_bytes``)."""
    atomic_write_bytes(Path(path), lambda tmp: tmp.write_bytes(data))


def write_json(data, path: Path) -> None:
    atomic_write_bytes(path, lambda tmp: tmp.write_text(json.dumps(data, indent=1, sort_keys=True, default=str)))


class InputFileError(ValueError):
    """An input file that is not read: not a regular file, too big, or unreadable (the message says
    which; the caller names the file)."""

    def __init__(self, message: str, size: int | None = None):
        super().__init__(message)
        self.size = size  # the file's size, when it is too big


_NOT_REGULAR = ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"),
                (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                (stat.S_ISSOCK, "a socket"))


def _not_regular(mode: int) -> str:
    kind = next((name for test, name in _NOT_REGULAR if test(mode)), "not a regular file")
    return f"cannot read it: {kind}, not a regular file (only regular files are read)"


def _too_big(size: int, limit: int) -> InputFileError:
    return InputFileError(f"{size:,} bytes, more than the {limit:,} it may have", size)


def check_regular(path: str | Path, limit: int | None = None) -> int:
    """The size of a regular file within ``limit``, from its metadata alone (nothing is opened);
    InputFileError otherwise."""
    try:
        st = os.stat(path)
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the name
        raise InputFileError(f"cannot read it ({getattr(exc, 'strerror', None) or exc})") from None
    if not stat.S_ISREG(st.st_mode):
        raise InputFileError(_not_regular(st.st_mode))
    if limit is not None and st.st_size > limit:
        raise _too_big(st.st_size, limit)
    return st.st_size


def read_regular(path: str | Path, limit: int | None = None) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes; InputFileError for anything else.

    The file is opened without blocking (a FIFO's open would wait for a writer), checked on the
    open descriptor (a device or a FIFO has no meaningful size: it is refused, not read), its size
    compared with the limit before a byte is read, and at most ``limit`` + 1 bytes are read (a file
    growing meanwhile is refused too)."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the name
        raise InputFileError(f"cannot read it ({getattr(exc, 'strerror', None) or exc})") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise InputFileError(_not_regular(st.st_mode))
        if limit is not None and st.st_size > limit:
            raise _too_big(st.st_size, limit)
        chunks, got = [], 0
        while True:
            chunk = os.read(fd, 1 << 20 if limit is None else min(limit + 1 - got, 1 << 20))
            if not chunk:
                break
            chunks.append(chunk)
            got += len(chunk)
            if limit is not None and got > limit:
                raise _too_big(got, limit)
    except OSError as exc:
        raise InputFileError(f"cannot read it ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
    return b"".join(chunks)
