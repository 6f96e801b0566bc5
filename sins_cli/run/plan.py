"""Planning a run: everything is composed and checked before anything runs or is written.

``plan_run`` composes the experiment's config, every stage's config and task grid (so a
bad grid point, world file or case library fails now, with one line), and checks the
executor. Sweeps (``key=a,b``) expand Hydra-style into one experiment per point.
"""

from __future__ import annotations

import itertools
import os
import re
import shutil
import socket
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from sins_cli.config import ConfigError, compose_config, parse_address, parse_override
from sins_cli.model.kinds import kind_of
from sins_cli.run.executors import ExecutorError
from sins_cli.run.store import StoreError, load_manifest
from sins_cli.run.tasks import Task, plan_tasks

DEFAULT_EXPERIMENT = "paper"
SAMPLE_CLUTTER_SHARE = 0.95  # a sample world below this share of the requested clutter warns (D18)

Plan = tuple[str, list[str], list[Task]]  # (stage, its overrides, its tasks)


def experiment_group(overrides: list[str]) -> str:
    """The experiment config group the overrides select (``paper`` unless ``experiment=...``)."""
    group = DEFAULT_EXPERIMENT
    for ov in overrides:
        if ov.startswith("experiment="):
            group = ov.split("=", 1)[1]
    return group


def sweep_points(overrides: list[str]) -> list[list[str]]:
    """Hydra-style multirun: key=a,b (or choice(a,b), range(1,4)) crosses the values of every such key."""
    axes = []
    for ov in overrides:
        parsed = parse_override(ov)
        if parsed.is_sweep_override():
            if parsed.value_type is not None and parsed.value_type.name == "GLOB_CHOICE_SWEEP":
                raise ConfigError(f"{parsed.key_or_group}: glob() sweeps are not supported; list the values")
            key_text = ov.split("=", 1)[0]
            try:
                values = list(parsed.sweep_string_iterator())
            except Exception as exc:  # e.g. a range() Hydra cannot expand
                raise ConfigError(f"{parsed.key_or_group}: cannot expand the sweep {ov!r} ({exc})") from None
            if not values:
                raise ConfigError(f"{parsed.key_or_group}: the sweep {ov!r} has no values")
            axes.append([f"{key_text}={v}" for v in values])
        else:
            axes.append([ov])
    return [list(c) for c in itertools.product(*axes)]


def sweep_name(base: str, swept: list[str]) -> str:
    """A sweep point's experiment name, safe in a path and a hive partition:
    set1 with sins.max_cases=10 -> set1__max_cases-10."""
    parts = [re.sub(r"[^A-Za-z0-9_.-]", "-", ov.split("=", 1)[0].split(".")[-1] + "-" + ov.split("=", 1)[1])
             for ov in swept]
    return "__".join([base] + parts)


def sweep_runs(overrides: list[str]) -> list[tuple[list[str], str]]:
    """The (overrides, suffix) of every sweep point, each checked by ``plan_run`` before the first runs."""
    runs = []
    named: dict[str, list[str]] = {}  # experiment name -> the swept values that give it
    for point in sweep_points(overrides):
        base = experiment_group(point)
        swept = [ov for ov, orig in zip(point, overrides) if ov != orig]
        name = sweep_name(base, swept)
        if name in named:  # two points would write one experiment: the second would replace the first
            raise ConfigError(f"{_sweep_key(named[name], swept)}: the sweep values {_values(named[name])} and "
                              f"{_values(swept)} give the same experiment name {name!r}; make them differ in "
                              f"more than characters a name cannot hold")
        named[name] = swept
        suffix = name[len(base):]
        if len(compose_config(point).experiment.stages) > 0:
            runs.append((point, suffix))
        else:
            runs.append((point + [f"experiment.name={base}{suffix}", f"experiment.world_stream={base}"], ""))
        plan_run(*runs[-1])
    return runs


def _values(swept: list[str]) -> str:
    return ", ".join(repr(ov.split("=", 1)[1]) for ov in swept) or "(none)"


