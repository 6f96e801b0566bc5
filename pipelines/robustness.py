"""Robustness: the paper's claims under other root seeds and under each open reading (``sins robustness``).

Every condition (``sins_cli.run.robustness``) is the whole paper (the stages of ``experiment=paper``)
with one change from the report's own run, the baseline, whose results are the paper report's own
(``sins run``'s; run here when missing). Everything is planned and checked before anything runs; one
plan line says what will run. A task another condition (or the baseline) has already finished with the
same config hash is linked from there, not run again (``sins_cli.run.reuse``, D57). Every stage is
resumable and runs on any executor; the local pool is started once for the whole grid.

Then the claims C1-C12 are tested under every condition with the interval the baseline's rule chose
(D56), the verdict grid goes to ``results/robustness/`` (Parquet) and ``reports/robustness/``, and the
paper report is redrawn with its robustness column.
"""

from __future__ import annotations

import sys
import time

from sins_cli.config import ConfigError, compose_config
from sins_cli.run.lock import results_lock
from sins_cli.run.plan import Estimate, about, check_room, estimate, parts_of, plan_run
from sins_cli.run.store import check_writable


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def plan(overrides: list[str]):
    """(cfg, conditions, {condition: [(stage, experiment, tasks)]}): composed and checked, nothing run."""
    from sins_cli.run import robustness as R

    own = [o for o in overrides if not o.startswith("experiment=")]
    if any(o.startswith("experiment=") and o != "experiment=paper" for o in overrides):
        raise ConfigError("experiment: the robustness grid runs the whole paper (experiment=paper)")
    conditions = R.conditions_of(compose_config(own))
    base = R.base_leaves(own)
    diffs = {c.name: R.check_reading(c, own, base) for c in conditions
             if c.kind not in (R.BASELINE, R.PEERS)}  # mistakes first; a peers condition has its seed's changes
    cfg, plans = plan_run(own)
    peer_plans = plan_run(own + ["experiment=peers"])[1] if any(c.kind == R.PEERS for c in conditions) else []
    derived = {}
    for cond in conditions:
        mine = peer_plans if cond.kind == R.PEERS else plans
        if cond.kind == R.BASELINE or cond.name == R.PEERS:
            derived[cond.name] = [(stage, tasks[0].experiment if tasks else stage, tasks) for stage, _s, tasks in mine]
        else:
            derived[cond.name] = R.derive(cond, mine, diffs[cond.seed_name if cond.kind == R.PEERS else cond.name])
    return cfg, conditions, derived


def plan_line(cfg, conditions, derived, index: dict) -> tuple[str, Estimate]:
    """What the grid will do: conditions, tasks, worlds, how many are done or reused, and the time."""
    from sins_cli.run import robustness as R

    seeds = sum(1 for c in conditions if c.kind == "seed")
    readings = sum(1 for c in conditions if c.kind == "reading")
    peers = sum(1 for c in conditions if c.kind == R.PEERS)
    stage_plans = [("", [], tasks) for c in conditions for _s, _e, tasks in derived[c.name]]
    est = estimate(cfg, stage_plans)  # the tasks not finished in their own experiment
    total = sum(len(t) for _s, _e, t in stage_plans)
    worlds = sum(x.n_worlds for _s, _e, t in stage_plans for x in t)
    seen = set(index)
    run_tasks = run_worlds = 0
    to_run = []
    for _s, _e, tasks in stage_plans:
        for t in tasks:
            if t.config_hash not in seen:
                seen.add(t.config_hash)
                run_tasks += 1
                run_worlds += t.n_worlds
                to_run.append(t)
    # the command's time: compiling on a cold cache, its start and pool, the tasks to run, then the robustness
    # report (every condition's claims) and the paper report (D113)
    from sins_cli.run.costs import run_cost
    from sins_cli.run.workers import workers_of

    workers = workers_of(cfg.executor)
    cost = run_cost(cfg, to_run, "report", rows=worlds, conditions=len(conditions))
    seconds = cost.seconds
    with_peers = f", the peers on {peers} root seed{'s' if peers != 1 else ''}" if peers else ""
    line = (f"[robustness] {len(conditions)} conditions (the baseline, {seeds} other root seed{'s' if seeds != 1 else ''}, "
            f"{readings} reading{'s' if readings != 1 else ''}{with_peers}): "
            f"{total:,} tasks, {worlds:,} worlds; {total - est.tasks:,} already done, {est.tasks - run_tasks:,} "
            f"reused from another condition, {run_tasks:,} to run ({run_worlds:,} worlds on {workers} "
            f"worker{'s' if workers != 1 else ''}); {about(seconds)}{parts_of(cost)}")
    return line, Estimate(est.tasks, est.worlds, est.bytes, seconds, cost)


