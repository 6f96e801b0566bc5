"""Running an experiment end to end: its stages (sets 1-4 of section 3), then its report.

``run(overrides)`` is what ``sins run`` does and what tests call directly; everything is
checked first (``sins_cli.run.plan.plan_run``), so a mistake fails with one line before
any task runs and before the results or reports directory is created.
"""

from __future__ import annotations

import contextlib
import sys
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from pipelines import report as report_stage
from sins_cli.config import ConfigError, Name, compose_config, group_options
from sins_cli.run import plan_cache
from sins_cli.run.costs import CompileWatch
from sins_cli.run.lock import results_lock
from sins_cli.run.plan import (check_room, clutter_warnings, estimate, plan_cached, report_experiments,
                               sweep_runs)
from sins_cli.run.store import MANIFEST, check_writable, experiment_dir, read_metrics

if TYPE_CHECKING:  # pandas and the kernels are imported after the first line is out
    import pandas as pd


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


@dataclass
class RunOutcome:
    """What a run did: its stages' summaries, the report it wrote, or a single experiment's table."""

    summaries: list = field(default_factory=list)
    report: str | None = None
    table: pd.DataFrame | None = None  # the six estimators of a single experiment (no report)
    title: str = ""
    experiment: str = ""  # the experiment's name (a sweep point's own)
    # (experiment, its final estimators table) of every experiment the run wrote that has them (``tables``)
    estimators: list = field(default_factory=list)


def run(overrides: list[str], quiet: bool = False, suffix: str = "", log=_stderr, tables: bool = False) -> RunOutcome:
    """Run the experiment the overrides select (its stages, then its report). The plan comes from the
    plan cache when nothing it depends on changed (``sins_cli.run.plan_cache``). ``tables``: the outcome
    carries the final estimators of every experiment it ran (a single experiment's always)."""
    planned = plan_cached(overrides, suffix)
    cfg, plans = planned.cfg, planned.plans
    staged = len(cfg.experiment.stages) > 0
    single = not staged and (cfg.experiment.name == "single" or plans[0][0] == "single")
    q = quiet or cfg.quiet
    est = estimate(cfg, plans, "table" if single else "report")
    check_writable(cfg.results_dir)
    check_room(cfg, est)
    if not single:
        check_writable(cfg.reports_dir, "reports_dir")
    if not q:
        log(est.line())  # the first line of a run that goes ahead
    # on a cold kernel cache, a line says the kernels compile (and one when they are), D112
    with CompileWatch(est.cost.cold if not q else [], est.cost.compile_s, log):
        if planned.warnings is None:  # a cached plan has them (a sample world of each clutter, D85)
            planned.warnings = clutter_warnings(plans)
        for line in planned.warnings:
            log(line)
        with results_lock(cfg.results_dir, wait=bool(cfg.wait_for_lock)):
            outcome = _run_locked(cfg, plans, planned.stage_cfgs, overrides, suffix, staged, single, q, log)
            if tables and not single:
                outcome.estimators = estimators_of(cfg, [s.experiment for s in outcome.summaries])
            # a plan whose run went through, for the next run: a run refused or stopped in a stage (a broken
            # controller's first world, Ctrl-C) leaves nothing behind that it did not write as results
            plan_cache.save(planned, overrides)
            return outcome


def _run_locked(cfg, plans, stage_cfgs, overrides, suffix, staged, single, q, log) -> RunOutcome:
    from sins_cli.run import stages  # imported after the first line: the kernels take a while

    from sins_cli.run.executors import shared_pool

    outcome = RunOutcome()
    with shared_pool():  # one pool of workers for every stage (and their kernels warmed once)
        for (stage, sov, tasks), scfg in zip(plans, stage_cfgs):  # the tasks planned for these very overrides
            full = [o for o in sov if not o.startswith("experiment=")] + [f"experiment={stage}"]  # as run_stage
            with plan_cache.composed(full, scfg):  # its composition is the config the tasks were planned from
                outcome.summaries.append(stages.run_stage(stage, sov, quiet=q, tasks=tasks))
            if not q:
                log(outcome.summaries[-1].line())
    if single:
        from sins_cli.analysis.estimators import EstimatorSettings, final_table

        outcome.table = final_table(read_metrics(cfg.results_dir, cfg.experiment.name),
                                    settings=EstimatorSettings.of(cfg.estimators))
        outcome.title = f"{cfg.experiment.name}: the six estimators"
        outcome.experiment = cfg.experiment.name
        outcome.estimators = [(outcome.experiment, outcome.table)]
        return outcome
    name = cfg.experiment.name + suffix if staged else cfg.experiment.name
    experiments = [s.experiment for s in outcome.summaries] if staged else [cfg.experiment.name]
    rov, same = _report_composition(overrides, name)
    with plan_cache.composed(rov, cfg) if same else contextlib.nullcontext():  # the run's own config
        outcome.report = report_stage.run(overrides, experiments=experiments, name=name)
    if not q:
        log(f"[report] {outcome.report}")
    return outcome