def _sweep_key(a: list[str], b: list[str]) -> str:
    """The swept key(s) whose values differ between two points (the first, for the message)."""
    keys = [x.split("=", 1)[0].lstrip("+~") for x, y in zip(a, b) if x != y]
    return keys[0] if keys else "experiment.name"


def stage_overrides(stage: str, overrides: list[str], suffix: str) -> list[str]:
    """The overrides a stage of a staged experiment (paper) runs with; a sweep point's stages get
    their own names (set1__max_cases-10) and keep their own world streams."""
    out = [o for o in overrides if not o.startswith("experiment=")]
    if suffix:
        out += [f"experiment.name={stage}{suffix}", f"experiment.world_stream={declared_stream(stage)}"]
    return out


def declared_stream(stage: str) -> str:
    """The world seed stream a stage's own file declares (set1_twin: set1's), else the stage's name."""
    from omegaconf import OmegaConf

    from sins_cli.config.compose import conf_dir

    path = conf_dir() / "experiment" / f"{stage}.yaml"
    if not path.is_file():
        return stage
    stream = OmegaConf.select(OmegaConf.load(path), "experiment.world_stream", default=None)
    return str(stream) if stream else stage


def plan_run(overrides: list[str], suffix: str = ""):
    """Compose and check everything a run needs before anything runs or is written:
    the config, every stage's config and task grid, and the executor.
    Returns (cfg, [(stage, overrides, tasks)])."""
    cfg, plans, _stage_cfgs = plan_configs(overrides, suffix)
    return cfg, plans


def plan_cached(overrides: list[str], suffix: str = ""):
    """``plan_run`` through the plan cache (``plan_cache``): a hit composes nothing, and the checks of
    the moment (file name lengths, the executor) still run. Returns a ``plan_cache.CachedPlan``; the
    caller stores a miss's plan (``plan_cache.save``) once the run goes ahead."""
    from sins_cli.run import plan_cache

    got = plan_cache.load(overrides, suffix)
    if got is not None and got.hit:
        check_path_lengths(got.cfg, got.plans)
        check_executor(got.cfg)
        return got
    cfg, plans, stage_cfgs = plan_configs(overrides, suffix)
    return plan_cache.CachedPlan(cfg, plans, stage_cfgs, key=got.key if got is not None else None)


def plan_configs(overrides: list[str], suffix: str = ""):
    """``plan_run``, and the config each stage was planned from: (cfg, plans, [stage config])."""
    cfg = compose_config(overrides)
    plans: list[Plan] = []
    stage_cfgs = []
    if len(cfg.experiment.stages) > 0:
        for key in ("experiment.name", "experiment.world_stream"):
            if not suffix and any(o.split("=", 1)[0].lstrip("+") == key for o in overrides):
                raise ConfigError(f"{key}: cannot be set for {cfg.experiment.name}, whose stages keep their own")
        for stage in cfg.experiment.stages:
            sov = stage_overrides(str(stage), overrides, suffix)
            full = sov + [f"experiment={stage}"]
            scfg = compose_config(full)
            if len(scfg.experiment.stages) > 0:
                raise ConfigError(f"experiment.stages: {stage} has stages of its own")
            plans.append((str(stage), sov, plan_tasks(scfg, full)))
            stage_cfgs.append(scfg)
    else:
        group = experiment_group(overrides)
        full = [o for o in overrides if not o.startswith("experiment=")] + [f"experiment={group}"]
        stage_cfgs.append(compose_config(full))
        plans.append((group, overrides, plan_tasks(stage_cfgs[-1], full)))
    names = [p[2][0].experiment for p in plans if p[2]]
    for n in names:
        if names.count(n) > 1:
            raise ConfigError(f"experiment.name: two stages would both write experiment {n!r}")
    if not any(p[2] for p in plans):
        raise ConfigError("experiment: the grid has no tasks")
    check_path_lengths(cfg, plans)
    check_executor(cfg)
    return cfg, plans, stage_cfgs


