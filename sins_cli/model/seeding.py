"""One root seed, spawned per experiment / world sequence / replication / world.

Every world's geometry depends only on (root seed, experiment, world sequence,
replication, world index), never on the system, so all systems of one
replication see the same worlds. Each system's own random stream (noise,
exploration, random parameters) adds the system's label. The integer
``world_seed`` recorded with every result row regenerates that world alone.
"""

from __future__ import annotations

import zlib

import numpy as np


def label_key(label: str) -> int:
    """A stable 32-bit key for a name (crc32: identical across runs and machines)."""
    return zlib.crc32(label.encode("utf-8"))


def _as_int(ss: np.random.SeedSequence) -> int:
    words = ss.generate_state(2, dtype=np.uint32)
    return (int(words[0]) << 31) ^ int(words[1])


def world_seed(root: int, experiment: str, sequence: str, replication: int, index: int) -> int:
    """The integer seed of one world (63 bits)."""
    ss = np.random.SeedSequence(int(root), spawn_key=(label_key(experiment), label_key(sequence),
                                                      int(replication), int(index)))
    return _as_int(ss)


def system_seed(world_seed_value: int, system_label: str) -> np.random.SeedSequence:
    """The seed of a system's own random stream in one world."""
    return np.random.SeedSequence(int(world_seed_value), spawn_key=(label_key(system_label),))


def world_seed_sequence(world_seed_value: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(int(world_seed_value))
