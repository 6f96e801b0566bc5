"""A report is rebuilt only when what it is made of changed (decision D53).

``cached_report(build, results_dir, experiments, name, reports_dir, settings)`` calls
``build(results_dir, experiments, name, reports_dir=reports_dir)`` (the paper's or the peers'
report) unless the record of its last build says that neither its inputs nor its outputs changed
since. The inputs are, by content: every experiment's manifest as read (its journal's entries
included: the tasks, their digests, the provenance the report shows), the metrics file and trace
of every task it lists (their bytes must match the manifest's sha256, as ``store.read_verified``
checks them), the report code (every module of the project loaded when the build ended,
templates and data included, by sha256), the versions of the libraries that draw and compute,
``settings`` (the config the report reads, e.g. ``estimators``), the builder, the report's name
and directory. The outputs are every file of ``reports/<name>/``, recorded by sha256 after the
build: an output edited or deleted since means a rebuild.

The record is ``results_dir/.report-cache/<name>.<dir digest>.json``, written atomically after a
build. A store with a file that does not verify, or a manifest from before digests were recorded, is
never served from the cache: the build reads it, quarantines and says what it must. ``fresh``
(the config's ``overwrite=true``) rebuilds whatever the record says. A hit repeats the build's
warning lines about planned tasks without results, so it says what a build would say.
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys
from pathlib import Path

from sins_cli.model.files import write_text
from sins_cli.report.lines import missing_line, safe_name
from sins_cli.run.store import MANIFEST, StoreError, experiment_dir, load_manifest, load_stamps, unchanged, warn

CACHE_DIR = ".report-cache"
FORMAT = 1  # the record's layout; a new one makes every old record a miss
LIBRARIES = ("matplotlib", "numpy", "pandas", "pyarrow", "scipy", "markdown-it-py")
CODE_SUFFIXES = (".py", ".md", ".csv")


def _sha256_file(path: Path) -> str | None:
    try:
        with open(path, "rb") as f:
            return hashlib.file_digest(f, "sha256").hexdigest()
    except OSError:
        return None


def code_files() -> dict:
    """The report code's version, after a build: relative path -> sha256 of every module of this project
    loaded (``sins_cli``, ``pipelines``: whatever the build imported, and more) and of every template and
    data file of ``sins_cli``."""
    root = Path(__file__).resolve().parents[2]
    paths = {Path(m.__file__) for name, m in list(sys.modules.items())
             if name.split(".")[0] in ("sins_cli", "pipelines") and getattr(m, "__file__", None)}
    package = Path(__file__).resolve().parents[1]
    paths |= {p for p in package.rglob("*") if p.suffix in (".md", ".csv") and "__pycache__" not in p.parts}
    out = {}
    for path in sorted(paths):
        path = path.resolve()
        out[path.relative_to(root).as_posix() if path.is_relative_to(root) else str(path)] = _sha256_file(path)
    return out


def _code_unchanged(recorded: dict) -> bool:
    root = Path(__file__).resolve().parents[2]
    return bool(recorded) and all(_sha256_file(root / rel) == want for rel, want in recorded.items())


def library_versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for name in LIBRARIES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def store_inputs(results_dir, experiments) -> tuple[dict, dict] | None:
    """(experiment -> digest of its manifest and files, experiment -> manifest) when every metrics file and
    trace the manifests list matches its recorded sha256; None otherwise (the build must see it)."""
    digests, manifests = {}, {}
    root = Path(results_dir)
    for e in experiments:
        try:
            manifest = load_manifest(results_dir, e, drop_missing=False)  # with its journal's entries (D54)
        except StoreError:
            return None
        there = (experiment_dir(results_dir, e) / MANIFEST).is_file()
        stamps = load_stamps(results_dir, e)
        h = hashlib.sha256(json.dumps([there, manifest], sort_keys=True, default=str).encode())
        for task_id, entry in sorted(manifest["tasks"].items()):
            records = [(f"metrics/experiment={e}/{entry['file']}", entry)]
            if "trace" in entry:
                records.append((entry["trace"]["file"], entry["trace"]))
            for rel, record in records:
                want = record.get("sha256")
                if want is None or not (unchanged(root / rel, record, stamps, rel) or _sha256_file(root / rel) == want):
                    return None
                h.update(f"{rel}\0{want}\0".encode())
        digests[e] = h.hexdigest()
        manifests[e] = manifest
    return digests, manifests


def output_digests(out: Path) -> dict:
    """relative path -> sha256 of every file under ``out`` (hidden temporaries left out)."""
    found = {}
    for p in sorted(out.rglob("*")):
        if p.is_file() and not (p.name.startswith(".") and p.name.endswith(".tmp")):
            found[p.relative_to(out).as_posix()] = _sha256_file(p)
    return found


def record_path(results_dir, name: str, reports_dir) -> Path:
    where = hashlib.sha256(str(Path(reports_dir).resolve()).encode()).hexdigest()[:12]
    return Path(results_dir) / CACHE_DIR / f"{safe_name(name)}.{where}.json"


def _key(build, inputs: dict, experiments, name: str, reports_dir, settings: dict) -> str:
    builder = f"{build.__module__}:{build.__qualname__}"
    parts = {"format": FORMAT, "builder": builder, "libraries": library_versions(), "settings": settings, "name": str(name),
             "reports_dir": str(Path(reports_dir).resolve()), "experiments": [str(e) for e in experiments],
             "inputs": inputs}
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()


def _read_record(path: Path) -> dict | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("outputs"), dict) else None


def _missing_lines(manifests: dict) -> list:
    """The build's lines about planned tasks without results (a hit: every listed task verifies)."""
    lines = []
    for e, m in manifests.items():
        planned = m.get("planned")
        planned = {str(t) for t in planned} if isinstance(planned, list) else set(m["tasks"])
        line = missing_line(e, {"missing": sorted(planned - set(m["tasks"])), "planned": sorted(planned)})
        if line:
            lines.append(line)
    return lines


