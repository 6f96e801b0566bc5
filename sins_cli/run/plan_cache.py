"""A plan cache: the tasks a run planned, kept on disk, so a rerun with nothing new skips planning.

Planning the paper composes the config dozens of times (one per grid point of every stage); the
result depends only on what planning reads. ``results_dir/.plan-cache/<key>.json`` holds a plan
under a digest (the key) of all of it: the overrides as given, the current directory (relative
paths), every file under ``conf/``, the source of the modules that plan (``sins_cli.config``,
``sins_cli.model``, ``sins_cli.run``'s planner and tasks), the versions of Python, OmegaConf and
Hydra, and the installed ``sins.systems`` entry points (name, target, package version) with the
settings their controllers register. The input files the plan read (world files, suites, initial
case libraries) are listed in the entry with their size and the sha256 of their bytes, read again and
compared on every hit: a stamp of size, mtime and inode cannot prove a file unchanged (``cp -p``,
``touch -d`` or an archive rewrite one in place and set its times back), so input files are keyed by
content (D103).

A hit rebuilds exactly the tasks a fresh plan gives (their input files' contents are read again,
as the planner reads them) and the configs they were planned from, without composing anything.
The entry is plain JSON (it can never run code), written atomically and only for a plan that
passed every check, so a mistake is never cached. It is two lines: a head (the format, the key and the
sha256 of the second line's bytes) and the body (the input files and the plan); a body that is not the
one its head's digest was taken of (one flipped bit, an edit into other valid JSON) is not trusted.
An entry that cannot be read, parsed or trusted is ignored and the run plans afresh (D85, D103).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

CACHE = ".plan-cache"
FORMAT = 3  # 2: with the plan's warnings; 3: a head with the body's digest, input files by content
KEEP = 32                 # entries kept per results_dir (the oldest go first)
# the source files planning runs (relative to the sins_cli package): an edit of any plans afresh
SOURCES = ("__init__.py", "config/*.py", "model/*.py", "run/plan.py", "run/plan_cache.py", "run/tasks.py",
           "run/timing.py", "kernels/worldgen.py")
STATS = {"hits": 0, "misses": 0}  # this process's lookups (tests and the bench read them)


@dataclass
class CachedPlan:
    """What ``plan_run`` returns, and the config each stage was planned from (``stages.run_planned``)."""

    cfg: object
    plans: list
    stage_cfgs: list
    key: str | None = None
    hit: bool = False
    inputs: list = field(default_factory=list)
    # the plan's warning lines (``plan.clutter_warnings``: a sample world of each clutter), once made
    warnings: list | None = None


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _tree(root: Path, patterns) -> list:
    """[(relative path, sha256 of its bytes)] of the files matching ``patterns`` under ``root``."""
    files = sorted({p for pat in patterns for p in root.glob(pat) if p.is_file() and "__pycache__" not in p.parts})
    return [(p.relative_to(root).as_posix(), _sha(p.read_bytes())) for p in files]


def _versions() -> dict:
    import omegaconf
    from importlib.metadata import PackageNotFoundError, version

    try:
        hydra = version("hydra-core")
    except PackageNotFoundError:
        hydra = None
    return {"python": sys.version, "omegaconf": omegaconf.__version__, "hydra": hydra}


def _plugins() -> dict:
    """The ``sins.systems`` entry points and what their controllers register (loaded once a process anyway)."""
    from importlib.metadata import entry_points

    from sins_cli.model import plugins
    from sins_cli.model.kinds import kinds

    eps = [(ep.name, ep.value, getattr(ep.dist, "name", None), getattr(ep.dist, "version", None))
           for ep in entry_points(group=plugins.ENTRY_POINTS)]
    controllers = [(k.name, k.controller.settings, k.controller.start, k.controller.state_size)
                   for k in kinds().values() if k.controller is not None]
    return {"entry_points": sorted(eps, key=str), "controllers": controllers, "errors": plugins.load_errors()}


def plan_key(overrides: list[str], suffix: str = "") -> str:
    """The digest of everything a plan of these overrides reads, the input files' contents aside."""
    import sins_cli
    from sins_cli.config.compose import conf_dir

    conf = _tree(conf_dir(), ["**/*"])
    material = {"format": FORMAT, "overrides": list(overrides), "suffix": suffix, "cwd": os.getcwd(),
                "conf": conf, "code": _tree(Path(sins_cli.__file__).parent, SOURCES), "versions": _versions(),
                "plugins": _plugins()}
    if "oc.env" in json.dumps(overrides) or any("oc.env" in (conf_dir() / rel).read_text(errors="replace")
                                                 for rel, _ in conf):
        material["env"] = dict(sorted(os.environ.items()))  # an interpolation reads the environment
    return _sha(json.dumps(material, sort_keys=True, default=repr).encode())


