"""The ``sins`` command: a Typer CLI whose settings come from Hydra's Compose API.

Every command that takes settings accepts Hydra overrides after its options,
e.g. ``sins run experiment=set2 sins.max_cases=30 seed=7``. A mistake a user
can make prints one line, ``error: <key>: <what is wrong>``, and exits 2.
Each command is a few lines around a plain function that tests call directly:
``pipelines.run.run``, ``pipelines.report.run``, ``sins_cli.inspection`` ...
"""

from __future__ import annotations

import os

# One BLAS thread per process, unless asked otherwise: the project runs in parallel processes (a run's pool,
# the report's figure workers beside its own process), and BLAS threads on top of them only wait on each other
# (the claims' simulated nulls took twice as long with them, D87). Set before numpy is first imported.
for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
del _var

import contextlib  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path

from enum import Enum

import typer

from sins_cli.cli.errors import (OneLineGroup, guard, overrides_of, planning_status, plugin_warnings,
                                 stdout_for_machines, stop_on_signals)


class Format(str, Enum):
    """How ``sins run`` prints a single experiment's estimators."""

    table = "table"
    csv = "csv"
    json = "json"


EXTRA = {"allow_extra_args": True, "ignore_unknown_options": True}

app = typer.Typer(cls=OneLineGroup, add_completion=True, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="SINS, the Self-Improving Navigation System (Ram & Santamaria, 1993): run the paper's "
                       "experiments, inspect worlds and case libraries, and regenerate the report. Settings are "
                       "Hydra overrides (key=value) after the command; `sins config show` prints them all.")
config_app = typer.Typer(no_args_is_help=True, help="Inspect the configuration.")
world_app = typer.Typer(no_args_is_help=True, help="Inspect and draw worlds.")
cases_app = typer.Typer(no_args_is_help=True, help="Inspect saved SINS case libraries.")
app.add_typer(config_app, name="config")
app.add_typer(world_app, name="world")
app.add_typer(cases_app, name="cases")


def _version(value: bool) -> None:
    if value:
        from importlib.metadata import PackageNotFoundError, version

        try:
            typer.echo(f"sins {version('sins')}")
        except PackageNotFoundError:  # run from a source tree that was never installed
            from sins_cli import __version__

            typer.echo(f"sins {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(version: bool = typer.Option(False, "--version", is_eager=True, callback=_version,
                                       help="Print the version of sins and exit.")) -> None:
    """SINS, the Self-Improving Navigation System (Ram & Santamaria, 1993)."""


def _console():
    """A rich console as wide as the terminal (or $COLUMNS); piped output with no width set keeps its
    rows whole rather than wrapping them at 80 columns (D80)."""
    import os
    import sys

    from rich.console import Console

    if os.environ.get("COLUMNS", "").strip().isdigit() or sys.stdout.isatty():
        return Console()
    return Console(width=200)


def print_table(df, title: str | None = None) -> None:
    """A data frame as a rich table on stdout (floats to two decimals)."""
    from rich.table import Table

    table = Table(title=title)
    for col in df.columns:
        table.add_column(str(col), justify="right" if df[col].dtype.kind in "fi" else "left")
    floats = [df[c].dtype.kind == "f" for c in df.columns]
    for row in df.itertuples(index=False):  # itertuples keeps each column's own type
        table.add_row(*[f"{v:.2f}" if f else str(v) for v, f in zip(row, floats)])
    _console().print(table)


def print_estimators(df, title: str | None = None) -> None:
    """A final estimators table turned on its side, so that it fits 80 columns: one row per estimator,
    one column per (sequence, system), each cell the mean and, with several replications, its 95% CI."""
    from rich.table import Table

    names = [c for c in df.columns if c not in ("sequence", "system", "replications") and not c.endswith("_ci")]
    table = Table(title=title)
    table.add_column("estimator", no_wrap=True)
    for _, row in df.iterrows():
        table.add_column(f"{row['system']}\n{row['sequence']}", justify="right", no_wrap=True)
    table.add_row("replications", *[str(int(r)) for r in df["replications"]])
    for name in names:
        cells = []
        for _, row in df.iterrows():
            ci = row.get(name + "_ci")
            cells.append(f"{row[name]:.2f}" + (f" ± {ci:.2f}" if ci is not None and ci == ci else ""))
        table.add_row(name, *cells)
    _console().print(table)


