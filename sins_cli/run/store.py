"""The results store: Parquet datasets, manifests and provenance.

Layout under ``results_dir``::

    metrics/experiment=<name>/system=<system>/<task>.parquet   one row per world
    metrics/experiment=<name>/_manifest.json                    tasks done, config hashes, provenance
    cases/experiment=<name>/<task>.parquet                      SINS case library after each replication
    traces/experiment=<name>/system=<system>/<task>.parquet     per-step traces of chosen worlds

``metrics`` is a standard hive-partitioned Parquet dataset (pyarrow, pandas,
DuckDB, polars read it). Files are written to a hidden temporary name, fsynced
and renamed into place, so a reader never sees a partial file, and the manifest is
rewritten the same way after each task: an interrupted run loses nothing that
finished and the next run resumes. Names starting with '.' or '_' are ignored
by Parquet dataset readers.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import subprocess
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from sins_cli.model.files import atomic_write_bytes, fsync_path, write_json, write_table  # noqa: F401

MANIFEST = "_manifest.json"
PARTITION_COLUMNS = ("experiment", "system")


class StoreError(OSError):
    """A results directory that cannot be used; the message names the problem."""


def experiment_dir(results_dir: str | Path, experiment: str) -> Path:
    return Path(results_dir) / "metrics" / f"experiment={experiment}"


def check_writable(results_dir: str | Path, key: str = "results_dir") -> None:
    """Raise StoreError unless ``results_dir`` is (or can become) a writable directory.

    Nothing is created: the probe is a hidden file in the deepest directory of the
    path that exists, removed at once, so a run refused for another reason
    leaves no empty results directory behind.
    """
    root = Path(results_dir)
    probe_dir = root
    while not probe_dir.exists():
        if probe_dir.is_symlink():
            raise StoreError(f"{key}: {str(probe_dir)!r} is a broken symbolic link")
        if probe_dir.parent == probe_dir:
            break
        probe_dir = probe_dir.parent
    if not probe_dir.is_dir():
        what = "is" if probe_dir == root else f"is inside {str(probe_dir)!r}, which is"
        raise StoreError(f"{key}: {str(root)!r} {what} a file, not a directory")
    probe = probe_dir / f".sins-write-probe-{os.getpid()}"
    try:
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        where = str(root) if probe_dir == root else f"{root} (in {probe_dir})"
        raise StoreError(f"{key}: cannot write to {where!r}: {exc.strerror or exc}") from None


def git_info() -> dict:
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True,
                                timeout=10).stdout.strip()
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                                capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return {"commit": "unknown", "dirty": None}
    return {"commit": commit or "unknown", "dirty": bool(status) if commit else None}


def package_versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for name in ("sins", "numpy", "numba", "pandas", "pyarrow", "hydra-core", "dask", "distributed"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def provenance(config: dict, seed: int) -> dict:
    return {"git": git_info(), "packages": package_versions(), "seed": seed, "config": config,
            "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def remove_stale_temporaries(root: Path) -> int:
    """Delete the hidden temporary files (``.<name>.<pid>.tmp``) that a writer killed mid-write
    left under ``root``; those of live processes stay. Returns how many were removed."""
    removed = 0
    if not root.is_dir():
        return 0
    for tmp in root.rglob(".*.tmp"):
        parts = tmp.name.rsplit(".", 2)
        if len(parts) == 3 and parts[1].isdigit() and not _pid_alive(int(parts[1])):
            try:
                tmp.unlink()
                removed += 1
            except OSError:
                pass
    return removed


def load_manifest(results_dir: str | Path, experiment: str, drop_missing: bool = True) -> dict:
    """The experiment's manifest (an empty one if there is none).

    With ``drop_missing`` (what a resuming stage wants), entries that are malformed
    or whose file is gone are left out, so their tasks run again; leftover
    temporaries of killed writers are removed. Without it, a missing file is a
    StoreError (a reader must not silently lose rows).
    """
    root = experiment_dir(results_dir, experiment)
    path = root / MANIFEST
    if drop_missing:
        remove_stale_temporaries(root)
        remove_stale_temporaries(Path(results_dir) / "traces" / f"experiment={experiment}")
    if not path.is_file():
        return {"experiment": experiment, "tasks": {}}
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise StoreError(f"manifest {str(path)!r}: unreadable ({type(exc).__name__}); delete it to recompute "
                         f"the experiment") from None
    if not isinstance(data, dict) or not isinstance(data.get("tasks", {}), dict):
        raise StoreError(f"manifest {str(path)!r}: malformed; delete it to recompute the experiment")
    data.setdefault("tasks", {})
    tasks = data["tasks"]
    for task_id, entry in list(tasks.items()):
        ok = (isinstance(entry, dict) and isinstance(entry.get("file"), str) and isinstance(entry.get("system"), str)
              and isinstance(entry.get("config_hash"), str) and ".." not in Path(entry["file"]).parts)
        if ok and (root / entry["file"]).is_file():
            continue
        if not drop_missing:
            what = "is malformed" if not ok else f"lists {entry['file']!r}, which is missing"
            raise StoreError(f"manifest {str(path)!r}: task {task_id!r} {what}; run the experiment again to "
                             f"recompute it")
        del tasks[task_id]
    return data


def save_manifest(results_dir: str | Path, experiment: str, manifest: dict) -> None:
    write_json(manifest, experiment_dir(results_dir, experiment) / MANIFEST)


def rows_table(rows: pd.DataFrame, metadata: dict) -> pa.Table:
    table = pa.Table.from_pandas(rows.drop(columns=[c for c in PARTITION_COLUMNS if c in rows.columns]),
                                 preserve_index=False)
    md = dict(table.schema.metadata or {})
    md[b"sins"] = json.dumps(metadata, sort_keys=True, default=str).encode()
    return table.replace_schema_metadata(md)


def _read_table(path: Path) -> pd.DataFrame:
    try:
        return pq.read_table(path).to_pandas()
    except Exception as exc:  # a damaged file: one line, not a traceback
        raise StoreError(f"results file {str(path)!r}: unreadable ({type(exc).__name__}); delete it and run the "
                         f"experiment again to recompute it") from None


def read_metrics(results_dir: str | Path, experiment: str, only_manifest: bool = True) -> pd.DataFrame:
    """All rows of one experiment (those listed in its manifest, by default)."""
    root = experiment_dir(results_dir, experiment)
    frames = []
    if only_manifest:
        manifest = load_manifest(results_dir, experiment, drop_missing=False)
        entries = sorted(manifest["tasks"].values(), key=lambda e: e["file"])
        for e in entries:
            df = _read_table(root / e["file"])
            df.insert(0, "system", e["system"])
            df.insert(0, "experiment", experiment)
            frames.append(df)
    else:
        for f in sorted(root.glob("system=*/*.parquet")):
            df = _read_table(f)
            df.insert(0, "system", f.parent.name.split("=", 1)[1])
            df.insert(0, "experiment", experiment)
            frames.append(df)
    if not frames:
        return pd.DataFrame()
    return pd.concat(frames, ignore_index=True)