def results_dir_of(overrides: list[str]) -> str | None:
    """The results_dir these overrides give, read without composing (None when only composing can
    tell: an interpolation or a quoted value). Wrong only in where the cache lives: a plan is stored
    under the results_dir its config has, and only when the two agree."""
    value = None
    for ov in overrides:
        if isinstance(ov, str) and ov.split("=", 1)[0].lstrip("+") == "results_dir" and "=" in ov:
            value = ov.split("=", 1)[1]
    if value is None:  # the root config's own line, read as text (parsing the YAML costs more than the rest)
        import re

        from sins_cli.config.compose import conf_dir

        found = re.findall(r"^results_dir:[ \t]*([^\s#'\"]+)[ \t]*(?:#.*)?$",
                           (conf_dir() / "config.yaml").read_text(encoding="utf-8"), re.MULTILINE)
        value = found[0] if len(found) == 1 else None
    if not isinstance(value, str) or not value or "${" in value or value != value.strip() or value[0] in "'\"":
        return None
    return value


def entry_path(results_dir: str, key: str) -> Path:
    return Path(results_dir) / CACHE / f"{key[:32]}.json"


# --- the input files a plan read ----------------------------------------------------------------------

def input_paths(datas: list[dict]) -> list[tuple[str, str]]:
    """(kind, path) of every input file the settings ``datas`` name: world files, suites, case libraries."""
    found = set()
    for data in datas:
        world, sins = data.get("world") or {}, data.get("sins") or {}
        if world.get("file"):
            found.add(("file", str(world["file"])))
        if world.get("suite"):
            found.add(("suite", str(world["suite"])))
        if sins.get("initial_cases"):
            found.add(("file", str(sins["initial_cases"])))
    return sorted(found)


def _content(path, limit: int | None = None) -> list:
    """[path, size, sha256 of its bytes]: what an input file holds now. ``limit``: the size it had when the
    plan was stored (a file grown since is changed; it is not read in full to say so). Raises OSError or
    InputFileError (a ValueError) when it is gone or no regular file: the caller plans afresh."""
    from sins_cli.model.files import read_regular

    if limit is not None and (size := os.stat(path).st_size) != limit:
        return [str(path), size, None]
    data = read_regular(path, limit)  # a device or a FIFO is refused, never read
    return [str(path), len(data), _sha(data)]


def input_state(paths: list[tuple[str, str]], sizes: dict | None = None) -> list:
    """What each input file holds now: [path, size, sha256]; a suite's list file and every world file it
    names (a directory's or a glob's files are listed again). ``sizes``: path -> the size stored with the
    plan. Raises OSError, ValueError (or the suite's error) when one is gone: the caller plans afresh."""
    def now(path) -> list:
        if sizes is None:
            return _content(path)
        return _content(path, sizes[str(path)]) if str(path) in sizes else [str(path), None, None]  # a new file

    out = []
    for kind, path in paths:
        if kind == "suite":
            from sins_cli.model.suites import suite_files

            if not any(ch in path for ch in "*?[") and not os.path.isdir(path):
                out.append(now(path))
            out += [now(p) for p in suite_files(path)]
        else:
            out.append(now(path))
    return out


