"""The results store: Parquet datasets, manifests and provenance.

Layout under ``results_dir``::

    metrics/experiment=<name>/system=<system>/<task>.parquet   one row per world
    metrics/experiment=<name>/_manifest.json                    tasks done, config hashes, provenance
    cases/experiment=<name>/<task>.parquet                      SINS case library after each replication
    traces/experiment=<name>/system=<system>/<task>.parquet     per-step traces of chosen worlds

``metrics`` is a standard hive-partitioned Parquet dataset (pyarrow, pandas, DuckDB, polars read it). Files
are written to a hidden temporary name, fsynced and renamed into place, so a reader never sees a partial file,
and the manifest is rewritten the same way after each task: an interrupted run loses nothing that finished and
the next run resumes. Names starting with '.' or '_' are ignored by Parquet dataset readers.

Each manifest entry records its files' row counts and sha256 digests (its metrics file,
and its trace and case library when the task wrote them). Every read checks a file
against its entry (``verify_entry`` on resume, ``read_verified`` in the report): a
file that is missing, unreadable or does not match is moved to
``results_dir/.quarantine/<same relative path>`` with one ``warning:`` line, and is
never read (decision D43).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import platform
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING

import pyarrow as pa
import pyarrow.parquet as pq

from sins_cli.model.files import atomic_write_bytes, fsync_path, write_bytes, write_json, write_table  # noqa: F401
from sins_cli.run import journal, workers
from sins_cli.run.stamps import STAMPS, stamp, unchanged  # noqa: F401  (the store's, D89)
from sins_cli.run.tables import PARTITION_COLUMNS, pandas_table, rows_table, with_metadata  # noqa: F401

if TYPE_CHECKING:  # pandas is imported where it is used: a run with nothing to do needs none
    import pandas as pd

MANIFEST = "_manifest.json"
QUARANTINE = ".quarantine"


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


def git_info(here: Path | None = None) -> dict:
    """The commit of checkout ``here`` (default: this package's); dirty: a tracked file but reports/ changed."""
    here = Path(__file__).resolve().parent if here is None else Path(here)

    def git(*args) -> str:
        return subprocess.run(["git", *args], cwd=here, capture_output=True, text=True, timeout=10).stdout.strip()
    try:
        commit, status = git("rev-parse", "HEAD"), git("status", "--porcelain", "--untracked-files=no", "--",
                                                       ":(top,exclude)reports")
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


def load_manifest(results_dir: str | Path, experiment: str, drop_missing: bool = True, clean: bool = True) -> dict:
    """The experiment's manifest (an empty one if there is none).

    With ``drop_missing`` (what a resuming stage wants), malformed entries are left out, so their tasks run
    again, and leftover temporaries of killed writers are removed (unless ``clean`` is false: a look that
    writes nothing). Without it, a malformed entry is a StoreError. Whether the files of an entry are there
    and match it is for ``verify_entry`` / ``read_verified``."""
    root = experiment_dir(results_dir, experiment)
    path = root / MANIFEST
    if drop_missing and clean:
        remove_stale_temporaries(root)
        remove_stale_temporaries(Path(results_dir) / "traces" / f"experiment={experiment}")
    if not path.is_file():
        data = {"experiment": experiment, "tasks": {}}
        journal.replay(root, data["tasks"])  # tasks finished before the manifest was first written
        return data
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise StoreError(f"manifest {str(path)!r}: unreadable ({type(exc).__name__}); delete it to recompute "
                         f"the experiment") from None
    if not isinstance(data, dict) or not isinstance(data.get("tasks", {}), dict):
        raise StoreError(f"manifest {str(path)!r}: malformed; delete it to recompute the experiment")
    data.setdefault("tasks", {})
    tasks = data["tasks"]
    journal.replay(root, tasks)  # the tasks finished since the manifest was last written (D54)
    for task_id, entry in list(tasks.items()):
        if _well_formed(entry):
            continue
        if not drop_missing:
            raise StoreError(f"manifest {str(path)!r}: task {task_id!r} is malformed; run the experiment again to "
                             f"recompute it")
        del tasks[task_id]
    return data


def _well_formed(entry) -> bool:
    def relative(f) -> bool:
        return isinstance(f, str) and bool(f) and not Path(f).is_absolute() and ".." not in Path(f).parts

    return (isinstance(entry, dict) and relative(entry.get("file")) and isinstance(entry.get("system"), str)
            and isinstance(entry.get("config_hash"), str)
            and all(isinstance(entry.get(k), dict) and relative(entry[k].get("file"))
                    for k in ("trace", "cases") if k in entry))


def save_manifest(results_dir: str | Path, experiment: str, manifest: dict, stamps: dict | None = None) -> None:
    """Write the manifest atomically; it now holds the journal's entries, so the journal is emptied. With
    ``stamps`` (``load_stamps``), those of the files it lists are written first, beside it."""
    if stamps is not None:
        listed = {rel for e in manifest["tasks"].values() for _k, rel, _r in entry_files(experiment, e)}
        write_json({rel: v for rel, v in sorted(stamps.copy().items()) if rel in listed},  # copy: writers add
                   experiment_dir(results_dir, experiment) / STAMPS)
    write_json(manifest, experiment_dir(results_dir, experiment) / MANIFEST)
    journal.clear(experiment_dir(results_dir, experiment))


def _read_table(path: Path) -> pd.DataFrame:
    try:
        return pq.read_table(path).to_pandas()
    except Exception as exc:  # a damaged file: one line, not a traceback
        raise StoreError(f"results file {str(path)!r}: unreadable ({type(exc).__name__}); delete it and run the "
                         f"experiment again to recompute it") from None


# --- verified reads (decision D43) -----------------------------------------------------------------

class Unverified(Exception):
    """A results file that is missing, unreadable or unlike its manifest entry; the message says how."""


def digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def file_record(results_dir: str | Path, rel: str, rows: int) -> dict:
    """What a manifest entry records of a file just written: its path relative to ``results_dir``, its row
    count and the sha256 of its bytes."""
    return {"file": rel, "rows": int(rows), "sha256": digest((Path(results_dir) / rel).read_bytes())}


def load_stamps(results_dir: str | Path, experiment: str) -> dict:
    """path relative to results_dir -> [sha256, *stamp] of the experiment's files as its stage wrote them
    (``save_manifest``); {} when there is no such file or it cannot be read (then every file is hashed)."""
    try:
        data = json.loads((experiment_dir(results_dir, experiment) / STAMPS).read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def warn(line: str) -> None:
    """One ``warning:`` line on stderr."""
    print(line, file=sys.stderr, flush=True)


def quarantine(results_dir: str | Path, rel: str, reason: str, consequence: str) -> None:
    """Move ``results_dir/rel`` to ``results_dir/.quarantine/rel`` (if it is there) and say so in one line."""
    root = Path(results_dir)
    src, dest = root / rel, root / QUARANTINE / rel
    moved = ""
    if src.exists() or src.is_symlink():
        try:
            dest.parent.mkdir(parents=True, exist_ok=True)
            if dest.is_dir() and not dest.is_symlink():
                import shutil

                shutil.rmtree(dest)
            os.replace(src, dest)
            moved = f"; moved to {QUARANTINE}/{rel}"
        except OSError as exc:
            moved = f"; could not be moved aside ({exc.strerror or type(exc).__name__})"
    elif dest.exists():
        moved = f" (an earlier read moved it to {QUARANTINE}/{rel})"
    warn(f"warning: {rel}: {reason}{moved}; {consequence}")


# what each kind of file carries in its Parquet metadata: the key of its JSON provenance (with its
# config_hash), and the name a mismatch is told by
_KINDS = {"metrics": (b"sins", "results file"), "trace": (b"sins", "trace"), "cases": (b"provenance", "case library")}


def _metadata_of(schema, kind: str) -> dict | None:
    md = schema.metadata or {}
    key = _KINDS[kind][0]
    if key not in md or (kind == "cases") != (md.get(b"format") == b"sins-cases"):
        return None
    try:
        out = json.loads(md[key])
    except (ValueError, UnicodeDecodeError, RecursionError):
        return None
    if not isinstance(out, dict) or (kind == "trace") != (out.get("kind") == "trace"):
        return None
    return out


def check_file(path: Path, record: dict, config_hash: str, kind: str, columns: dict | None = None,
               table: bool = False, stamps: dict | None = None, rel: str = ""):
    """``path`` checked against its manifest ``record``; raises Unverified. Returns its table with ``table``.

    A recorded sha256 must match the file's bytes (read once): then, unless its table is wanted, nothing more
    is read. Without a digest (an older manifest) and whenever the table is read, what the file says of itself
    is checked: readable Parquet, the recorded row count, the config hash in its metadata (older traces have
    none) and the ``columns`` given (name -> the value of every row).
    """
    if not table and unchanged(path, record, stamps, rel):  # the file its stage wrote, not touched since (D89)
        return None
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise Unverified("missing") from None
    except OSError as exc:
        raise Unverified(f"unreadable ({exc.strerror or type(exc).__name__})") from None
    want = record.get("sha256")
    if want is not None and digest(data) != want:
        raise Unverified("does not match the manifest (its sha256 differs)")
    if want is not None and not table:
        return None
    try:
        pf = pq.ParquetFile(pa.BufferReader(data))
        rows, schema = pf.metadata.num_rows, pf.schema_arrow
        out = pf.read() if table else None
    except Exception as exc:  # pyarrow raises ArrowInvalid, OSError, ... on damaged bytes
        raise Unverified(f"not a readable Parquet file ({type(exc).__name__})") from None
    if "rows" in record and rows != record["rows"]:
        raise Unverified(f"does not match the manifest ({rows} rows, the manifest says {record['rows']})")
    meta = _metadata_of(schema, kind)
    if meta is None and kind != "trace":  # a trace written before traces carried their config hash has none
        raise Unverified(f"does not match the manifest (not a {_KINDS[kind][1]} of this store)")
    if meta is not None and meta.get("config_hash") != config_hash:
        raise Unverified(f"does not match the manifest (config hash {str(meta.get('config_hash'))[:16]}, the "
                         f"manifest says {config_hash})")
    for name, value in (columns or {}).items():
        if out is not None and value is not None and out.num_rows:
            if name not in out.column_names or set(out[name].unique().to_pylist()) != {value}:
                raise Unverified(f"does not match the manifest (its {name} column is not {value!r} in every row)")
    return out


def entry_files(experiment: str, entry: dict) -> list:
    """(kind, path relative to results_dir, record) of every file a manifest entry records."""
    out = [("metrics", f"metrics/experiment={experiment}/{entry['file']}", entry)]
    return out + [(k, entry[k]["file"], entry[k]) for k in ("trace", "cases") if k in entry]


def verify_entry(results_dir: str | Path, experiment: str, entry: dict, expected: dict | None = None,
                 stamps: dict | None = None) -> bool:
    """On resume: whether every file of a finished task matches its manifest ``entry``; the files that do
    not are quarantined (one line each) and the task must run again.

    ``expected`` (kind -> path relative to results_dir) names the trace and case library the task writes;
    it matters only for an entry from before digests were recorded, whose files are then checked for
    what they say of themselves and recorded in ``entry`` (so each is hashed once)."""
    root = Path(results_dir)
    files = entry_files(experiment, entry)
    old = "sha256" not in entry
    if old:
        files += [(k, rel, {}) for k, rel in (expected or {}).items() if k not in entry]
    ok = True
    for kind, rel, record in files:
        try:
            check_file(root / rel, record, entry["config_hash"], kind, stamps=stamps, rel=rel)
        except Unverified as exc:
            quarantine(results_dir, rel, str(exc), "its task runs again")
            ok = False
    if ok and old:
        for kind, rel, record in files:
            if "sha256" not in record:
                fresh = file_record(results_dir, rel, pq.read_metadata(root / rel).num_rows)
                if kind == "metrics":
                    entry.update(rows=fresh["rows"], sha256=fresh["sha256"])
                else:
                    entry[kind] = fresh
    return ok


def _verified_table(results_dir, rel: str, e: dict):
    """(table, None) of a metrics file that verifies (``check_file``), else (None, why); the caller quarantines."""
    try:
        return check_file(Path(results_dir) / rel, e, e["config_hash"], "metrics",
                          columns={"config_hash": e["config_hash"]}, table=True), None
    except Unverified as exc:
        return None, exc


def read_verified(results_dir: str | Path, experiment: str) -> tuple[dict, pd.DataFrame]:
    """The manifest of one experiment, cut to the tasks whose metrics file verifies, and their rows (read on threads).

    A file that is missing or does not match its entry is quarantined with one ``warning:`` line and its task
    left out (a run recomputes it). ``missing_tasks`` says which planned tasks are not there."""
    import pandas as pd

    manifest = load_manifest(results_dir, experiment, drop_missing=False)
    runs, kept, systems = [], {}, []
    order = sorted(manifest["tasks"].items(), key=lambda kv: kv[1]["file"])
    rels = [f"metrics/experiment={experiment}/{e['file']}" for _t, e in order]
    with ThreadPoolExecutor(max_workers=min(4, workers.cores())) as pool:
        for (task_id, e), rel, (t, exc) in zip(order, rels, pool.map(
                _verified_table, [results_dir] * len(order), rels, [e for _t, e in order])):
            if t is None:
                quarantine(results_dir, rel, str(exc), "its task is left out (a run recomputes it)")
                continue
            if clash := [c for c in ("system", "experiment") if c in t.column_names]:  # insert's error, as it was
                raise ValueError(f"cannot insert {clash[0]}, already exists")
            pandas_md = (t.schema.metadata or {}).get(b"pandas")
            if not runs or not t.schema.equals(runs[-1][0][0].schema) or pandas_md != runs[-1][1]:
                runs.append(([], pandas_md))
            runs[-1][0].append(t)
            systems += [e["system"]] * t.num_rows
            kept[task_id] = e
    planned = {str(t) for t in p} if isinstance(p := manifest.get("planned"), list) else set(manifest["tasks"])
    manifest["missing"] = sorted(planned - set(manifest["tasks"]))  # the quarantined have their own line
    manifest["planned"] = sorted(planned)
    manifest["tasks"] = kept
    if not runs:
        return manifest, pd.DataFrame()
    out = pd.concat([pa.concat_tables(r).replace_schema_metadata({b"pandas": md} if md else None).to_pandas()
                     for r, md in runs], ignore_index=True)  # then the columns each file's insert gave (text)
    probe = pd.DataFrame(index=range(1)).assign(system=next(iter(kept.values()))["system"], experiment=experiment)
    out.insert(0, "system", pd.array(systems, dtype=probe["system"].dtype))
    out.insert(0, "experiment", pd.array([experiment] * len(out), dtype=probe["experiment"].dtype))
    return manifest, out


def missing_tasks(manifest: dict) -> tuple[list, int]:
    """(the planned tasks a manifest from ``read_verified`` does not list, how many were planned). The
    plan is recorded by the run (``planned``); a manifest from before that counts the tasks it lists."""
    return list(manifest.get("missing", [])), len(manifest.get("planned", manifest.get("tasks", {})))


def read_trace(results_dir: str | Path, experiment: str, entry: dict) -> pd.DataFrame | None:
    """The per-step trace of a finished task, verified against its manifest entry; None when the task
    wrote none or its file does not verify (then it is quarantined with one line)."""
    record = entry.get("trace")
    if record is None:
        if "sha256" in entry:
            return None  # recorded by a run that records traces: this task wrote none
        record = {"file": f"traces/experiment={experiment}/{entry['file']}"}
        if not (Path(results_dir) / record["file"]).is_file():
            return None
    try:
        table = check_file(Path(results_dir) / record["file"], record, entry["config_hash"], "trace",
                           columns={"point": entry.get("point"), "replication": entry.get("replication")},
                           table=True)
    except Unverified as exc:
        quarantine(results_dir, record["file"], str(exc), "the report leaves it out (a run recomputes it)")
        return None
    return table.to_pandas()


def read_metrics(results_dir: str | Path, experiment: str, only_manifest: bool = True) -> pd.DataFrame:
    """All rows of one experiment: by default those of its manifest's tasks whose files verify
    (``read_verified``); with ``only_manifest=False`` every file of the directory, unchecked."""
    import pandas as pd

    if only_manifest:
        return read_verified(results_dir, experiment)[1]
    root = experiment_dir(results_dir, experiment)
    frames = []
    for f in sorted(root.glob("system=*/*.parquet")):
        df = _read_table(f)
        df.insert(0, "system", f.parent.name.split("=", 1)[1])
        df.insert(0, "experiment", experiment)
        frames.append(df)
    if not frames:
        return pd.DataFrame()
    return pd.concat(frames, ignore_index=True)
