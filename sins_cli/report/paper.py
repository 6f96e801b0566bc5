"""The paper report: Ram & Santamaria (1993), Tables 2-3, Figures 2 and 5-10 and the claims of section 3,
regenerated from the results alone.

``build_report(results_dir, experiments, name)`` reads only the Parquet results and their
manifests (``sins_cli.run.store``) plus the paper's Tables 2-3
(``sins_cli/data/paper_tables.csv``) and writes ``reports/<name>/``:

- ``report.md`` and ``report.html`` (self-contained: figures embedded as PNG);
- ``figures/<fig>.png`` (and ``.svg`` when ``report.formats`` lists it);
- ``tables/*.csv``: Tables 2-3, every experiment's final estimators, the claims and their
  controls, the tasks and their config hashes.

Everything is byte-stable for the same results: no current time (the date shown is the
newest manifest's), sorted iteration, a seeded bootstrap (``sins_cli.analysis.bootstrap``)
and ``figures.save_figure``. An experiment named ``set1__<swept key>-<value>`` (a sweep
point) is reported as set 1, and so on; other experiments get their final-estimator table
and cumulative curves. The parts: ``results`` (loading), ``tables``, ``curves`` and
``sample_runs`` (figures), ``claims_section``; the prose is in ``templates/``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from sins_cli.analysis import formatting
from sins_cli.analysis.estimators import DEFAULT_SETTINGS, EstimatorSettings
from sins_cli.analysis.evidence import library_growth  # noqa: F401  (public: the library's life in set 2)
from sins_cli.analysis.worlds import NotRun, sequence_of, sins_grid
from sins_cli.model.simulate import PARAM_NAMES
from sins_cli.report import cases_section
from sins_cli.report.calibration_residuals import residuals_section
from sins_cli.report.claims_section import claims_section, tolerances_section
from sins_cli.report.curves import fig6, fig9, fig10, fig_cumulative, fig_library_growth, fig_set2
from sins_cli.report.document import Document, prose
from sins_cli.report.figures import FigureDir
from sins_cli.report.results import (Results, load_results, open_report, paper_tables, role_of, safe_name,  # noqa: F401
                                     write_csv)
from sins_cli.report.parallel import Pending
from sins_cli.report.robustness import read_store
from sins_cli.report.verdict_summary import verdict_summary_section
from sins_cli.report.sample_runs import sample_figure_jobs
from sins_cli.report.tables import (final_estimators, final_table_section, paper_table, paper_table_section,
                                    provenance_section, write_task_tables)
from sins_cli.run import phases
from sins_cli.run.phases import phase

CALIBRATION_DOC = "../../docs/calibration.md"
DECISIONS_DOC = "../../docs/decisions.md"
FIGURE_GROUPS = {"set1": "Experiment set 1 (Figures 2, 5, 6)", "set2": "Experiment set 2 (Figures 7, 8)",
                 "set3": "Experiment set 3 (Figure 9)", "set4": "Experiment set 4 (Figure 10)"}


def build_report(results_dir, experiments, name, reports_dir="reports", interval: str = "auto", *,
                 settings: EstimatorSettings = DEFAULT_SETTINGS, formats=("png",)) -> Path:
    """Write reports/<name>/ (report.md, report.html, figures/, tables/) from the results, its estimators read
    with ``settings`` (the config's ``estimators``), its figures in ``formats`` (``report.formats``); returns
    report.md. Its sections' seconds are phases ``report.*`` (``run.phases``)."""
    with phase("report.other"):
        return _build_report(results_dir, experiments, name, reports_dir, interval, settings, formats)


def _build_report(results_dir, experiments, name, reports_dir, interval, settings, formats) -> Path:
    with phase("report.load"):
        res, out, figures, tables = open_report(results_dir, experiments, reports_dir, name, formats)
    doc = Document(f"SINS re-implementation: report {name}")
    # the figures are drawn by two workers meanwhile (D53)
    with phase("report.figure_jobs"):
        jobs, weights = figure_jobs(res, figures, settings=settings)
    with Pending([_timed_figure(job) for job in jobs], weights) as drawn:
        doc.p(prose("paper_intro"))
        top = doc.reserve()  # the verdicts first, written once the claims are known
        with phase("report.claims"):  # its forest plot drawn by a figure worker, once the claims are known
            claims = claims_section(doc, res, tables, figures, interval,
                                    later=lambda fn, *args: drawn.submit(_timed_call, fn, *args))
        with phase("report.attribution"):
            causes, attributed = attribution_part(doc, res, tables, figures, claims, settings)
        with phase("report.reachability"):
            from sins_cli.report.reachability import reachability_section

            reachability_section(doc, res.results_dir, tables)
        with phase("report.tables"):
            tables_section(doc, res, tables, settings=settings)
        with phase("report.final_estimators"):
            finals = {e: final_estimators(res.frames[e], settings=settings) for e in res.present()}
        with phase("report.figures_wait"):  # the rest of the figures' drawing, after the sections above
            done = [_collected(r) for r in drawn.results()]
            after = {"library_growth": lambda: cases_section.cases_section(doc, cases_section.libraries(res), tables)}
            figures_section(doc, done[:len(jobs)], figures, after=after)
    grid = read_store(res.results_dir)
    doc.fill(top, lambda d: verdict_summary_section(d, claims, None if grid is None else grid["summary"],
                                                    res.by_role(), causes, attributed))
    doc.h(2, "Final estimators of every experiment")
    for e in [e for e in res.experiments if role_of(e) != "set1_twin"]:  # the twin is a control, not shown
        if e in finals:
            write_csv(finals[e], tables / f"final_{safe_name(e)}.csv")
            final_table_section(doc, e, finals[e])
        else:
            doc.h(3, f"{e}: final estimators")
            doc.p("Not run: no results for this experiment.")
    doc.h(2, "Method")
    ratio = "all worlds, like the distance" if settings.ratio_over == "all" else "the solved worlds only"
    doc.p(prose("paper_method", ratio_over=ratio))
    tolerances_section(doc)
    calibration_section(doc, res, tables, figures)
    doc.h(2, "Provenance")  # at the end: the verdicts first (the summary above)
    with phase("report.provenance"):
        provenance_section(doc, res)
        write_task_tables(res, tables)
    return doc.write(out)


def attribution_part(doc: Document, res: Results, tables: Path, figures: FigureDir, claims: list | None = None,
                     settings: EstimatorSettings = DEFAULT_SETTINGS) -> tuple[dict | None, bool]:
    """The section "Why our numbers differ from the paper's" (``sins_cli.report.attribution``) when the project
    has it: (claim -> the cause it names, or None; whether the section was written)."""
    from importlib import import_module, util

    if util.find_spec("sins_cli.report.attribution") is None:  # not built yet: the report without it
        return None, False
    attribution = import_module("sins_cli.report.attribution")
    write = getattr(attribution, "attribution_section", None)
    if write is None:
        return None, False
    causes = write(doc, res, tables, figures, claims, settings=settings)
    return (causes if isinstance(causes, dict) else None), True


def tables_section(doc: Document, res: Results, tables: Path, *,
                   settings: EstimatorSettings = DEFAULT_SETTINGS) -> None:
    """Tables 2 (15% clutter) and 3 (50% clutter) of set 1, ours beside the paper's."""
    roles = res.by_role()
    if "set1" not in roles:
        return
    doc.h(2, "Experiment set 1: Tables 2 and 3")
    for clutter, no in ((0.15, 2), (0.5, 3)):
        try:
            t = paper_table(roles["set1"], clutter, no, settings=settings, timing=roles.get("timing"))
        except NotRun as exc:
            doc.p(f"Table {no}: {exc}.")
            continue
        paper_table_section(doc, t, no, clutter)
        write_csv(t, tables / f"table{no}.csv")


def figure_jobs(res: Results, figures: FigureDir, *, settings: EstimatorSettings = DEFAULT_SETTINGS) -> tuple[list, list]:
    """The figures of the results as jobs for ``parallel.Pending``, in the report's order, and their weights
    (the set-2 figures are the heaviest). A job returns (group, Figure), or (None, the line that says why
    Figure 10 is missing). Whatever reads the store (the sample runs' traces) is read here; each job carries
    the estimator ``settings`` it draws with, so a worker needs no state of this process."""
    roles = res.by_role()
    jobs, weights = [], []

    def job(weight, group, draw, *args, **kwargs):
        jobs.append(lambda: (group, draw(*args, **kwargs)))
        weights.append(weight)

    if "set1" in roles:
        df = roles["set1"]
        for clutter, stem in ((0.5, "fig6_c50"), (0.15, "fig6_c15")):
            if np.isclose(df["clutter"], clutter).any():
                job(2, "set1", fig6, df, sequence_of(df, clutter), figures, stem, settings=settings)
        for draw in sample_figure_jobs(res, figures):
            job(1, "set1", draw)
    if "set2" in roles and sins_grid(roles["set2"]):
        df = roles["set2"]
        for clutter, stem, no in ((0.15, "fig7_set2_c15", 7), (0.5, "fig8_set2_c50", 8)):
            if np.isclose(df["clutter"], clutter).any():
                job(3, "set2", fig_set2, df, sequence_of(df, clutter), figures, stem, no, settings=settings)
        job(1, "set2", fig_library_growth, df, figures, "library_growth")
        for draw in cases_section.figure_jobs(cases_section.libraries(res), figures):  # beside it: the cases in words
            job(1, "set2", draw)
    if "set3" in roles and sins_grid(roles["set3"]) and np.isclose(roles["set3"]["clutter"], 0.5).any():
        job(1, "set3", fig9, roles["set3"], figures, "fig9_set3", settings=settings)
    if "set4" in roles:
        jobs.append(lambda: _fig10_or_why(roles["set4"], figures, settings))
        weights.append(1)
    role_exps = {res.experiment_of(r) for r in roles}
    for e in res.present():
        if e not in role_exps:
            df = res.frames[e]
            for seq in sorted(df["sequence"].unique()):
                job(1, e, fig_cumulative, df, e, seq, figures, f"cumulative_{safe_name(e)}_{safe_name(seq)}",
                    settings=settings)
    return jobs, weights


def _timed_figure(job):
    """A figure job that returns its phases beside its result (it may run in a forked worker): the
    figure's drawing as ``report.figure <stem>``, its files as ``report.png`` and ``report.svg``."""
    def timed():
        with phases.collecting() as sums:
            with phase("report.figure"):
                value = job()
        got = sums.as_dict()
        if value[0] is not None and "report.figure" in got:
            got[f"report.figure {value[1].stem}"] = got.pop("report.figure")
        return value, got
    return timed


def _timed_call(fn, *args):
    """``fn(*args)`` (a figure drawn in a worker after the first jobs) and its phases, as ``_timed_figure``'s."""
    with phases.collecting() as sums:
        with phase("report.figure"):
            value = fn(*args)
    got = sums.as_dict()
    if "report.figure" in got:
        got[f"report.figure {value.stem}"] = got.pop("report.figure")
    return value, got


def _collected(timed_value):
    """A timed figure job's result, its phases added to this process's."""
    value, sums = timed_value
    phases.current().merge(sums)
    return value


def _fig10_or_why(df, figures: FigureDir, settings: EstimatorSettings):
    try:
        return "set4", fig10(df, figures, "fig10_set4", settings=settings)
    except NotRun as exc:
        return None, f"Figure 10: {exc}."


def figures_section(doc: Document, drawn: list, figures: FigureDir, after: dict | None = None) -> None:
    """Figures 2 and 5-10 (and cumulative curves of any experiment the paper has no figure for); ``after``: a
    figure's stem -> what to write after its group's last figure."""
    for group, why in drawn:
        if group is None:
            doc.p(why)
    figs = [(g, f) for g, f in drawn if g is not None]
    doc.h(2, "Figures")
    shown = None
    pending = []
    for group, f in figs:
        if group != shown:
            for write in pending:
                write()
            pending = []
            doc.h(3, FIGURE_GROUPS.get(group, group))
            shown = group
        doc.figure(f"figures/{f.stem}.png", f.caption, svg=figures.svg_link(f.stem))
        pending += [(after or {})[f.stem]] if f.stem in (after or {}) else []
    for write in pending:
        write()
    if not figs:
        doc.p("No results to plot.")


def calibration_section(doc: Document, res: Results, tables: Path | None = None, figures: FigureDir | None = None,
                        calibration=None) -> None:
    """Where the static systems' parameters come from, the parameters these results used and, given ``tables``
    and ``figures``, the calibration's residuals read from its stored output (``calibration``, by default
    ``docs/calibration.json``: ``calibration_residuals``, D145-D147)."""
    doc.h(2, "Calibration reference")
    doc.p(prose("paper_calibration", calibration=CALIBRATION_DOC, decisions=DECISIONS_DOC))
    rows = []
    seen = set()
    for e in res.present():
        systems = res.manifests[e].get("provenance", {}).get("config", {}).get("systems", {})
        for s in ("static15", "static50", "staticH"):
            p = systems.get(s)
            if not p:
                continue
            key = (s, json.dumps(p, sort_keys=True))
            if key in seen:
                continue
            seen.add(key)
            rows.append([s, e] + [formatting.number(float(p.get(k, float("nan"))), 2) for k in PARAM_NAMES])
    if rows:
        doc.p("Static parameters recorded in the manifests' provenance (the first experiment using each set):")
        doc.table(["system", "experiment", *PARAM_NAMES], rows, right={2, 3, 4, 5})
    if tables is not None and figures is not None:
        residuals_section(doc, tables, figures, calibration)