def read_as_planned(datas: list[dict], state: list) -> bool:
    """Whether the input files' contents ``state`` are those the plan's settings ``datas`` hold the digests
    of (``world.file_sha256``, ``world.suite_sha256``, ``sins.initial_cases_sha256``): a file changed
    between planning and storing would otherwise be stored with the plan of its old bytes."""
    from sins_cli.model.suites import suite_digest, suite_files

    digests = {s[0]: s[2] for s in state}
    for data in datas:
        world, sins = data.get("world") or {}, data.get("sins") or {}
        if world.get("file") and world.get("file_sha256") not in (None, digests.get(str(world["file"]))):
            return False
        if sins.get("initial_cases") and sins.get("initial_cases_sha256") not in (
                None, digests.get(str(sins["initial_cases"]))):
            return False
        if world.get("suite") and world.get("suite_sha256") is not None:
            files = suite_files(str(world["suite"]))
            if suite_digest([{"name": p.name, "sha256": digests.get(str(p))} for p in files]) != world["suite_sha256"]:
                return False
    return True


# --- an entry: plain JSON of the configs and the tasks ------------------------------------------------

def _encode(cfg_data: dict, stages: list) -> dict:
    """The plan as plain data; the settings dicts tasks share are stored once (and shared again on a hit)."""
    table: list = []
    index: dict = {}

    def ref(obj):
        if id(obj) not in index:
            index[id(obj)] = len(table)
            table.append(obj)
        return index[id(obj)]

    out = []
    for stage, sov, scfg_data, tasks in stages:
        out.append({"stage": stage, "overrides": list(sov), "cfg": scfg_data,
                    "tasks": [{"experiment": t.experiment, "stream": t.stream, "sequence": t.sequence,
                               "segments": ref(t.segments), "point": t.point, "system": t.system,
                               "replication": t.replication, "settings": ref(t.settings),
                               "config_hash": t.config_hash, "trace_worlds": list(t.trace_worlds),
                               "inputs": bool(t.inputs)} for t in tasks]})
    return {"cfg": cfg_data, "shared": table, "stages": out}


def _config(data: dict, like: tuple | None = None):
    """``data`` as a config (struct, as composed). With ``like`` (a config and its data, of the same keys):
    a copy of it with only the sections that differ made anew, a few times cheaper than making it all."""
    import copy

    from omegaconf import OmegaConf, open_dict

    if like is not None and set(data) == set(like[1]):
        cfg = copy.deepcopy(like[0])
        with open_dict(cfg):
            for k, v in data.items():
                if like[1][k] != v:
                    cfg[k] = v
    else:
        cfg = OmegaConf.create(data)
    OmegaConf.set_struct(cfg, True)
    return cfg


def _decode(body: dict) -> tuple:
    from sins_cli.run.tasks import Task, _inputs

    shared = body["shared"]
    plans, stage_cfgs = [], []
    for st in body["stages"]:
        loaded: dict = {}  # the planner reads each input file once per stage
        tasks = []
        for t in st["tasks"]:
            settings = shared[t["settings"]]
            tasks.append(Task(t["experiment"], t["stream"], t["sequence"], shared[t["segments"]], t["point"],
                              t["system"], t["replication"], settings, t["config_hash"], list(t["trace_worlds"]),
                              _inputs(settings, loaded) if t["inputs"] else {}))
        plans.append((st["stage"], list(st["overrides"]), tasks))
        stage_cfgs.append(st["cfg"])
    cfg = _config(body["cfg"])
    return cfg, plans, [_config(data, like=(cfg, body["cfg"])) for data in stage_cfgs]


def read_entry(path: Path) -> tuple[dict, dict]:
    """An entry's head and body; ValueError unless the body's bytes are those its head's digest was taken of."""
    raw = path.read_bytes()
    first, sep, rest = raw.partition(b"\n")
    head = json.loads(first)
    if not sep or not isinstance(head, dict) or head.get("sha256") != _sha(rest):
        raise ValueError("the body is not the one its head's digest was taken of")
    body = json.loads(rest)
    if not isinstance(body, dict):
        raise ValueError("not an entry")
    return head, body


