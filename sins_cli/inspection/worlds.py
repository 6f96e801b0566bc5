"""Replay any world of any run from its seed (section 3.1), or load a world file; describe,
draw and save it, and optionally run one system on it.

A world named by its experiment, sequence and index, with that experiment's results under
``results_dir``, is replayed as the run played it (``replay_run``): the task is planned again, its
sequence re-run from world 0 with the task's settings, seeds and case library up to the chosen
world, and that world's row checked against the recorded one. A world file or a seed runs the
system alone on it, with its own noise stream and an empty library (``replay``).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from sins_cli.config import ConfigError, compose_config, group_options, settings_of
from sins_cli.model.seeding import world_seed
from sins_cli.model.simulate import TRACE_COLUMNS, run_sequence, world_of_seed
from sins_cli.model.world import World, WorldFileError, load_world, save_world

IMAGE_SUFFIXES = (".png", ".svg", ".pdf")


def check_image_path(out: Path | None, option: str) -> None:
    """An image the user asked for must be a PNG, SVG or PDF file name, not a directory."""
    if out is None:
        return
    if out.suffix.lower() not in IMAGE_SUFFIXES:
        raise ConfigError(f"{option}: {str(out)!r} must end in .png, .svg or .pdf")
    if out.is_dir():
        raise ConfigError(f"{option}: {str(out)!r} is a directory")


def world_of_run(cfg, experiment: str, sequence: str | None, replication: int, index: int,
                 seed: int | None) -> tuple[int, World]:
    """World ``index`` of a sequence of an experiment in one replication, or the world a seed names."""
    if seed is not None:
        return seed, world_of_seed(dict(cfg.world), seed, float(cfg.world.clutter))
    sequences = dict(cfg.experiment.sequences)
    if not sequences:
        stages = ", ".join(str(s) for s in cfg.experiment.stages) or "set1-set4"
        raise ConfigError(f"--experiment: {experiment} has no world sequences of its own (use one of its stages: "
                          f"{stages})")
    label = sequence or next(iter(sequences))
    if label not in sequences:
        raise ConfigError(f"--sequence: {label!r} is not a sequence of {experiment} ({', '.join(sequences)})")
    total, clutter = 0, None
    for seg in sequences[label]:
        if index < total + int(seg["worlds"]):
            clutter = float(seg["clutter"])
            break
        total += int(seg["worlds"])
    if clutter is None:
        raise ConfigError(f"--index: {index} is beyond the {total} worlds of sequence {label!r}")
    stream = cfg.experiment.world_stream or cfg.experiment.name
    seed = world_seed(int(cfg.seed), stream, label, replication, index)
    return seed, world_of_seed(dict(cfg.world), seed, clutter)


def chosen_world(overrides: list[str], experiment: str, sequence: str | None, replication: int, index: int,
                 seed: int | None, file: Path | None):
    """The world the ``sins world`` options name: (the composed config, its world_seed or None
    for a file, the world). ``overrides`` carry no ``experiment=``."""
    cfg = compose_config(overrides + [f"experiment={experiment}"])
    if file is not None:
        try:
            return cfg, None, load_world(file)
        except WorldFileError as exc:
            raise ConfigError(f"--file: {exc}") from None
    ws, world = world_of_run(cfg, experiment, sequence, replication, index, seed)
    return cfg, ws, world


def alone_note(file, seed, experiment: str) -> str:
    """Why a replay is not a run's: a world file or a seed names no run; else the run has no results here."""
    why = "a world file" if file is not None else "a seed" if seed is not None else \
        f"no recorded run of {experiment} under results_dir"
    return f"{why}: {ALONE}"


def check_experiment(experiment: str) -> None:
    known = group_options("experiment")
    if experiment not in known:
        raise ConfigError(f"--experiment: unknown experiment {experiment!r} (known: {', '.join(known)})")


def check_system(cfg, system: str) -> None:
    """A system to run alone on one world and draw: one of the config's, whose loop is the kernel's (a system
    run from Python, a policy or an installed controller, records no trace to draw)."""
    from sins_cli.model.kinds import kind_of

    if system not in cfg.systems:
        raise ConfigError(f"--system: unknown system {system!r} (known: {', '.join(cfg.systems)})")
    kind = kind_of(str(cfg.systems[system].kind))
    if kind.code is None:
        drawable = [n for n, spec in cfg.systems.items() if kind_of(str(spec.kind)).code is not None]
        raise ConfigError(f"--system: {system} (kind {kind.name}) runs from Python and records no trace to draw; "
                          f"give a system of the control loop ({', '.join(drawable)})")


