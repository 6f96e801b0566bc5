"""File stamps (D89): what identifies a results file's present version without reading it.

A stage records, beside each file's sha256, the stamp of the file it wrote (``_stamps.json`` beside the
manifest, ``store.save_manifest``); a resume and the report cache trust a file whose stamp still holds as
the bytes that digest was taken of. Any write to it, a rename over it or a change of its times gives
another stamp (a ctime cannot be set back), so only a change within the file system's timestamp
granularity of the write itself (a few ms) would go unseen here; every read of the data (the report's)
hashes the bytes whatever the stamp.
"""

from __future__ import annotations

import os
from pathlib import Path

STAMPS = "_stamps.json"


def stamp(path: Path) -> list:
    """What identifies a file's present version without reading it: [size, mtime_ns, ctime_ns, inode]. Any
    write to it, a rename over it or a change of its times gives another (the ctime cannot be set back)."""
    st = os.stat(path)
    return [st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino]


def unchanged(path: Path, record: dict, stamps: dict | None, rel: str) -> bool:
    """Whether ``path`` (``rel``) is still the very file its stage wrote with the sha256 its manifest
    ``record`` has (``stamps``): then its bytes are the ones that digest was taken of, and they need not
    be read to know it (D89)."""
    got = (stamps or {}).get(rel)
    if not isinstance(got, list) or len(got) != 5 or record.get("sha256") is None or got[0] != record["sha256"]:
        return False
    try:
        return stamp(path) == got[1:]
    except OSError:
        return False