def load(overrides: list[str], suffix: str = "") -> CachedPlan | None:
    """The cached plan of these overrides, or None (no entry, another key, a changed input file, or an
    entry that cannot be read: never an error)."""
    try:
        results_dir = results_dir_of(overrides)
        if results_dir is None:
            return None
        key = plan_key(overrides, suffix)
    except Exception:  # noqa: BLE001 - a key that cannot be made is a miss; planning says what is wrong
        return None
    try:
        head, body = read_entry(entry_path(results_dir, key))
        if head.get("format") != FORMAT or head.get("key") != key:
            raise ValueError("another key")
        paths = [tuple(p) for p in body["input_paths"]]
        if input_state(paths, {s[0]: s[1] for s in body["inputs"]}) != body["inputs"]:
            raise ValueError("an input file changed")
        cfg, plans, stage_cfgs = _decode(body["plan"])
        warnings = [str(line) for line in body["warnings"]]
    except Exception:  # noqa: BLE001 - missing, corrupt, stale or unreadable: plan afresh
        STATS["misses"] += 1
        return CachedPlan(None, [], [], key=key)
    STATS["hits"] += 1
    return CachedPlan(cfg, plans, stage_cfgs, key=key, hit=True, warnings=warnings)


def save(planned: CachedPlan, overrides: list[str]) -> bool:
    """Store a plan that passed every check under its key, atomically; returns whether it was stored.
    A plan that does not survive JSON exactly, whose results_dir is not the one its overrides give, or
    whose input files no longer hold the bytes it was planned from is not stored."""
    from omegaconf import OmegaConf

    from sins_cli.model.files import atomic_write_bytes

    if planned.hit or planned.key is None or str(planned.cfg.results_dir) != results_dir_of(overrides):
        return False
    try:
        if planned.warnings is None:  # the run's log has them already; a caller that only planned has not
            from sins_cli.run.plan import clutter_warnings

            planned.warnings = clutter_warnings(planned.plans)
        cfg_data = OmegaConf.to_container(planned.cfg, resolve=True)
        stages = [(stage, sov, OmegaConf.to_container(scfg, resolve=True), tasks)
                  for (stage, sov, tasks), scfg in zip(planned.plans, planned.stage_cfgs)]
        body = _encode(cfg_data, stages)
        datas = [cfg_data] + [d for d in body["shared"] if isinstance(d, dict)]
        paths = input_paths(datas)
        state = input_state(paths)
        if not read_as_planned(datas, state):
            return False  # an input file changed while the plan was made
        text = json.dumps({"input_paths": paths, "inputs": state, "plan": body, "warnings": list(planned.warnings)},
                          sort_keys=True, allow_nan=False) + "\n"
        if "${" in text or json.loads(text)["plan"] != body:
            return False  # something JSON would change, or OmegaConf would read as an interpolation
        head = json.dumps({"format": FORMAT, "key": planned.key, "sha256": _sha(text.encode())}, sort_keys=True)
        path = entry_path(str(planned.cfg.results_dir), planned.key)
        atomic_write_bytes(path, lambda tmp: tmp.write_bytes((head + "\n" + text).encode()))
        _prune(path.parent)
    except Exception:  # noqa: BLE001 - a read-only results_dir, an odd value: the run goes on uncached
        return False
    return True


@contextlib.contextmanager
def composed(overrides: list[str], cfg):
    """Within the block, ``compose_config(overrides)`` gives (a copy of) ``cfg``, the config a stage's
    tasks were planned from, so the stage does not compose it again; a composition the process
    already holds is left as it is, and the block leaves none behind."""
    from sins_cli.config import compose

    key = tuple(overrides)
    seeded = key not in compose._CACHE  # noqa: SLF001 - the process's own composition cache
    if seeded:
        compose._CACHE[key] = cfg  # noqa: SLF001
    try:
        yield
    finally:
        if seeded:
            compose._CACHE.pop(key, None)  # noqa: SLF001


def _prune(directory: Path) -> None:
    """Keep the ``KEEP`` newest entries."""
    entries = sorted(directory.glob("*.json"), key=lambda p: p.stat().st_mtime_ns, reverse=True)
    for old in entries[KEEP:]:
        old.unlink(missing_ok=True)
