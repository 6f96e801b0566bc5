"""Replay any world of any run from its seed (section 3.1), or load a world file; describe,
draw and save it, and optionally run one system on it."""

from __future__ import annotations

from pathlib import Path

from sins_cli.config import ConfigError, compose_config, group_options, settings_of
from sins_cli.model.seeding import world_seed
from sins_cli.model.simulate import run_sequence, world_of_seed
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


def check_experiment(experiment: str) -> None:
    known = group_options("experiment")
    if experiment not in known:
        raise ConfigError(f"--experiment: unknown experiment {experiment!r} (known: {', '.join(known)})")


def check_system(cfg, system: str) -> None:
    if system not in cfg.systems:
        raise ConfigError(f"--system: unknown system {system!r} (known: {', '.join(cfg.systems)})")


def describe(ws: int | None, world: World) -> str:
    return (f"world_seed={ws} size={world.width}x{world.height} obstacles={len(world.obs_x)} "
            f"clutter={world.clutter} achieved_clutter={world.achieved_clutter:.3f} "
            f"start=({world.start[0]:.2f}, {world.start[1]:.2f}) goal=({world.goal[0]:.2f}, {world.goal[1]:.2f})")


def replay(overrides: list[str], system: str, world: World):
    """Run ``system`` on one world with its own noise stream; returns (its row, its path)."""
    settings = settings_of(compose_config(overrides + ["experiment=single", f"system={system}"]))
    # the robot moves in the world's own rectangle (a world file brings its size)
    settings["world"]["width"], settings["world"]["height"] = float(world.width), float(world.height)
    rows, _, traces = run_sequence(settings, "replay", "replay", [{"clutter": world.clutter, "worlds": 1}], 0,
                                   system, trace_worlds=[0], world_override=world)
    return rows[0], traces[0]


def show_world(overrides: list[str], experiment: str = "set1", sequence: str | None = None, replication: int = 0,
               index: int = 0, seed: int | None = None, file: Path | None = None, system: str | None = None,
               out: Path | None = None, save: Path | None = None) -> list[str]:
    """``sins world show``: regenerate (or load), describe, replay, save and draw one world.
    Returns the lines to print."""
    overrides = [o for o in overrides if not o.startswith("experiment=")]
    check_experiment(experiment)
    check_image_path(out, "--out")
    cfg, ws, world = chosen_world(overrides, experiment, sequence, replication, index, seed, file)
    lines = [describe(ws, world)]
    path = None
    if system is not None:
        check_system(cfg, system)
        r, path = replay(overrides, system, world)
        lines.append(f"{system}: solved={r['solved']} steps={r['steps']} distance={r['distance']:.1f} "
                     f"virtual_collisions={r['virtual_collisions']} (its own noise stream, not that of the run)")
    if save is not None:
        save_world(world, save)
        lines.append(f"saved {save}")
    if out is not None:
        from sins_cli.report.figures import draw_world  # matplotlib only when drawing

        draw_world(world, out, path=path, title=f"world_seed {ws}")
        lines.append(f"wrote {out}")
    return lines