def print_machine(outcomes, fmt: str) -> None:
    """The final estimators tables of every experiment the run wrote (a single one's, each stage of the
    paper's, a sweep's points) as CSV or JSON records on stdout, for scripts: the table's own columns
    (each estimator and its ``_ci``) after the experiment's name."""
    import pandas as pd

    tables = [table.assign(experiment=name)[["experiment", *table.columns]]
              for o in outcomes for name, table in o.estimators]
    if not tables:
        return
    df = pd.concat(tables, ignore_index=True)
    if fmt == "csv":
        typer.echo(df.to_csv(index=False), nl=False)
    else:
        def plain(v):  # numpy scalars as Python's, NaN (a CI of one replication) as null
            v = v.item() if hasattr(v, "item") else v
            return None if isinstance(v, float) and v != v else v

        typer.echo(json.dumps([{k: plain(v) for k, v in r.items()} for r in df.to_dict("records")], indent=1))


def _log(line: str) -> None:
    typer.echo(line, err=True)


@app.command(context_settings=EXTRA)
@guard
def run(ctx: typer.Context,
        multirun: bool = typer.Option(False, "--multirun", "-m", help="Sweep: key=a,b,c runs each value (crossed "
                                      "with other swept keys) as its own experiment."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="Plain log lines only at the end, no progress bar."),
        fmt: Format = typer.Option(Format.table, "--format",
                                help="The estimators: a single experiment's as a table, or those of every "
                                     "experiment the run wrote as csv / json on stdout for scripts (log lines "
                                     "stay on stderr).")):
    """Run an experiment: `sins run` alone runs the whole paper (sets 1-4 and the report).

    Examples: `sins run experiment=set3`; `sins run experiment=single system=static50 world.clutter=0.5
    worlds=200`; `sins run -m experiment=set1 sins.max_cases=10,20`. Finished tasks are skipped on a rerun
    (`overwrite=true` recomputes); results go to results_dir (default results/).
    """
    t0 = time.perf_counter()
    overrides = overrides_of(ctx)
    quiet_run = quiet or any(o.replace(" ", "").lower() in ("quiet=true", "quiet=1", "quiet=yes") for o in overrides)
    # with --format csv|json, stdout is the estimators alone: user code's printing goes to stderr
    with stdout_for_machines(fmt is not Format.table) as stdout, planning_status(quiet_run) as planned:
        def log(line: str) -> None:
            planned()
            _log(line)

        from pipelines import run as pipeline

        plugin_warnings(log)
        machine = fmt is not Format.table
        outcomes = (pipeline.multirun(overrides, quiet, log, tables=machine) if multirun
                    else [pipeline.run(overrides, quiet, log=log, tables=machine)])
    if fmt is not Format.table:
        with contextlib.redirect_stdout(stdout):
            print_machine(outcomes, fmt.value)
        if not any(o.estimators for o in outcomes):
            _log(f"warning: --format {fmt.value}: this run has no estimators to print (its experiments' rows "
                 f"have none)")
    for outcome in outcomes if fmt is Format.table else ():
        if outcome.table is not None:
            print_estimators(outcome.table, title=outcome.title)
    typer.echo(f"done in {time.perf_counter() - t0:.1f} s", err=True)


@config_app.command("show", context_settings=EXTRA)
@guard
def config_show(ctx: typer.Context):
    """Print the resolved configuration for the given overrides."""
    from omegaconf import OmegaConf

    from sins_cli.config import compose_config

    typer.echo(OmegaConf.to_yaml(compose_config(overrides_of(ctx)), resolve=True))


@world_app.command("show", context_settings=EXTRA)
@guard
def world_show(ctx: typer.Context,
               experiment: str = typer.Option(None, help="Experiment whose world to show (set1-set4, peers_set1, ..., "
                                              "single; default set1)."),
               sequence: str = typer.Option(None, help="World sequence of that experiment (default: its first)."),
               replication: int = typer.Option(0, min=0, help="Replication."),
               index: int = typer.Option(0, min=0, help="World index in the sequence."),
               seed: int = typer.Option(None, min=0, help="A world_seed from a results row (overrides the above)."),
               file: Path = typer.Option(None, help="Draw this world file instead."),
               system: str = typer.Option(None, help="Also run this system (or grid point) on the world and draw its "
                                          "path: as the run did when results_dir holds the experiment's results."),
               out: Path = typer.Option(None, help="Write the drawing here (PNG or SVG)."),
               save: Path = typer.Option(None, help="Save the world as a JSON world file.")):
    """Regenerate any world of any run from its seed (or load a world file), describe it, draw it. With
    --system and the experiment's results under results_dir, the world is replayed as the run played it
    (its settings read from the run's manifest; overrides only for what should change) and its row checked
    against the recorded one. `--experiment X` and `experiment=X` are the same."""
    from sins_cli.inspection.worlds import show_world

    overrides, experiment = experiment_choice(overrides_of(ctx), experiment, "set1")
    for line in show_world(overrides, experiment, sequence, replication, index, seed, file, system, out, save):
        typer.echo(line)