def run(overrides: list[str], quiet: bool = False, log=_stderr, paper_report: bool = True) -> str:
    """Run (or resume) the robustness grid, then its report (and the paper report's robustness column,
    unless ``paper_report`` is false); returns the report's path."""
    cfg, conditions, derived = plan(overrides)
    q = quiet or bool(cfg.quiet)
    check_writable(cfg.results_dir)
    check_writable(cfg.reports_dir, "reports_dir")
    from sins_cli.run import reuse

    experiments = [e for c in conditions for _s, e, _t in derived[c.name]]
    index = reuse.finished_index(cfg.results_dir, experiments)
    line, est = plan_line(cfg, conditions, derived, index)
    check_room(cfg, est)
    if not q:
        log(line)
    from sins_cli.run.costs import CompileWatch

    with CompileWatch(est.cost.cold if not q else [], est.cost.compile_s, log), \
            results_lock(cfg.results_dir, wait=bool(cfg.wait_for_lock)):
        return _run_locked(cfg, overrides, conditions, derived, index, q, log, paper_report)


def _stage_cfg(cfg, experiment: str, tasks: list):
    """The stage's config for ``run_planned``: the run's settings with the stage's experiment and, for its
    provenance, the condition's resolved settings (those of its first task)."""
    from omegaconf import OmegaConf

    c = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
    OmegaConf.update(c, "experiment.name", experiment, merge=False)
    if tasks:
        OmegaConf.update(c, "seed", int(tasks[0].settings["seed"]), merge=False)
    return c


def _run_locked(cfg, overrides, conditions, derived, index, quiet, log, paper_report: bool = True) -> str:
    from sins_cli.run import robustness as R
    from sins_cli.run.executors import shared_pool
    from sins_cli.run.grid_progress import GridProgress

    t0 = time.perf_counter()
    own = [o for o in overrides if not o.startswith("experiment=")]
    peers_cfg = compose_config(own + ["experiment=peers"]) if any(c.kind == R.PEERS for c in conditions) else None
    progress = GridProgress(len(conditions), quiet)
    with shared_pool():
        try:
            for cond in conditions:
                _run_condition(cfg, cond, derived[cond.name], index, peers_cfg if cond.kind == R.PEERS else cfg,
                               quiet, log, progress)
        finally:
            progress.close()
    from pipelines import report as report_stage
    from sins_cli.report.robustness import build_robustness

    if not quiet:
        log(f"[robustness] testing the claims under {len(conditions)} condition{'s' if len(conditions) != 1 else ''}, "
            f"then the robustness report and the paper report")
    path = build_robustness(cfg, overrides, conditions, derived)
    if not quiet:
        log(f"[robustness] {path} ({time.perf_counter() - t0:.1f} s)")
    if not paper_report:
        return str(path)
    # the paper report's verdict summary gains the robustness column
    stages = [e for _s, e, _t in derived[conditions[0].name]]
    paper = report_stage.run([o for o in overrides if not o.startswith("robustness.")], experiments=stages,
                             name="paper")
    if not quiet:
        log(f"[report] {paper}")
    return str(path)


def _run_condition(cfg, cond, stages: list, index: dict, base_cfg, quiet: bool, log, progress) -> None:
    """One condition's stages (a stage's provenance is its experiment's config, ``base_cfg``): a line says
    what it does and how much of it is left before it runs, one what it did."""
    from sins_cli.run import reuse
    from sins_cli.run.grid_progress import describe
    from sins_cli.run.stages import run_planned

    tc = time.perf_counter()
    total = sum(len(t) for _s, _e, t in stages)
    left = sum(1 for _s, _e, t in stages for x in t if x.config_hash not in index)
    if not quiet:
        log(f"[robustness] {cond.name} ({describe(cond)}): {total:,} tasks, {left:,} to run")
    progress.start(cond, total)
    ran = reused = worlds = 0
    for _stage, experiment, tasks in stages:
        reused += reuse.adopt_shared(cfg.results_dir, tasks, index)
        summary = run_planned(_stage_cfg(base_cfg, experiment, tasks), tasks, True,
                              on_task=lambda _t: progress.advance(1))
        progress.advance(summary.skipped)  # done before, or reused: counted at once
        ran += summary.ran
        worlds += summary.worlds
        reuse.add_to_index(index, cfg.results_dir, experiment)
    progress.end()
    if not quiet:
        log(f"[robustness] {cond.name}: {total:,} tasks ({ran:,} run, {reused:,} reused), {worlds:,} worlds run, "
            f"{time.perf_counter() - tc:.1f} s")


def check(overrides: list[str]) -> None:
    """Compose and check the grid without running it (for tests and ``--plan``)."""
    compose_config([o for o in overrides if not o.startswith("experiment=")])
    plan(overrides)
