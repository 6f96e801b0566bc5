"""The ``sins`` command: a Typer CLI whose settings come from Hydra's Compose API.

Every command that takes settings accepts Hydra overrides after its options,
e.g. ``sins run experiment=set2 sins.max_cases=30 seed=7``. A mistake a user
can make prints one line, ``error: <key>: <what is wrong>``, and exits 2.
"""

from __future__ import annotations

import itertools
import re
import json
import sys
import time
from pathlib import Path

import typer
from typer.core import TyperGroup

EXTRA = {"allow_extra_args": True, "ignore_unknown_options": True}


def _one_line(message: str) -> str:
    """The message on one printable line: control characters, line and paragraph
    separators, surrogates are escaped."""
    out = []
    for ch in str(message):
        if ch == " " or ch.isprintable():
            out.append(ch)
        else:
            out.append(ch.encode("unicode_escape", "backslashreplace").decode("ascii", "replace")
                       if ord(ch) < 0xD800 or ord(ch) > 0xDFFF else f"\\u{ord(ch):04x}")
    return "".join(out).strip()


def _echo_error(message: str) -> None:
    typer.echo(f"error: {_one_line(message)}", err=True)


INTERRUPTED = "interrupted: finished tasks are saved; run the same command again to resume"


class _OneLineGroup(TyperGroup):
    """The root command: usage errors (an unknown option or command, a bad option
    value) print one line, ``error: <option>: <what is wrong>``, and exit 2."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        from typer._click import exceptions as cx
        from typer.exceptions import Abort

        try:
            rv = super().main(args=args, prog_name=prog_name, complete_var=complete_var, standalone_mode=False,
                              **extra)
        except cx.NoArgsIsHelpError as exc:
            typer.echo(exc.ctx.get_help())
            rv = 2
        except cx.UsageError as exc:
            _echo_error(_usage_message(exc))
            rv = 2
        except Abort:
            typer.echo(INTERRUPTED, err=True)
            rv = 130
        except cx.ClickException as exc:
            _echo_error(exc.format_message())
            rv = exc.exit_code
        except BrokenPipeError:
            rv = _quiet_broken_pipe()
        code = rv if isinstance(rv, int) and not isinstance(rv, bool) else 0
        if standalone_mode:
            sys.exit(code)
        return code


def _quiet_broken_pipe() -> int:
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    return 1


def _usage_message(exc) -> str:
    from typer._click import exceptions as cx

    from sins_cli.config import label

    ctx = getattr(exc, "ctx", None)
    where = f" (see {ctx.command_path} --help)" if ctx is not None else ""
    if isinstance(exc, cx.NoSuchOption):
        return f"{label(exc.option_name)}: no such option{where}"
    if isinstance(exc, cx.BadParameter):
        param = exc.param_hint or (exc.param.opts[0] if exc.param is not None and exc.param.opts else None) \
            or (exc.param.human_readable_name if exc.param is not None else "argument")
        if isinstance(param, (list, tuple)):
            param = param[0]
        detail = exc.message or ("missing" if isinstance(exc, cx.MissingParameter) else "invalid value")
        if isinstance(exc, cx.MissingParameter) and not exc.message:
            detail = f"missing{where}"
        return f"{str(param).strip(chr(39))}: {detail}"
    msg = exc.format_message()
    if msg.startswith("No such command"):
        m = re.match(r"No such command '(.*)'\.?$", msg, re.S)
        return f"{label(m.group(1) if m else msg)}: no such command{where}"
    return f"usage: {msg}{where}"


app = typer.Typer(cls=_OneLineGroup, add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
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
    _echo_error(message)
    raise typer.Exit(2)


def _guard(fn):
    """Turn every user-caused error into one line and exit code 2, and Ctrl-C into one line and 130."""
    import errno
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        from sins_cli.model.library import CaseFileError
        from sins_cli.config import ConfigError
        from sins_cli.run.executors import ExecutorError
        from sins_cli.run.store import StoreError
        from sins_cli.model.world import WorldFileError

        try:
            return fn(*args, **kwargs)
        except (ConfigError, WorldFileError, CaseFileError, StoreError, ExecutorError, UserError) as exc:
            fail(str(exc))
        except KeyboardInterrupt:
            typer.echo(INTERRUPTED, err=True)
            raise typer.Exit(130)
        except OSError as exc:  # a file the user named cannot be read or written
            if exc.errno == errno.EPIPE:
                raise typer.Exit(_quiet_broken_pipe())
            name = exc.filename if exc.filename is not None else "file"
            fail(f"{name}: {exc.strerror or exc}")

    return wrapper


def _overrides(ctx: typer.Context) -> list[str]:
    from sins_cli.config import label

    args = list(ctx.args)
    for a in args:
        if a.startswith("-"):
            raise UserError(f"{label(a)}: unknown option (settings are key=value; see --help)")
        if "=" not in a:
            raise UserError(f"{label(a)}: not a key=value override")
    return args


def _print_table(df, title: str | None = None) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title)
    for col in df.columns:
        table.add_column(str(col), justify="right" if df[col].dtype.kind in "fi" else "left")
    floats = [df[c].dtype.kind == "f" for c in df.columns]
    for row in df.itertuples(index=False):  # itertuples keeps each column's own type
        table.add_row(*[f"{v:.2f}" if f else str(v) for v, f in zip(row, floats)])
    Console(width=200).print(table)


# --- run ----------------------------------------------------------------------------------------

def _sweep_points(overrides: list[str]) -> list[list[str]]:
    """Hydra-style multirun: key=a,b (or choice(a,b), range(1,4)) crosses the values of every such key."""
    from sins_cli.config import ConfigError, parse_override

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


def _sweep_name(base: str, swept: list[str]) -> str:
    """A sweep point's experiment name, safe in a path and a hive partition:
    set1 with sins.max_cases=10 -> set1__max_cases-10."""
    import re

    parts = [re.sub(r"[^A-Za-z0-9_.-]", "-", ov.split("=", 1)[0].split(".")[-1] + "-" + ov.split("=", 1)[1])
             for ov in swept]
    return "__".join([base] + parts)


def _stage_overrides(stage: str, overrides: list[str], suffix: str) -> list[str]:
    """The overrides a stage of a staged experiment (paper) runs with; a sweep point's stages get
    their own names (set1__max_cases-10) and keep their own world streams."""
    out = [o for o in overrides if not o.startswith("experiment=")]
    if suffix:
        out += [f"experiment.name={stage}{suffix}", f"experiment.world_stream={stage}"]
    return out


def plan_run(overrides: list[str], suffix: str = "") -> tuple:
    """Compose and check everything a run needs before anything runs or is written:
    the config, every stage's config and task grid (so a bad grid point, world file or
    case library fails now), and the executor. Returns (cfg, [(stage, overrides, tasks)])."""
    from sins_cli.config import ConfigError, compose_config
    from sins_cli.run.tasks import plan_tasks

    cfg = compose_config(overrides)
    plans = []
    if len(cfg.experiment.stages) > 0:
        for key in ("experiment.name", "experiment.world_stream"):
            if not suffix and any(o.split("=", 1)[0].lstrip("+") == key for o in overrides):
                raise ConfigError(f"{key}: cannot be set for {cfg.experiment.name}, whose stages keep their own")
        for stage in cfg.experiment.stages:
            sov = _stage_overrides(str(stage), overrides, suffix)
            full = sov + [f"experiment={stage}"]
            scfg = compose_config(full)
            if len(scfg.experiment.stages) > 0:
                raise ConfigError(f"experiment.stages: {stage} has stages of its own")
            plans.append((str(stage), sov, plan_tasks(scfg, full)))
    else:
        group = _experiment_group(overrides)
        full = [o for o in overrides if not o.startswith("experiment=")] + [f"experiment={group}"]
        plans.append((group, overrides, plan_tasks(compose_config(full), full)))
    names = [p[2][0].experiment for p in plans if p[2]]
    for n in names:
        if names.count(n) > 1:
            raise ConfigError(f"experiment.name: two stages would both write experiment {n!r}")
    if not any(p[2] for p in plans):
        raise ConfigError("experiment: the grid has no tasks")
    _check_executor(cfg)
    return cfg, plans


def _check_executor(cfg) -> None:
    """executor=dask with an address: the scheduler must answer now (a few seconds at most)."""
    import re
    import socket

    from sins_cli.run.executors import ExecutorError

    exe = cfg.executor
    if exe.name != "dask":
        return
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ExecutorError("executor: dask.distributed is not installed") from None
    if not exe.address:
        return
    m = re.match(r"^(?:(?P<scheme>[a-z]+)://)?(?P<host>\[[^\]]+\]|[^:/]+)(?::(?P<port>\d+))?$", str(exe.address))
    if m is None or (m.group("scheme") or "tcp") not in ("tcp", "tls", "ws", "wss"):
        return
    host = m.group("host").strip("[]")
    port = int(m.group("port") or 8786)
    try:
        socket.create_connection((host, port), timeout=5).close()
    except OSError as exc:
        raise ExecutorError(f"executor.address: cannot reach the dask scheduler at {str(exe.address)!r}: "
                            f"{exc.strerror or exc or type(exc).__name__}") from None


def clutter_warnings(plans) -> list[str]:
    """One line per requested clutter the world generator cannot reach (D18): a sample world
    (the first of its sequence) is generated; when it covers less than 95% of the request the
    run goes on, and every row records ``achieved_clutter`` beside ``clutter``."""
    from sins_cli.model.simulate import world_at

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
                _ws, world = world_at(t.settings, t.stream, t.sequence, 0, 0, key[0])
                if world.achieved_clutter < 0.95 * key[0]:
                    lines.append(f"warning: clutter {key[0]} (sequence {t.sequence!r} of {t.experiment}) is beyond "
                                 f"the world generator's reach with world.allow_overlap={str(w['allow_overlap']).lower()}"
                                 f" and world.max_attempts={w['max_attempts']}: a sample world reaches "
                                 f"{world.achieved_clutter:.3f}; rows record achieved_clutter")
    return lines


def run_experiment(overrides: list[str], quiet: bool = False, suffix: str = "") -> list:
    """Run the experiment the overrides select (its stages, then its report).

    Everything is checked first (``plan_run``): a mistake exits with one line before any
    task runs and before the results or reports directory is created.
    """
    from pipelines import report as report_stage
    from sins_cli.run.stages import run_stage

    from sins_cli.run.store import check_writable

    cfg, plans = plan_run(overrides, suffix)
    staged = len(cfg.experiment.stages) > 0
    single = not staged and (cfg.experiment.name == "single" or plans[0][0] == "single")
    check_writable(cfg.results_dir)
    if not single:
        check_writable(cfg.reports_dir, "reports_dir")
    for line in clutter_warnings(plans):
        typer.echo(line, err=True)
    q = quiet or cfg.quiet
    summaries = []
    for stage, sov, _tasks in plans:
        summaries.append(run_stage(stage, sov, quiet=q))
        if not q:
            typer.echo(summaries[-1].line(), err=True)
    if staged:
        name = cfg.experiment.name + suffix
        rep = report_stage.run(overrides, experiments=[s.experiment for s in summaries], name=name)
        if not q:
            typer.echo(f"[report] {rep}", err=True)
    elif single:
        from sins_cli.analysis.estimators import final_table, use_ratio_over
        from sins_cli.run.store import read_metrics

        use_ratio_over(str(cfg.estimators.ratio_over))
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
        from sins_cli.config import compose_config

        points = _sweep_points(overrides)
        runs = []
        for point in points:  # check every point before running the first
            base = _experiment_group(point)
            swept = [ov for ov, orig in zip(point, overrides) if ov != orig]
            suffix = _sweep_name(base, swept)[len(base):]
            if len(compose_config(point).experiment.stages) > 0:
                runs.append((point, suffix))
            else:
                runs.append((point + [f"experiment.name={base}{suffix}", f"experiment.world_stream={base}"], ""))
            plan_run(*runs[-1])
        for point, suffix in runs:
            run_experiment(point, quiet, suffix)
    else:
        run_experiment(overrides, quiet)
    typer.echo(f"done in {time.perf_counter() - t0:.1f} s", err=True)


# --- config -------------------------------------------------------------------------------------

@config_app.command("show", context_settings=EXTRA)
@_guard
def config_show(ctx: typer.Context):
    """Print the resolved configuration for the given overrides."""
    from omegaconf import OmegaConf

    from sins_cli.config import compose_config

    cfg = compose_config(_overrides(ctx))
    typer.echo(OmegaConf.to_yaml(cfg, resolve=True))


# --- world --------------------------------------------------------------------------------------

def _world_for(cfg, experiment: str, sequence: str | None, replication: int, index: int, seed: int | None):
    from sins_cli.model.seeding import world_seed
    from sins_cli.model.simulate import world_of_seed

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
    world = world_of_seed(dict(cfg.world), seed, clutter)
    return seed, world


@world_app.command("show", context_settings=EXTRA)
@_guard
def world_show(ctx: typer.Context,
               experiment: str = typer.Option("set1", help="Experiment whose world to replay (set1-set4, single)."),
               sequence: str = typer.Option(None, help="World sequence of that experiment (default: its first)."),
               replication: int = typer.Option(0, min=0, help="Replication."),
               index: int = typer.Option(0, min=0, help="World index in the sequence."),
               seed: int = typer.Option(None, min=0, help="A world_seed from a results row (overrides the above)."),
               file: Path = typer.Option(None, help="Draw this world file instead."),
               system: str = typer.Option(None, help="Also run this system on the world and draw its path."),
               out: Path = typer.Option(None, help="Write the drawing here (PNG or SVG)."),
               save: Path = typer.Option(None, help="Save the world as a JSON world file.")):
    """Regenerate any world of any run from its seed (or load a world file), describe it, draw it."""
    from sins_cli.config import compose_config
    from sins_cli.model.world import WorldFileError, load_world, save_world

    overrides = [o for o in _overrides(ctx) if not o.startswith("experiment=")]
    if experiment not in _groups():
        known = sorted(_groups())
        raise UserError(f"--experiment: unknown experiment {experiment!r} (known: {', '.join(known)})")
    _check_image_path(out, "--out")
    cfg = compose_config(overrides + [f"experiment={experiment}"])
    if file is not None:
        try:
            world, ws = load_world(file), None
        except WorldFileError as exc:
            raise UserError(f"--file: {exc}") from None
    else:
        ws, world = _world_for(cfg, experiment, sequence, replication, index, seed)
    typer.echo(f"world_seed={ws} size={world.width}x{world.height} obstacles={len(world.obs_x)} "
               f"clutter={world.clutter} achieved_clutter={world.achieved_clutter:.3f} "
               f"start=({world.start[0]:.2f}, {world.start[1]:.2f}) goal=({world.goal[0]:.2f}, {world.goal[1]:.2f})")
    path = None
    if system is not None:
        from sins_cli.config import compose_config as cc, settings_of
        from sins_cli.model.simulate import run_sequence

        if system not in cfg.systems:
            raise UserError(f"--system: unknown system {system!r} (known: {', '.join(cfg.systems)})")
        settings = settings_of(cc(overrides + ["experiment=single", f"system={system}"]))
        # the robot moves in the world's own rectangle (a world file brings its size)
        settings["world"]["width"], settings["world"]["height"] = float(world.width), float(world.height)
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
        from sins_cli.report.figures import draw_world

        draw_world(world, out, path=path, title=f"world_seed {ws}")
        typer.echo(f"wrote {out}")


def _check_image_path(out: Path | None, option: str) -> None:
    if out is None:
        return
    if out.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise UserError(f"{option}: {str(out)!r} must end in .png, .svg or .pdf")
    if out.is_dir():
        raise UserError(f"{option}: {str(out)!r} is a directory")


# --- cases --------------------------------------------------------------------------------------

@cases_app.command("show")
@_guard
def cases_show(path: Path = typer.Argument(..., help="A case library (Parquet) saved by a run.")):
    """Summarise a case library: per case its length, uses, match statistics, mean recommendations."""
    import pandas as pd

    from sins_cli.model.library import load_library, summarise

    lib = load_library(path)
    typer.echo(f"{lib.n_cases} cases (max_cases {lib.max_cases}, max_size {lib.max_size})")
    if lib.n_cases:
        _print_table(pd.DataFrame(summarise(lib)))


@cases_app.command("plot")
@_guard
def cases_plot(path: Path = typer.Argument(..., help="A case library (Parquet)."),
               out: Path = typer.Option(..., help="Output image (PNG or SVG).")):
    """Draw each case's input and output vectors over its positions (like the paper's Figure 3)."""
    from sins_cli.model.library import load_library
    from sins_cli.report.figures import draw_cases

    _check_image_path(out, "--out")
    draw_cases(load_library(path), out)
    typer.echo(f"wrote {out}")


# --- report, calibrate, bench -------------------------------------------------------------------

@app.command(context_settings=EXTRA)
@_guard
def report(ctx: typer.Context,
           experiment: str = typer.Option("paper", help="paper (sets 1-4) or one experiment's name.")):
    """Regenerate a report from the Parquet results alone (reports/<experiment>/)."""
    from pipelines import report as report_stage

    from sins_cli.config import ConfigError, Name, compose_config
    from sins_cli.run.store import check_writable, experiment_dir

    overrides = _overrides(ctx)
    try:
        Name()(experiment, "--experiment")
    except ConfigError as exc:
        raise UserError(str(exc)) from None
    cfg = compose_config(overrides + [f"experiment={experiment}"] if experiment in _groups() else overrides)
    exps = [str(s) for s in cfg.experiment.stages] if len(cfg.experiment.stages) and experiment in _groups() \
        else [experiment]
    if not any((experiment_dir(cfg.results_dir, e) / "_manifest.json").is_file() for e in exps):
        raise UserError(f"results_dir: no results of {', '.join(exps)} under {str(cfg.results_dir)!r} "
                        f"(run `sins run` first, or set results_dir)")
    check_writable(cfg.reports_dir, "reports_dir")
    typer.echo(report_stage.run(overrides, experiments=exps, name=experiment))


def _groups() -> set[str]:
    from sins_cli.config import conf_dir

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
def beyond(ctx: typer.Context):
    """Beyond the paper: true shortest paths, static-best, transfer, ablations and
    unseen worlds, each a resumable stage; writes reports/beyond/report.md. Same as
    `python -m pipelines.beyond`; `beyond.*` overrides set the stage's own budget."""
    from pipelines import beyond as beyond_stage

    typer.echo(beyond_stage.run(_overrides(ctx)))


@app.command(context_settings=EXTRA)
@_guard
def bench(ctx: typer.Context, quick: bool = typer.Option(False, help="A short workload (under a minute)."),
          out: Path = typer.Option(Path("bench.json"), help="Where to write bench.json.")):
    """Benchmark the kernels and the pipeline; prints a table and writes bench.json."""
    from sins_cli.run.bench import run_bench

    run_bench(quick=quick, out=out, overrides=_overrides(ctx))


def main() -> None:
    try:
        app()
    except SystemExit:
        raise


if __name__ == "__main__":
    main()