# what the atomic writer's hidden temporary adds to a file's name: '.' before, '.<pid>.tmp' after
TMP_EXTRA = 1 + len(f".{2 ** 22}.tmp")
REPORT_FILE_MARGIN = 64  # a report's own file names (figures/<stem>.svg, tables/<name>.csv) beside its directory


def _name_limits(where: Path) -> tuple[int, int]:
    """(the longest file name, the longest path) of the file system ``where`` is (or would be) on [bytes]."""
    while not where.exists() and where.parent != where:
        where = where.parent
    try:
        return int(os.pathconf(where, "PC_NAME_MAX")), int(os.pathconf(where, "PC_PATH_MAX"))
    except (OSError, ValueError, AttributeError):
        return 255, 4096


def run_paths(cfg, plans: list[Plan]) -> list[tuple[str, str, Path]]:
    """(key, what, path) of every file and directory a run may create: each task's metrics file, trace and
    case library (and their places in the quarantine), each experiment's manifest and journal, the report
    cache's record and the report's directory."""
    from sins_cli.run.store import QUARANTINE, experiment_dir

    results, reports = Path(cfg.results_dir).absolute(), Path(cfg.reports_dir).absolute()
    out = []
    for _stage, _sov, tasks in plans:
        longest: dict = {}  # the replications of a grid point differ in length only by their number
        for t in tasks:
            k = (t.experiment, t.system, t.sequence, t.point)
            if k not in longest or len(t.task_id) > len(longest[k].task_id):
                longest[k] = t
        for t in longest.values():
            key = "experiment.sequences" if len(t.sequence) >= len(t.point) else "system"
            for rel in (f"metrics/experiment={t.experiment}/{t.file}", f"traces/experiment={t.experiment}/{t.file}",
                        f"cases/experiment={t.experiment}/{t.task_id}.parquet"):
                out += [(key, "a task's file", results / rel), (key, "a task's file", results / QUARANTINE / rel)]
        if tasks:
            name = tasks[0].experiment
            out += [("experiment.name", "a manifest", experiment_dir(results, name) / "_manifest.journal"),
                    ("experiment.name", "the report cache", results / ".report-cache" / f"{name}.{'0' * 12}.json"),
                    ("experiment.name", "the report", reports / name / "figures" / ("x" * REPORT_FILE_MARGIN))]
    return out


def check_path_lengths(cfg, plans: list[Plan]) -> None:
    """Every file a run may create must have a name and a path the file system allows, its hidden
    temporary included: checked before anything runs, so a long label or results_dir is one line
    now, not a failure after the first task's files are written."""
    limits = {}
    seen = set()
    for key, what, path in run_paths(cfg, plans):
        if path in seen:
            continue
        seen.add(path)
        top = Path(cfg.reports_dir if what == "the report" else cfg.results_dir).absolute()
        name_max, path_max = limits.setdefault(str(top), _name_limits(top))
        for part in path.parts[1:]:
            n = len(os.fsencode(part)) + (TMP_EXTRA if part == path.name else 0)
            if n > name_max:
                which = {"system": "system", "experiment": "experiment.name"}.get(part.split("=", 1)[0], key) \
                    if part != path.name else key
                raise ConfigError(f"{which}: {what} would be named {part[:48]!r}... ({n} bytes with its "
                                  f"temporary), longer than the {name_max} the file system allows; use a shorter "
                                  f"sequence label, system or experiment name")
        n = len(os.fsencode(str(path))) + TMP_EXTRA
        if n >= path_max:
            which = "reports_dir" if what == "the report" else "results_dir"
            raise ConfigError(f"{which}: {what} would have a path of {n} bytes with its temporary, longer than "
                              f"the {path_max - 1} the file system allows; use a shorter {which}")