def _report_composition(overrides: list[str], name: str) -> tuple[list[str], bool]:
    """The overrides the report stage composes its config from (``pipelines.report.run``), and whether
    that is the run's own config: the same overrides but for the experiment group, which is the same."""
    base = name.split("__")[0]
    own = [o for o in overrides if not o.startswith("experiment=")]
    chosen = [o.split("=", 1)[1] for o in overrides if o.startswith("experiment=")]
    group = chosen[-1] if chosen else _default_experiment()
    if base in set(group_options("experiment")):
        return own + [f"experiment={base}"], group == base
    return own, own == overrides


def _default_experiment() -> str | None:
    """The experiment group conf/config.yaml's defaults list chooses (read as text: a plain
    ``- experiment: <name>`` line), or None."""
    import re

    from sins_cli.config.compose import conf_dir

    found = re.findall(r"^\s*-\s*experiment:\s*([A-Za-z0-9_.-]+)\s*$", (conf_dir() / "config.yaml").read_text(),
                       re.MULTILINE)
    return found[0] if len(found) == 1 else None


def multirun(overrides: list[str], quiet: bool = False, log=_stderr, tables: bool = False) -> list[RunOutcome]:
    """A sweep: every point (key=a,b crossed with the other swept keys) is checked, then run
    as its own experiment."""
    return [run(point, quiet, suffix, log, tables) for point, suffix in sweep_runs(overrides)]


# the columns a final estimators table is computed from
ESTIMATOR_INPUTS = ("solved", "steps", "distance", "actual_optimal_ratio", "virtual_collisions", "time_ms")


def estimators_of(cfg, experiments: list[str]) -> list:
    """(experiment, final estimators table) of each experiment whose rows have the estimators' columns: each
    estimator per (sequence, system) from the experiment's own rows, its time its own wall time per world;
    the timing run's each world once (every repeat has its outcome), its time the world's CPU time in its
    fastest repeat, as Tables 2-3 read it (D65, D115)."""
    from sins_cli.analysis.estimators import CPU_COLUMN, TIME_KEYS, EstimatorSettings, fastest_repeat, final_table

    out = []
    for name in dict.fromkeys(experiments):
        rows = read_metrics(cfg.results_dir, name)
        if not len(rows) or not all(c in rows.columns for c in ESTIMATOR_INPUTS):
            continue
        if "repeat" in rows.columns and CPU_COLUMN in rows.columns:
            fast = fastest_repeat(rows)[TIME_KEYS + [CPU_COLUMN]].rename(columns={CPU_COLUMN: "time_ms"})
            rows = rows[rows["repeat"] == rows["repeat"].min()].drop(columns="time_ms").merge(fast, on=TIME_KEYS)
        out.append((name, final_table(rows, settings=EstimatorSettings.of(cfg.estimators))))
    return out


def report(overrides: list[str], experiment: str = "paper") -> str:
    """Regenerate a report from the Parquet results alone (``sins report``): ``paper`` reads
    the results of sets 1-4, any other name that experiment's. Returns the report's path."""
    Name()(experiment, "--experiment")
    groups = set(group_options("experiment"))
    cfg = compose_config(overrides + [f"experiment={experiment}"] if experiment in groups else overrides)
    experiments = report_experiments(cfg, experiment, groups)
    if not any((experiment_dir(cfg.results_dir, e) / MANIFEST).is_file() for e in experiments):
        raise ConfigError(f"results_dir: no results of {', '.join(experiments)} under {str(cfg.results_dir)!r} "
                          f"(run `sins run` first, or set results_dir)")
    check_writable(cfg.reports_dir, "reports_dir")
    with results_lock(cfg.results_dir, wait=bool(cfg.wait_for_lock)):
        return report_stage.run(overrides, experiments=experiments, name=experiment)
