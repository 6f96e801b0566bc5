"""The results store: Parquet datasets, manifests and provenance.

Layout under ``results_dir``::

    metrics/experiment=<name>/system=<system>/<task>.parquet   one row per world
    metrics/experiment=<name>/_manifest.json                    tasks done, config hashes, provenance
    cases/experiment=<name>/<task>.parquet                      SINS case library after each replication
    traces/experiment=<name>/system=<system>/<task>.parquet     per-step traces of chosen worlds

``metrics`` is a standard hive-partitioned Parquet dataset (pyarrow, pandas,
DuckDB, polars read it). Files are written to a hidden temporary name and
renamed into place, so a reader never sees a partial file, and the manifest is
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

MANIFEST = "_manifest.json"
PARTITION_COLUMNS = ("experiment", "system")


class StoreError(OSError):
    """A results directory that cannot be used; the message names the problem."""


def experiment_dir(results_dir: str | Path, experiment: str) -> Path:
    return Path(results_dir) / "metrics" / f"experiment={experiment}"


def _atomic_write_bytes(path: Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_table(table: pa.Table, path: Path) -> None:
    _atomic_write_bytes(path, lambda tmp: pq.write_table(table, tmp))


def write_json(data, path: Path) -> None:
    _atomic_write_bytes(path, lambda tmp: tmp.write_text(json.dumps(data, indent=1, sort_keys=True, default=str)))


def check_writable(results_dir: str | Path) -> None:
    """Raise StoreError unless results_dir can be created and written."""
    root = Path(results_dir)
    try:
        root.mkdir(parents=True, exist_ok=True)
        probe = root / f".write-probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise StoreError(f"results_dir: cannot write to {str(root)!r}: {exc.strerror or exc}") from None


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


def load_manifest(results_dir: str | Path, experiment: str) -> dict:
    path = experiment_dir(results_dir, experiment) / MANIFEST
    if not path.is_file():
        return {"experiment": experiment, "tasks": {}}
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise StoreError(f"manifest {str(path)!r} is unreadable: {exc}") from None
    data.setdefault("tasks", {})
    return data


def save_manifest(results_dir: str | Path, experiment: str, manifest: dict) -> None:
    write_json(manifest, experiment_dir(results_dir, experiment) / MANIFEST)


def rows_table(rows: pd.DataFrame, metadata: dict) -> pa.Table:
    table = pa.Table.from_pandas(rows.drop(columns=[c for c in PARTITION_COLUMNS if c in rows.columns]),
                                 preserve_index=False)
    md = dict(table.schema.metadata or {})
    md[b"sins"] = json.dumps(metadata, sort_keys=True, default=str).encode()
    return table.replace_schema_metadata(md)


def read_metrics(results_dir: str | Path, experiment: str, only_manifest: bool = True) -> pd.DataFrame:
    """All rows of one experiment (those listed in its manifest, by default)."""
    root = experiment_dir(results_dir, experiment)
    manifest = load_manifest(results_dir, experiment)
    frames = []
    if only_manifest:
        entries = sorted(manifest["tasks"].values(), key=lambda e: e["file"])
        for e in entries:
            df = pq.read_table(root / e["file"]).to_pandas()
            df.insert(0, "system", e["system"])
            df.insert(0, "experiment", experiment)
            frames.append(df)
    else:
        for f in sorted(root.glob("system=*/*.parquet")):
            df = pq.read_table(f).to_pandas()
            df.insert(0, "system", f.parent.name.split("=", 1)[1])
            df.insert(0, "experiment", experiment)
            frames.append(df)
    if not frames:
        return pd.DataFrame()
    return pd.concat(frames, ignore_index=True)