@world_app.command("replay", context_settings=EXTRA)
@guard
def world_replay(ctx: typer.Context,
                 out: Path = typer.Option(..., help="The animation: .gif, .html (offline player) or .mp4 (ffmpeg)."),
                 experiment: str = typer.Option(None, help="Experiment whose world to replay (set1-set4, peers_set1, "
                                                "..., single; default set1)."),
                 sequence: str = typer.Option(None, help="World sequence of that experiment (default: its first)."),
                 replication: int = typer.Option(0, min=0, help="Replication."),
                 index: int = typer.Option(0, min=0, help="World index in the sequence."),
                 seed: int = typer.Option(None, min=0, help="A world_seed from a results row (overrides the above)."),
                 file: Path = typer.Option(None, help="Replay on this world file instead."),
                 system: str = typer.Option("sins", help="The system (or grid point) to run on the world."),
                 frames: int = typer.Option(120, help="Frames, spread evenly over the steps (at least 2).")):
    """Animate one system's run on any world of any run: its path (coloured by SINS's case in use), the
    obstacles it senses, its four schema parameters and, for SINS, the case's match position. With the
    experiment's results under results_dir it is the run: the task's settings (read from the run's manifest),
    seeds and case library, its row checked against the recorded one; a --seed or --file runs alone."""
    from sins_cli.inspection.animate import replay_world

    overrides, experiment = experiment_choice(overrides_of(ctx), experiment, "set1")
    for line in replay_world(overrides, out, experiment, sequence, replication, index, seed, file, system, frames):
        typer.echo(line)


@world_app.command("import")
@guard
def world_import(path: Path = typer.Argument(..., help="A ROS map_server .yaml (with its PGM/PNG image), an "
                                                       "occupancy .npy grid, or a directory of them."),
                 resolution: float = typer.Option(None, help="Cell side [m] of a .npy grid (else its sidecar's)."),
                 start: str = typer.Option(None, help="Start X,Y in the map's frame (else the map's or sidecar's)."),
                 goal: str = typer.Option(None, help="Goal X,Y in the map's frame (else the map's or sidecar's)."),
                 scale: float = typer.Option(1.0, help="Robot units per map metre."),
                 reference_length: float = typer.Option(None, help="A reference path's length in map metres "
                                                        "(else the map's or sidecar's), for the BARN score."),
                 out: Path = typer.Option(None, help="World file to write (a directory for a directory of maps).")):
    """Import occupancy maps as world files: each border cell of the occupied region becomes one
    circle through its corners (obstacles grow by at most 0.21 cells, never shrink)."""
    from sins_cli.model.importers import import_maps

    for target, world in import_maps(path, out, resolution, start, goal, scale, reference_length):
        typer.echo(f"wrote {target} ({len(world.obs_x)} obstacles, {world.width:g} x {world.height:g})")


@app.command(context_settings=EXTRA)
@guard
def systems(ctx: typer.Context):
    """List every system a run accepts (`system=<name>`, `experiment.systems`) and its kind: the paper's, the
    peers, a policy, those installed packages register (entry points `sins.systems`), and the controls a few
    experiments define for themselves (the column `experiments` names them)."""
    from sins_cli.inspection.systems import systems_table

    table, errors = systems_table(overrides_of(ctx))
    print_table(table)
    for line in errors:
        _log(f"warning: {line}")


@cases_app.command("show")
@guard
def cases_show(path: Path = typer.Argument(..., help="A case library (Parquet) saved by a run.")):
    """Summarise a case library: per case its length, uses, match statistics, mean recommendations."""
    from sins_cli.inspection.cases import library_summary

    head, table = library_summary(path)
    typer.echo(head)
    if table is not None:
        print_table(table)


@cases_app.command("plot")
@guard
def cases_plot(path: Path = typer.Argument(..., help="A case library (Parquet)."),
               out: Path = typer.Option(..., help="Output image (PNG or SVG).")):
    """Draw each case's input and output vectors over its positions (like the paper's Figure 3)."""
    from sins_cli.inspection.cases import plot_library

    typer.echo(plot_library(path, out))


class ExplainFormat(str, Enum):
    """How ``sins cases explain`` prints: clusters in words, or one row per case for scripts."""

    text = "text"
    csv = "csv"
    json = "json"


