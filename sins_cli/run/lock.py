"""One run per results directory: an advisory lock, ``results_dir/.lock``.

A run takes the lock (``flock``, exclusive, not blocking) before its first write and holds
it to the end; the operating system releases it when the process ends, however it ends
(kill -9 included), so a stale lock file never blocks anyone. The directory itself is locked too:
a lock file removed by hand while its run goes on (its lock went with it) lets no second run in. A
second run on the same
directory stops at once with one line naming the first run's pid, or waits for it with
``wait_for_lock=true``. A run that created ``results_dir`` and wrote nothing into it
(it failed before its first task) removes it again.
"""

from __future__ import annotations

import contextlib
import errno
import os
from collections.abc import Iterator
from pathlib import Path

from sins_cli.run.store import StoreError

LOCK_NAME = ".lock"

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no locking, as before
    fcntl = None


def _holder(path: Path) -> str:
    try:
        pid = path.read_text().strip()
    except OSError:
        pid = ""
    return f"pid {pid}" if pid.isdigit() else "another process"


@contextlib.contextmanager
def results_lock(results_dir: str | Path, wait: bool = False, key: str = "results_dir") -> Iterator[Path]:
    """Hold ``results_dir/.lock`` for the ``with`` block; raise StoreError (one line) when another
    run holds it and ``wait`` is false. Creates ``results_dir`` (a run writes there anyway)."""
    root = Path(results_dir)
    path = root / LOCK_NAME
    if fcntl is None:
        yield path
        return
    created = [d for d in (root, *root.parents) if not d.exists()]  # innermost first
    try:
        root.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise StoreError(f"{key}: cannot create the lock {str(path)!r}: {exc.strerror or exc}") from None
    dir_fd = None
    try:
        # the file, then the directory (whose lock no removal of the file can take away)
        for target in ("file", "directory"):
            if target == "directory":
                with contextlib.suppress(OSError):
                    dir_fd = os.open(root, os.O_RDONLY)
                if dir_fd is None:  # a directory that cannot be opened: the file's lock alone, as before
                    break
            try:
                fcntl.flock(fd if dir_fd is None else dir_fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
            except OSError as exc:
                if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise StoreError(f"{key}: {str(root)!r} is in use by another run ({_holder(path)}); wait for "
                                     f"it to finish, set wait_for_lock=true, or use another results_dir") from None
                if dir_fd is not None:  # no locking of directories here: the file's lock alone
                    break
                raise StoreError(f"{key}: cannot lock {str(path)!r}: {exc.strerror or exc}") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield path
    finally:
        if created and [p.name for p in root.iterdir()] == [LOCK_NAME]:
            path.unlink()  # a run that wrote nothing leaves nothing behind
            for d in created:
                with contextlib.suppress(OSError):
                    d.rmdir()
        os.close(fd)  # closing the descriptors releases the locks
        if dir_fd is not None:
            os.close(dir_fd)
