"""The ``sins`` command: a Typer CLI whose settings come from Hydra's Compose API.

Every command that takes settings accepts Hydra overrides after its options,
e.g. ``sins run experiment=set2 sins.max_cases=30 seed=7``. A mistake a user
can make prints one line, ``error: <key>: <what is wrong>``, and exits 2.
"""

from __future__ import annotations

import itertools
import json
import sys
import time
from pathlib import Path

import typer

EXTRA = {"allow_extra_args": True, "ignore_unknown_options": True}

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="SINS, the Self-Improving Navigation System (Ram & Santamaria, 1993): run the paper's "
                       "experiments, inspect worlds and case libraries, and regenerate the report. Settings are "
                       "Hydra overrides (key=value) after the command; `sins config show` prints them all.")
config_app = typer.Typer(no_args_is_help=True, help="Inspect the configuration.")
world_app = typer.Typer(no_args_is_help=True, help="Inspect and draw worlds.")
cases_app = typer.Typer(no_args_is_help=True, help="Inspect saved SINS case libraries.")
app.add_typer(config_app, name="config")
app.add_typer(world_app, name="world")
app.add_typer(cases_app, name="cases")


class UserError(Exception):
    """Reported as one line and exit code 2."""


def fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(2)


def _guard(fn):
    """Turn every user-caused error into one line and exit code 2."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        from .cases import CaseFileError
        from .config import ConfigError
        from .executors import ExecutorError
        from .store import StoreError
        from .world import WorldFileError

        try:
            return fn(*args, **kwargs)
        except (ConfigError, WorldFileError, CaseFileError, StoreError, ExecutorError, UserError) as exc:
            fail(str(exc))
        except KeyboardInterrupt:
            typer.echo("interrupted: finished tasks are saved; run the same command again to resume", err=True)
            raise typer.Exit(130)

    return wrapper


def _overrides(ctx: typer.Context) -> list[str]:
    args = list(ctx.args)
    for a in args:
        if a.startswith("-"):
            raise UserError(f"{a}: unknown option (settings are key=value; see --help)")
        if "=" not in a:
            raise UserError(f"{a}: not a key=value override")
    return args


def _print_table(df, title: str | None = None) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title)
    for col in df.columns:
        table.add_column(str(col), justify="right" if df[col].dtype.kind in "fi" else "left")
    for _, row in df.iterrows():
        table.add_row(*[f"{v:.2f}" if isinstance(v, float) else str(v) for v in row])
    Console(width=200).print(table)


# --- run ----------------------------------------------------------------------------------------

def _sweep_points(overrides: list[str]) -> list[list[str]]:
    """Hydra-style multirun: key=a,b crosses the values of every such key."""
    axes = []
    for ov in overrides:
        key, _, value = ov.partition("=")
        if "," in value and not value.startswith("["):
            axes.append([f"{key}={v}" for v in value.split(",")])
        else:
            axes.append([ov])
    return [list(c) for c in itertools.product(*axes)]


def _sweep_name(base: str, swept: list[str]) -> str:
    """A sweep point's experiment name, safe in a path and a hive partition:
    set1 with sins.max_cases=10 -> set1__max_cases-10."""
    import re

    parts = [re.sub(r"[^A-Za-z0-9_.-]", "-", ov.split("=", 1)[0].split(".")[-1] + "-" + ov.split("=", 1)[1])
             for ov in swept]
    return "__".join([base] + parts)


def run_experiment(overrides: list[str], quiet: bool = False) -> list:
    """Run the experiment the overrides select (its stages, then its report)."""
    from pipelines import report as report_stage
    from pipelines.stage import run_stage

    from .config import compose_config
    from .store import check_writable

    cfg = compose_config(overrides)
    check_writable(cfg.results_dir)
    q = quiet or cfg.quiet
    summaries = []
    if len(cfg.experiment.stages) > 0:
        for stage in cfg.experiment.stages:
            summaries.append(run_stage(str(stage), overrides, quiet=q))
            if not q:
                typer.echo(summaries[-1].line(), err=True)
        rep = report_stage.run(overrides, experiments=[str(s) for s in cfg.experiment.stages],
                               name=cfg.experiment.name)
        if not q:
            typer.echo(f"[report] {rep}", err=True)
        return summaries
    group = _experiment_group(overrides)
    summary = run_stage(group, overrides, quiet=q)
    summaries.append(summary)
    if not q:
        typer.echo(summary.line(), err=True)
    if cfg.experiment.name == "single" or group == "single":
        from .estimators import final_table
        from .store import read_metrics

        df = read_metrics(cfg.results_dir, cfg.experiment.name)
        _print_table(final_table(df), title=f"{cfg.experiment.name}: the six estimators")
    else:
        rep = report_stage.run(overrides, experiments=[cfg.experiment.name], name=cfg.experiment.name)
        if not q:
            typer.echo(f"[report] {rep}", err=True)
    return summaries


def _experiment_group(overrides: list[str]) -> str:
    group = "paper"
    for ov in overrides:
        if ov.startswith("experiment="):
            group = ov.split("=", 1)[1]
    return group


@app.command(context_settings=EXTRA)
@_guard
def run(ctx: typer.Context,
        multirun: bool = typer.Option(False, "--multirun", "-m", help="Sweep: key=a,b,c runs each value (crossed "
                                      "with other swept keys) as its own experiment."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="Plain log lines only at the end, no progress bar.")):
    """Run an experiment: `sins run` alone runs the whole paper (sets 1-4 and the report).

    Examples: `sins run experiment=set3`; `sins run experiment=single system=static50 world.clutter=0.5
    worlds=200`; `sins run -m experiment=set1 sins.max_cases=10,20`. Finished tasks are skipped on a rerun
    (`overwrite=true` recomputes); results go to results_dir (default results/).
    """
    t0 = time.perf_counter()
    overrides = _overrides(ctx)
    if multirun:
        points = _sweep_points(overrides)
        for point in points:
            base = _experiment_group(point)
            swept = [ov for ov, orig in zip(point, overrides) if ov != orig]
            name = _sweep_name(base, swept)
            run_experiment(point + [f"experiment.name={name}", f"experiment.world_stream={base}"], quiet)
    else:
        run_experiment(overrides, quiet)
    typer.echo(f"done in {time.perf_counter() - t0:.1f} s", err=True)


# --- config -------------------------------------------------------------------------------------

@config_app.command("show", context_settings=EXTRA)
@_guard
def config_show(ctx: typer.Context):
    """Print the resolved configuration for the given overrides."""
    from omegaconf import OmegaConf

    from .config import compose_config

    cfg = compose_config(_overrides(ctx))
    typer.echo(OmegaConf.to_yaml(cfg, resolve=True))


# --- world --------------------------------------------------------------------------------------

def _world_for(cfg, experiment: str, sequence: str | None, replication: int, index: int, seed: int | None):
    from .seeding import world_seed, world_seed_sequence
    from .simulate import world_settings
    from .world import generate_world

    if seed is None:
        sequences = dict(cfg.experiment.sequences)
        if not sequences:
            raise UserError(f"--experiment: {experiment} has no world sequences of its own (use set1-set4)")
        label = sequence or next(iter(sequences))
        if label not in sequences:
            raise UserError(f"--sequence: {label!r} is not a sequence of {experiment} ({', '.join(sequences)})")
        total = 0
        clutter = None
        for seg in sequences[label]:
            if index < total + int(seg["worlds"]):
                clutter = float(seg["clutter"])
                break
            total += int(seg["worlds"])
        if clutter is None:
            raise UserError(f"--index: {index} is beyond the {total} worlds of sequence {label!r}")
        stream = cfg.experiment.world_stream or cfg.experiment.name
        seed = world_seed(int(cfg.seed), stream, label, replication, index)
    else:
        clutter = float(cfg.world.clutter)
    world = generate_world(world_seed_sequence(seed), world_settings({"world": dict(cfg.world)}, clutter))
    return seed, world


@world_app.command("show", context_settings=EXTRA)
@_guard
def world_show(ctx: typer.Context,
               experiment: str = typer.Option("set1", help="Experiment whose world to replay (set1-set4, single)."),
               sequence: str = typer.Option(None, help="World sequence of that experiment (default: its first)."),
               replication: int = typer.Option(0, min=0, help="Replication."),
               index: int = typer.Option(0, min=0, help="World index in the sequence."),
               seed: int = typer.Option(None, help="A world_seed from a results row (overrides the above)."),
               file: Path = typer.Option(None, help="Draw this world file instead."),
               system: str = typer.Option(None, help="Also run this system on the world and draw its path."),
               out: Path = typer.Option(None, help="Write the drawing here (PNG or SVG)."),
               save: Path = typer.Option(None, help="Save the world as a JSON world file.")):
    """Regenerate any world of any run from its seed (or load a world file), describe it, draw it."""
    from .config import compose_config
    from .world import load_world, save_world

    overrides = [o for o in _overrides(ctx) if not o.startswith("experiment=")]
    cfg = compose_config(overrides + [f"experiment={experiment}"])
    if file is not None:
        world, ws = load_world(file), None
    else:
        ws, world = _world_for(cfg, experiment, sequence, replication, index, seed)
    typer.echo(f"world_seed={ws} size={world.width}x{world.height} obstacles={len(world.obs_x)} "
               f"clutter={world.clutter} achieved_clutter={world.achieved_clutter:.3f} "
               f"start=({world.start[0]:.2f}, {world.start[1]:.2f}) goal=({world.goal[0]:.2f}, {world.goal[1]:.2f})")
    path = None
    if system is not None:
        from .config import compose_config as cc, settings_of
        from .simulate import run_sequence

        if system not in cfg.systems:
            raise UserError(f"--system: unknown system {system!r} (known: {', '.join(cfg.systems)})")
        settings = settings_of(cc(overrides + ["experiment=single", f"system={system}"]))
        rows, _, traces = run_sequence(settings, "replay", "replay", [{"clutter": world.clutter, "worlds": 1}], 0,
                                       system, trace_worlds=[0], world_override=world)
        path = traces[0]
        r = rows[0]
        typer.echo(f"{system}: solved={r['solved']} steps={r['steps']} distance={r['distance']:.1f} "
                   f"virtual_collisions={r['virtual_collisions']} (its own noise stream, not that of the run)")
    if save is not None:
        save_world(world, save)
        typer.echo(f"saved {save}")
    if out is not None:
        from .plots import draw_world

        draw_world(world, out, path=path, title=f"world_seed {ws}")
        typer.echo(f"wrote {out}")


# --- cases --------------------------------------------------------------------------------------

@cases_app.command("show")
@_guard
def cases_show(path: Path = typer.Argument(..., help="A case library (Parquet) saved by a run.")):
    """Summarise a case library: per case its length, uses, match statistics, mean recommendations."""
    import pandas as pd

    from .cases import load_library, summarise

    lib = load_library(path)
    typer.echo(f"{lib.n_cases} cases (max_cases {lib.max_cases}, max_size {lib.max_size})")
    if lib.n_cases:
        _print_table(pd.DataFrame(summarise(lib)))


@cases_app.command("plot")
@_guard
def cases_plot(path: Path = typer.Argument(..., help="A case library (Parquet)."),
               out: Path = typer.Option(..., help="Output image (PNG or SVG).")):
    """Draw each case's input and output vectors over its positions (like the paper's Figure 3)."""
    from .cases import load_library
    from .plots import draw_cases

    draw_cases(load_library(path), out)
    typer.echo(f"wrote {out}")


# --- report, calibrate, bench -------------------------------------------------------------------

@app.command(context_settings=EXTRA)
@_guard
def report(ctx: typer.Context,
           experiment: str = typer.Option("paper", help="paper (sets 1-4) or one experiment's name.")):
    """Regenerate a report from the Parquet results alone (reports/<experiment>/)."""
    from pipelines import report as report_stage

    from .config import compose_config

    overrides = _overrides(ctx)
    cfg = compose_config(overrides + [f"experiment={experiment}"] if experiment in _groups() else overrides)
    exps = [str(s) for s in cfg.experiment.stages] if experiment == "paper" else [experiment]
    typer.echo(report_stage.run(overrides, experiments=exps, name=experiment))


def _groups() -> set[str]:
    from .config import conf_dir

    return {p.stem for p in (conf_dir() / "experiment").glob("*.yaml")}


@app.command(context_settings=EXTRA)
@_guard
def calibrate(ctx: typer.Context, quick: bool = typer.Option(False, help="A small search (a minute)."),
              out: Path = typer.Option(Path("docs/calibration.md"), help="Where to write the calibration table.")):
    """Calibrate the world geometry and the static systems (never SINS); writes docs/calibration.md."""
    from pipelines import calibrate as cal

    best, _ = cal.main(quick=quick, out=str(out), overrides=_overrides(ctx))
    typer.echo(json.dumps(best, indent=1, default=float))


@app.command(context_settings=EXTRA)
@_guard
def bench(ctx: typer.Context, quick: bool = typer.Option(False, help="A short workload (under a minute)."),
          out: Path = typer.Option(Path("bench.json"), help="Where to write bench.json.")):
    """Benchmark the kernels and the pipeline; prints a table and writes bench.json."""
    from .bench import run_bench

    run_bench(quick=quick, out=out, overrides=_overrides(ctx))


def main() -> None:
    try:
        app()
    except SystemExit:
        raise


if __name__ == "__main__":
    main()