def cached_report(build, results_dir, experiments, name, reports_dir="reports", settings: dict | None = None,
                  fresh: bool = False) -> Path:
    """``build(results_dir, experiments, name, reports_dir=reports_dir)``, or the report it wrote last time
    when nothing it is made of changed (see the module's docstring); returns report.md's path."""
    experiments = [str(e) for e in experiments]
    out = Path(reports_dir) / str(name)
    rec_path = record_path(results_dir, str(name), reports_dir)
    found = store_inputs(results_dir, experiments)
    key = None if found is None else _key(build, found[0], experiments, name, reports_dir, settings or {})
    if key is not None and not fresh:
        rec = _read_record(rec_path)
        if (rec is not None and rec.get("key") == key and isinstance(rec.get("code"), dict)
                and _code_unchanged(rec["code"]) and rec["outputs"] and output_digests(out) == rec["outputs"]):
            for line in _missing_lines(found[1]):
                warn(line)
            return out / str(rec.get("report", "report.md"))
    try:
        rec_path.unlink(missing_ok=True)  # a build that fails half-way leaves no record vouching for its outputs
    except OSError:
        pass
    path = Path(build(results_dir, experiments, name, reports_dir=reports_dir))
    if key is not None:
        try:
            rel = path.relative_to(out).as_posix()
        except ValueError:
            return path  # a report written elsewhere is not served from here
        record = {"format": FORMAT, "key": key, "report": rel, "code": code_files(), "outputs": output_digests(out)}
        try:
            write_text(rec_path, json.dumps(record, indent=1, sort_keys=True) + "\n")
        except OSError as exc:  # a read-only results directory: the report stands, uncached
            print(f"warning: {rec_path}: cannot record the report ({exc.strerror or exc}); the next one is "
                  f"rebuilt", file=sys.stderr, flush=True)
    return path