def describe(ws: int | None, world: World) -> str:
    return (f"world_seed={ws} size={world.width}x{world.height} obstacles={len(world.obs_x)} "
            f"clutter={world.clutter} achieved_clutter={world.achieved_clutter:.3f} "
            f"start=({world.start[0]:.2f}, {world.start[1]:.2f}) goal=({world.goal[0]:.2f}, {world.goal[1]:.2f})")


ALONE = "its own noise stream and an empty case library, not those of a run"
UNCOMPARED = ("time_ms",)  # a row's wall time is the one column a replay cannot repeat


def recorded_task(overrides: list[str], experiment: str, sequence: str | None, system: str, replication: int,
                  said: list | None = None):
    """The task of a recorded run that plays ``system`` (a system's or a grid point's name) on ``sequence`` in
    ``replication``, planned again with the run's own settings: those its manifest records, but for the ones
    ``overrides`` name (``recorded_overrides``; the settings taken from the manifest are said in one line
    appended to ``said``). None when ``results_dir`` holds no results of ``experiment``. A task the run did
    not record, or recorded under other settings (the user's overrides changed it), is a ConfigError."""
    from sins_cli.run.store import load_manifest
    from sins_cli.run.tasks import plan_tasks

    full = overrides + [f"experiment={experiment}"]
    cfg = compose_config(full)
    mine = list(overrides)
    if "selected" in cfg.experiment.systems and system in cfg.systems and \
            not any(o.split("=", 1)[0].lstrip("+~") == "system" for o in overrides):
        mine = [*overrides, f"system={system}"]  # a single run's system= choice
        full = [*mine, f"experiment={experiment}"]
        cfg = compose_config(full)
    manifest = load_manifest(cfg.results_dir, experiment, clean=False)
    if not manifest["tasks"]:
        return None
    recorded = (manifest.get("provenance") or {}).get("config") or {}
    taken: list[str] = []
    for lists in (False, True):  # the plain settings first: most lists follow them (worlds -> the sequences)
        more = recorded_overrides(recorded, settings_of(cfg), mine + taken, lists)
        if not more:
            continue
        try:
            cfg_run = compose_config([*mine, *taken, *more, f"experiment={experiment}"])
        except ConfigError:  # the recorded settings no longer compose (a package gone, say): the user's alone
            break
        taken += more
        full, cfg = [*mine, *taken, f"experiment={experiment}"], cfg_run
    if taken and said is not None:
        said.append(f"the run's settings from its manifest: {' '.join(taken)}")
    tasks = plan_tasks(cfg, full)
    label = sequence or (tasks[0].sequence if tasks else None)
    if label not in {t.sequence for t in tasks}:
        raise ConfigError(f"--sequence: {label!r} is not a sequence of {experiment} "
                          f"({', '.join(sorted({t.sequence for t in tasks}))})")
    found = [t for t in tasks if t.sequence == label and t.replication == replication and system in (t.system, t.point)]
    if not found:
        known = sorted({t.system for t in tasks} | {t.point for t in tasks})
        raise ConfigError(f"--system: {experiment} plays no {system!r} in replication {replication} "
                          f"(known: {', '.join(known)})")
    if len(found) > 1:
        raise ConfigError(f"--system: {system!r} names {len(found)} grid points of {experiment}; give one of "
                          f"{', '.join(t.point for t in found)}")
    task = found[0]
    entry = manifest["tasks"].get(task.task_id)
    if entry is None:
        raise ConfigError(f"--system: {experiment}'s results under {str(cfg.results_dir)!r} hold no task "
                          f"{task.task_id} (run it)")
    if entry.get("config_hash") != task.config_hash:
        changed = settings_changes(recorded, settings_of(cfg))
        raise ConfigError(f"--experiment: task {task.task_id} was recorded under other settings"
                          + (f" ({changed})" if changed else "") + "; leave out the overrides that change them")
    return task


# settings a replay never takes from the run's manifest: where the results are (the user's), and what cannot
# change a row or name a task (how it ran, what it reported)
NOT_TAKEN = ("results_dir", "reports_dir", "overwrite", "quiet", "force", "wait_for_lock", "executor", "estimators",
             "claims", "report", "robustness", "beyond", "experiment.name", "experiment.report", "experiment.stages")


def _flat(d: dict, prefix: str = "") -> dict:
    """A nested settings dict as {dotted key: value}; lists are values."""
    out = {}
    for k, v in (d or {}).items():
        out.update(_flat(v, f"{prefix}{k}.") if isinstance(v, dict) and v else {f"{prefix}{k}": v})
    return out