def check_executor(cfg) -> None:
    """executor=dask with an address: the scheduler must answer now (a few seconds at most)."""
    exe = cfg.executor
    if exe.name != "dask":
        return
    try:
        import distributed  # noqa: F401  (an optional dependency, imported only to check it is there)
    except ImportError:
        raise ExecutorError("executor: dask.distributed is not installed") from None
    if not exe.address:
        return
    scheme, host, port = parse_address(str(exe.address))
    if scheme not in ("tcp", "tls", "ws", "wss"):  # no socket to try (ucx, inproc)
        return
    timeout = float(exe.timeout)
    try:
        socket.create_connection((host, port), timeout=min(5.0, timeout)).close()
    except OSError as exc:
        raise ExecutorError(f"executor.address: cannot reach the dask scheduler at {str(exe.address)!r}: "
                            f"{exc.strerror or exc or type(exc).__name__}") from None
    check_dask_handshake(str(exe.address), timeout)


HANDSHAKE = """
import sys
from distributed import Client
Client(sys.argv[1], timeout=sys.argv[2] + "s").close()
"""


def check_dask_handshake(address: str, timeout: float) -> None:
    """The listener at ``address`` must complete dask's handshake within ``timeout`` seconds: a
    port that answers but is no dask scheduler (an HTTP server, say) would hang a Client for good.
    The handshake runs in a child process, killed when the time is up."""
    try:
        res = subprocess.run([sys.executable, "-c", HANDSHAKE, address, repr(timeout)], capture_output=True,
                             text=True, timeout=timeout + 5.0)
    except subprocess.TimeoutExpired:
        raise ExecutorError(f"executor.address: {address!r} did not complete dask's handshake within "
                            f"{timeout:g} s (executor.timeout); is it a dask scheduler?") from None
    if res.returncode != 0:
        last = (res.stderr.strip().splitlines() or ["no answer"])[-1]
        raise ExecutorError(f"executor.address: {address!r} did not complete dask's handshake within "
                            f"{timeout:g} s (executor.timeout): {last}")


def clutter_warnings(plans: list[Plan]) -> list[str]:
    """One line per requested clutter the world generator cannot reach (D18): a sample world
    (the first of its sequence) is generated; when it covers less than 95% of the request the
    run goes on, and every row records ``achieved_clutter`` beside ``clutter``."""
    seen = set()
    lines = []
    for _stage, _sov, tasks in plans:
        for t in tasks:
            w = t.settings["world"]
            if w.get("file"):
                continue
            geometry = tuple(sorted((k, str(v)) for k, v in w.items() if k != "clutter"))
            for seg in t.segments:
                key = (float(seg["clutter"]), geometry)
                if key in seen or key[0] <= 0:
                    continue
                seen.add(key)
                from sins_cli.model.simulate import world_at

                _ws, world = world_at(t.settings, t.stream, t.sequence, 0, 0, key[0])
                if world.achieved_clutter < SAMPLE_CLUTTER_SHARE * key[0]:
                    lines.append(f"warning: clutter {key[0]} (sequence {t.sequence!r} of {t.experiment}) is beyond "
                                 f"the world generator's reach with world.allow_overlap={str(w['allow_overlap']).lower()}"
                                 f" and world.max_attempts={w['max_attempts']}: a sample world reaches "
                                 f"{world.achieved_clutter:.3f}; rows record achieved_clutter")
    return lines


def report_experiments(cfg, experiment: str, groups: set[str]) -> list[str]:
    """The experiments a report of ``experiment`` reads: a staged group's stages, else itself."""
    if len(cfg.experiment.stages) and experiment in groups:
        return [str(s) for s in cfg.experiment.stages]
    return [experiment]


# --- a look before the run: its size and time -----------------------------------------------------

ROW_BYTES = 64             # a metrics row in Parquet (about 58 B in a million-row file)
FILE_BYTES = 48 * 1024     # a task's file overhead (schema, metadata, footer), and its case library
TRACE_ROW_BYTES = 48       # one step of a trace
ROOM_SHARE = 0.95          # of the free space a run may fill


