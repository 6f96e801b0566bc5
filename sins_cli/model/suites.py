"""World suites: a user's own maps run as one sequence, SINS keeping its library across them.

``world.suite`` names a directory of world files (``*.json``, name order), a glob
(``maps/*.json``), or a text file listing world files one per line (relative to the list;
blank lines and ``#`` comments skipped). Every file is read and checked once, in the
parent process, and travels with the tasks, so workers need no shared disk. A sequence
of N worlds takes the suite's files in order (``world.suite_order=name``) or in a new
seeded order per replication (``shuffle``), cycling when N is larger than the suite.
"""

from __future__ import annotations

import glob
import hashlib
from pathlib import Path

import numpy as np

from sins_cli.model.seeding import label_key
from sins_cli.model.files import InputFileError, read_regular
from sins_cli.model.world import (World, WorldFileError, check_world_file_size, read_world_bytes, world_from_bytes,
                                  world_from_dict)

MAX_SUITE = 100_000  # files in a suite
MAX_LIST_BYTES = 16 * 2 ** 20  # a suite's list file (100,000 names of 160 characters)
MAX_SUITE_BYTES = 2 ** 30  # all of a suite's files together (they are held in memory and sent with the tasks)


class SuiteError(WorldFileError):
    """A suite that cannot be used; the message names the suite or the file."""


def suite_files(spec: str) -> list[Path]:
    """The world files a suite names, in name order (a list file keeps its own order)."""
    path = Path(spec)
    if any(ch in spec for ch in "*?["):
        files = sorted(Path(p) for p in glob.glob(spec) if Path(p).is_file())
        if not files:
            raise SuiteError(f"suite {spec!r}: the glob matches no file")
    elif path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() == ".json" and p.is_file())
        if not files:
            raise SuiteError(f"suite {spec!r}: no world files (*.json) in this directory")
    elif path.is_file():
        try:
            lines = read_regular(path, MAX_LIST_BYTES).decode("utf-8").splitlines()
        except (InputFileError, UnicodeDecodeError) as exc:
            raise SuiteError(f"suite {spec!r}: the list: {exc}") from None
        files = [path.parent / ln.strip() for ln in lines if ln.strip() and not ln.strip().startswith("#")]
        if not files:
            raise SuiteError(f"suite {spec!r}: the list names no world file")
    else:
        raise SuiteError(f"suite {spec!r}: no such directory, file or glob")
    if len(files) > MAX_SUITE:
        raise SuiteError(f"suite {spec!r}: {len(files):,} files is more than {MAX_SUITE:,}")
    return files


def read_suite(spec: str) -> list[tuple[Path, bytes]]:
    """The bytes of every world file of the suite: each a regular file within the world file's size
    limit, checked before it is read (D42). A file that is not raises SuiteError naming it."""
    files = suite_files(spec)
    total = 0
    for p in files:  # every limit from the files' metadata, before the first is read
        try:
            total += check_world_file_size(p)
        except WorldFileError as exc:
            raise SuiteError(f"suite {spec!r}: {exc}") from None
    if total > MAX_SUITE_BYTES:
        raise SuiteError(f"suite {spec!r}: its files hold {total:,} bytes together, more than the "
                         f"{MAX_SUITE_BYTES:,} a suite may have")
    out = []
    for p in files:
        try:
            out.append((p, read_world_bytes(p)))
        except WorldFileError as exc:
            raise SuiteError(f"suite {spec!r}: {exc}") from None
    return out


def load_suite(spec: str, files: list[tuple[Path, bytes]] | None = None) -> list[dict]:
    """Every world of the suite (``files`` from ``read_suite``, else read now), checked:
    [{name, sha256, world (its JSON form)}]. A bad file among good ones raises SuiteError naming it."""
    out = []
    for p, raw in read_suite(spec) if files is None else files:
        try:
            world = world_from_bytes(raw, str(p))
        except WorldFileError as exc:
            raise SuiteError(f"suite {spec!r}: {exc}") from None
        out.append({"name": p.name, "sha256": hashlib.sha256(raw).hexdigest(), "world": world.to_dict()})
    return out


def suite_digest(suite: list[dict]) -> str:
    """One digest of the suite's names and contents (a task's config hash changes with either)."""
    h = hashlib.sha256()
    for entry in suite:
        h.update(f"{entry['name']}\0{entry['sha256']}\n".encode())
    return h.hexdigest()


def suite_order(n_files: int, n_worlds: int, order: str, seed: int, stream: str, sequence: str,
                replication: int) -> np.ndarray:
    """The file index of each world of a sequence: name order, or a seeded permutation per replication."""
    if order == "shuffle":
        ss = np.random.SeedSequence(int(seed), spawn_key=(label_key(stream), label_key(sequence), int(replication),
                                                           label_key("suite-order")))
        perm = np.random.default_rng(ss).permutation(n_files)
    else:
        perm = np.arange(n_files)
    return perm[np.arange(n_worlds) % n_files]


def suite_worlds(suite: list[dict]) -> list[World]:
    return [world_from_dict(entry["world"]) for entry in suite]