def override_value(v) -> str:
    """A plain value (from a manifest's JSON) in Hydra's override grammar."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return "'" + v.replace("\\", "\\\\").replace("'", "\\'") + "'"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(override_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ",".join(f"{k}:{override_value(x)}" for k, x in v.items()) + "}"
    return repr(str(v))


def recorded_overrides(recorded: dict, now: dict, overrides: list[str], lists: bool = True) -> list[str]:
    """The overrides that set, where ``now`` (the settings composed from the user's ``overrides``) differs from
    ``recorded`` (a run's manifest), the recorded value: every setting but those the user named (with what is
    under or over them) and ``NOT_TAKEN`` (and, unless ``lists``, those whose value is a list). A setting only one
    side has is left to the task's check."""
    explicit = {o.split("=", 1)[0].lstrip("+~") for o in overrides if "=" in o} - {"experiment"}  # its choice
    a, b = _flat(recorded), _flat(now)
    out = []
    for key in sorted(a.keys() & b.keys()):
        if a[key] == b[key] or any(key == n or key.startswith(n + ".") for n in NOT_TAKEN):
            continue
        if not lists and isinstance(a[key], (list, tuple)):
            continue
        if any(key == e or key.startswith(e + ".") or e.startswith(key + ".") for e in explicit):
            continue
        out.append(f"{key}={override_value(a[key])}")
    return out


def settings_changes(recorded: dict, now: dict, limit: int = 3) -> str:
    """The first few settings in which ``now`` differs from ``recorded``: 'key: recorded 20, here 200'."""
    from sins_cli.run.tasks import _NOT_RESULTS

    def flat(d, prefix=""):
        out = {}
        for k, v in (d or {}).items():
            if not prefix and k in _NOT_RESULTS:
                continue
            out.update(flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
        return out

    a, b = flat(recorded), flat(now)
    keys = [k for k in sorted(set(a) | set(b)) if str(a.get(k)) != str(b.get(k))]
    keys = [k for k in keys if k in a and k in b] or keys  # a setting both know first, then new ones
    return "; ".join(f"{k}: recorded {a.get(k)}, here {b.get(k)}" for k in keys[:limit])


@dataclasses.dataclass
class RunReplay:
    """A recorded world played again: the task, the replayed and the recorded rows, the columns in which they
    differ (``time_ms`` aside), the world's trace, and the cases first in use in it that it created."""

    task: object
    world: World
    row: dict
    recorded: dict | None
    differ: list
    trace: np.ndarray
    created: list  # (case, first step in use) of the cases this world created


def _truncated(segments: list, n: int) -> list:
    """The first ``n`` worlds of a sequence's segments (a world's seed depends on its index alone)."""
    out = []
    for seg in segments:
        take = min(int(seg["worlds"]), n - sum(int(s["worlds"]) for s in out))
        if take <= 0:
            break
        out.append({**seg, "worlds": take})
    return out


def task_world(task, index: int, world_seed_: int) -> World:
    """World ``index`` of a task's sequence: its suite's file, its world file, or the random world of its seed."""
    from sins_cli.model.suites import suite_order
    from sins_cli.model.world import world_from_dict

    inputs, settings = task.inputs, task.settings
    if inputs.get("suite"):
        files = suite_order(len(inputs["suite"]), index + 1, settings["world"].get("suite_order", "name"),
                            settings["seed"], task.stream, task.sequence, task.replication)
        return world_from_dict(inputs["suite"][int(files[index])]["world"])
    if inputs.get("world"):
        return world_from_dict(inputs["world"])
    clutter = next(float(s["clutter"]) for s in _truncated(task.segments, index + 1)[-1:])
    return world_of_seed(settings["world"], world_seed_, clutter)


def same(a, b) -> bool:
    a, b = (v.item() if hasattr(v, "item") else v for v in (a, b))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def replay_run(task, index: int, results_dir) -> RunReplay:
    """Re-run ``task``'s sequence from world 0 to world ``index`` (its settings, seeds, case library carried
    across the worlds, the chosen world traced) and compare that world's row with the recorded one."""
    from sins_cli.run.store import read_metrics
    from sins_cli.run.tasks import run_task

    from sins_cli.model.kinds import kind_of

    if index >= task.n_worlds:
        raise ConfigError(f"--index: {index} is beyond the {task.n_worlds} worlds of sequence {task.sequence!r}")
    if kind_of(task.settings["system"]["kind"]).code is None:  # said before its sequence is run again
        raise ConfigError(f"--system: {task.point} runs from Python and records no trace to replay")
    result = run_task(dataclasses.replace(task, segments=_truncated(task.segments, index + 1), trace_worlds=[index]))
    if index not in result.traces:
        raise ConfigError(f"--system: {task.point} runs from Python and records no trace to replay")
    rows = result.rows
    row = rows.iloc[index].to_dict()
    stored = read_metrics(results_dir, task.experiment)
    mine = stored[(stored["point"] == task.point) & (stored["sequence"] == task.sequence)
                  & (stored["replication"] == task.replication) & (stored["world_index"] == index)]
    recorded = mine.iloc[0].to_dict() if len(mine) else None
    differ = ["the whole row (none recorded)"] if recorded is None else [
        c for c in row if c not in UNCOMPARED and (c not in recorded or not same(row[c], recorded[c]))]
    trace = result.traces[index]
    before = int(rows["n_cases"].iloc[index - 1]) if index > 0 else _initial_cases(task)
    cases = trace[:, TRACE_COLUMNS.index("case")].astype(int)
    created = [(int(c), int(np.argmax(cases == c))) for c in np.unique(cases[cases >= before])] \
        if int(row.get("created", 0)) > 0 else []
    return RunReplay(task, task_world(task, index, int(row["world_seed"])), row, recorded, differ, trace, created)


def _initial_cases(task) -> int:
    lib = task.inputs.get("initial_cases")
    return int(lib["meta"][0]) if isinstance(lib, dict) and "meta" in lib else 0


def run_lines(r: RunReplay) -> list[str]:
    """What a run's replay says: the task, the row, whether it is the recorded one, the cases it created."""
    t, row = r.task, r.row
    verdict = "identical to the recorded row" if not r.differ else \
        f"differs from the recorded row in {', '.join(r.differ)}"
    lines = [f"{t.point} ({t.experiment} {t.sequence} replication {t.replication}, world {int(row['world_index'])} "
             f"of its run, {int(row['n_cases'])} cases after it): "
             f"solved={row['solved']} steps={row['steps']} distance={row['distance']:.1f} "
             f"virtual_collisions={row['virtual_collisions']}, {verdict}"]
    if r.created:
        lines.append(f"created {int(row['created'])} cases in this world; first in use: "
                     + ", ".join(f"case {c} at step {s}" for c, s in r.created))
    return lines


def replay(overrides: list[str], system: str, world: World):
    """Run ``system`` alone on one world with its own noise stream and an empty case library; returns
    (its row, its path)."""
    settings = settings_of(compose_config(overrides + ["experiment=single", f"system={system}"]))
    # the robot moves in the world's own rectangle (a world file brings its size)
    settings["world"]["width"], settings["world"]["height"] = float(world.width), float(world.height)
    rows, _, traces = run_sequence(settings, "replay", "replay", [{"clutter": world.clutter, "worlds": 1}], 0,
                                   system, trace_worlds=[0], world_override=world)
    return rows[0], traces[0]


def show_world(overrides: list[str], experiment: str | None = None, sequence: str | None = None, replication: int = 0,
               index: int = 0, seed: int | None = None, file: Path | None = None, system: str | None = None,
               out: Path | None = None, save: Path | None = None) -> list[str]:
    """``sins world show``: regenerate (or load), describe, replay, save and draw one world; a world of a
    recorded run is replayed as the run played it (``replay_run``). Returns the lines to print."""
    overrides = [o for o in overrides if not o.startswith("experiment=")]
    experiment = experiment or "set1"
    check_experiment(experiment)
    check_image_path(out, "--out")
    task = None
    taken: list[str] = []
    if system is not None and file is None and seed is None:
        task = recorded_task(overrides, experiment, sequence, system, replication, taken)
    if task is not None:
        r = replay_run(task, index, compose_config(overrides + [f"experiment={experiment}"]).results_dir)
        ws, world, path = int(r.row["world_seed"]), r.world, r.trace
        lines = [describe(ws, world), *taken, *run_lines(r)]
    else:
        cfg, ws, world = chosen_world(overrides, experiment, sequence, replication, index, seed, file)
        lines = [describe(ws, world)]
        path = None
    if system is not None and task is None:
        check_system(cfg, system)
        r, path = replay(overrides, system, world)
        lines.append(f"{system}: solved={r['solved']} steps={r['steps']} distance={r['distance']:.1f} "
                     f"virtual_collisions={r['virtual_collisions']} ({alone_note(file, seed, experiment)})")
    if save is not None:
        save_world(world, save)
        lines.append(f"saved {save}")
    if out is not None:
        from sins_cli.report.figures import draw_world  # matplotlib only when drawing

        draw_world(world, out, path=path, title=f"world_seed {ws}")
        lines.append(f"wrote {out}")
    return lines