@dataclass
class Estimate:
    """What the tasks still to run would write and take (``seconds``: the command's wall time, its
    parts in ``cost``, ``sins_cli.run.costs``)."""

    tasks: int
    worlds: int
    bytes: int
    seconds: float
    cost: object = None

    def line(self) -> str:
        return (f"plan: {self.tasks:,} tasks to run, {self.worlds:,} worlds, about {human_bytes(self.bytes)} of "
                f"results, {about(self.seconds)}{parts_of(self.cost)}")


def about(seconds: float) -> str:
    took = human_seconds(seconds)
    return took if took.startswith("under") else "about " + took


def parts_of(cost) -> str:
    """`` (compiling the kernels 70 s, the worlds 3 s, starting and reporting 20 s)``, or nothing."""
    if cost is None or cost.seconds < 1:
        return ""
    parts = [f"compiling the kernels {human_seconds(cost.compile_s)}"] if cost.compile_s >= 1 else []
    parts.append(f"the worlds {human_seconds(cost.worlds_s)}")
    parts.append(f"starting, workers and reporting {human_seconds(cost.fixed_s)}")
    return " (" + ", ".join(parts) + ")"


def human_bytes(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:,.0f} {unit}" if unit == "B" else f"{n:,.1f} {unit}"
        n /= 1000
    return f"{n:,.1f} TB"


def human_seconds(s: float) -> str:
    if s < 1:
        return "under a second"
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.0f} min"
    if s < 2 * 86400:
        return f"{s / 3600:.1f} h"
    return f"{s / 86400:,.0f} days"


def _done_hashes(results_dir, experiment: str) -> dict:
    """The manifest's task -> config hash, read without writing anything (the stage verifies the
    files later); an unreadable manifest is the stage's one-line error, given now."""
    tasks = load_manifest(results_dir, experiment, drop_missing=True, clean=False)["tasks"]
    return {k: v.get("config_hash") for k, v in tasks.items()}


def todo_tasks(cfg, plans: list[Plan]) -> list[Task]:
    """The planned tasks not already done (the same config hash in their experiment's manifest)."""
    out = []
    for _stage, _sov, planned in plans:
        done = {} if cfg.overwrite else _done_hashes(cfg.results_dir, planned[0].experiment) if planned else {}
        out += [t for t in planned if done.get(t.task_id) != t.config_hash]
    return out


def estimate(cfg, plans: list[Plan], report: str | None = None, cold: list[str] | None = None) -> Estimate:
    """The tasks not already done, their worlds, the bytes they would write (rows, files, case libraries,
    traces) and the command's wall time: compiling the kernels on a cold cache, its fixed costs and the
    worlds on the executor (``costs.run_cost``; ``report``: what follows the stages, "table" or "report")."""
    from sins_cli.run.costs import run_cost

    todo = todo_tasks(cfg, plans)
    worlds = size = 0
    for t in todo:
        worlds += t.n_worlds
        size += FILE_BYTES + ROW_BYTES * t.n_worlds
        if kind_of(t.settings["system"]["kind"]).case_library:
            size += FILE_BYTES
        size += TRACE_ROW_BYTES * (int(t.settings["max_steps"]) + 1) * len(t.trace_worlds)
    rows = sum(t.n_worlds for _s, _o, planned in plans for t in planned)
    cost = run_cost(cfg, todo, report, rows=rows, cold=cold)
    return Estimate(len(todo), worlds, size, cost.seconds, cost)


def check_room(cfg, est: Estimate) -> None:
    """Refuse (one line) a run whose results would not fit the free space of results_dir's disk,
    unless ``force=true``."""
    where = Path(cfg.results_dir).absolute()
    while not where.exists() and where.parent != where:
        where = where.parent
    free = shutil.disk_usage(where).free
    if est.bytes > ROOM_SHARE * free and not cfg.force:
        raise StoreError(f"results_dir: the run would write about {human_bytes(est.bytes)} but {str(where)!r} has "
                         f"{human_bytes(free)} free ({est.tasks:,} tasks, {est.worlds:,} worlds); reduce worlds or "
                         f"replications, or set force=true")