@cases_app.command("explain")
@guard
def cases_explain(path: Path = typer.Argument(..., help="A case library (Parquet)."),
                  out: Path = typer.Option(None, help="Also draw the cases by cluster (PNG or SVG)."),
                  top: int = typer.Option(None, help="The figure draws the TOP most used cases (default 40; "
                                                     "the words cover them all)."),
                  format: ExplainFormat = typer.Option(ExplainFormat.text, "--format", help="text, csv or json.")):
    """Each case in words: the environment it captures and the parameters it recommends, alike cases
    clustered (the words' thresholds are in docs/cases.md)."""
    from sins_cli.inspection.explain import explain

    body, wrote = explain(path, out, format.value, top)
    typer.echo(body)
    if wrote:
        typer.echo(wrote, err=format is not ExplainFormat.text)


@app.command(context_settings=EXTRA)
@guard
def report(ctx: typer.Context,
           experiment: str = typer.Option(None, help="paper (sets 1-4), peers (SINS against its peers) or one "
                                                  "experiment's name; the same as experiment=<name>.")):
    """Regenerate a report from the Parquet results alone (reports/<experiment>/): `sins report` (the
    paper's), `sins report experiment=peers`, with the run's other overrides (results_dir=...)."""
    from pipelines import run as pipeline

    overrides, experiment = experiment_choice(overrides_of(ctx), experiment)
    typer.echo(pipeline.report(overrides, experiment))


def experiment_choice(overrides: list[str], option: str | None, default: str = "paper") -> tuple[list[str], str]:
    """The experiment a command names, by ``experiment=<name>`` (as ``sins run`` takes it) or by its
    ``--experiment`` option: (the other overrides, the name). The two naming different experiments is a mistake."""
    from sins_cli.config import ConfigError

    chosen = [o.split("=", 1)[1] for o in overrides if o.startswith("experiment=")]
    rest = [o for o in overrides if not o.startswith("experiment=")]
    named = chosen[-1] if chosen else None
    if named is not None and option is not None and named != option:
        raise ConfigError(f"--experiment: {option!r} and experiment={named} name different experiments; give one")
    return rest, named or option or default


@app.command(context_settings=EXTRA)
@guard
def calibrate(ctx: typer.Context, quick: bool = typer.Option(False, help="A small search (a minute)."),
              out: Path = typer.Option(Path("docs/calibration.md"), help="Where to write the calibration table.")):
    """Calibrate the world geometry and the static systems (never SINS); writes docs/calibration.md."""
    from pipelines import calibrate as pipeline

    best, _ = pipeline.main(quick=quick, out=str(out), overrides=overrides_of(ctx))
    typer.echo(json.dumps(best, indent=1, default=float))


@app.command(context_settings=EXTRA)
@guard
def beyond(ctx: typer.Context):
    """Beyond the paper: true shortest paths, static-best, transfer, ablations and
    unseen worlds, each a resumable stage; writes reports/beyond/report.md. Same as
    `python -m pipelines.beyond`; `beyond.*` overrides set the stage's own budget."""
    from pipelines import beyond as pipeline

    typer.echo(pipeline.run(overrides_of(ctx)))


@app.command(context_settings=EXTRA)
@guard
def robustness(ctx: typer.Context,
               quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress lines, only the report's path.")):
    """The claims under other root seeds and under each open reading of the paper (conf/robustness/):
    the whole paper again per condition, resumable, reusing what conditions share; writes
    reports/robustness/report.md and the paper report's robustness column. Run a subset with
    `robustness.conditions=[seed-1,explore_range_case]`."""
    from pipelines import robustness as pipeline

    typer.echo(pipeline.run(overrides_of(ctx), quiet=quiet))


@app.command(context_settings=EXTRA)
@guard
def reachability(ctx: typer.Context,
                 quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress lines, only the results' path.")):
    """Is there a reading under which the paper comes back? Searches the open readings in combination (the
    protocol of docs/decisions.md, D149) on calibration worlds of their own, for the SINS rows closest to the
    paper's; runs the winner once on the report's worlds, labelled as fitted, and redraws the paper report."""
    from pipelines import reachability as pipeline
    from pipelines import run as paper

    typer.echo(pipeline.run(overrides_of(ctx), quiet=quiet))
    typer.echo(paper.report([o for o in overrides_of(ctx)], "paper"))


@app.command(context_settings=EXTRA)
@guard
def bench(ctx: typer.Context, quick: bool = typer.Option(False, help="A short workload (under a minute)."),
          out: Path = typer.Option(Path("bench.json"), help="Where to write bench.json.")):
    """Benchmark the kernels and the pipeline; prints a table and writes bench.json."""
    from sins_cli.run.bench import run_bench

    run_bench(quick=quick, out=out, overrides=overrides_of(ctx))


def main() -> None:
    stop_on_signals()
    app()
