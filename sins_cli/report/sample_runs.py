"""Figures 2 and 5: sample runs of the paper's systems on one traced world of set 1.

Each panel draws one system's path over the world (regenerated from its seed) and, below it,
its four schema parameters over time, each normalised to its allowed range.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from sins_cli.analysis.worlds import sequence_of
from sins_cli.model.simulate import PARAM_NAMES, world_of_seed
from sins_cli.report.curves import Figure
from sins_cli.report.figures import FigureDir, draw_world_on, plt
from sins_cli.report.results import Results, set1_systems
from sins_cli.run.store import experiment_dir, read_trace

PARAM_COLORS = {"obstacle_gain": "tab:purple", "goal_gain": "tab:green", "noise_gain": "tab:orange",
                "noise_persistence": "tab:brown"}


@dataclass
class SampleRun:
    sequence: str
    replication: int
    world_index: int
    world: object
    traces: dict  # paper system name -> trace rows
    outcome: dict  # paper system name -> (solved, steps, virtual collisions)
    ranges: dict  # parameter -> (lo, hi)


def _task_settings(path: Path) -> dict:
    md = pq.read_schema(path).metadata or {}
    return json.loads(md[b"sins"]).get("settings", {}) if b"sins" in md else {}


def sample_run(res: Results) -> SampleRun | None:
    """The traced world of set 1 for Figures 2 and 5: the 50% sequence, replication 0, the last world traced
    for every system (falling back to any traced sequence / replication)."""
    exp = res.experiment_of("set1")
    if exp is None:
        return None
    df = res.frames[exp]
    systems = set1_systems(df)
    tasks = res.manifests[exp].get("tasks", {})
    found = {}  # (sequence, replication) -> {name: (trace df, metrics file)}
    for tid, t in sorted(tasks.items()):
        name = next((n for n, p in systems.items() if p == t.get("point")), None)
        trace = read_trace(res.results_dir, exp, t) if name is not None else None
        if trace is None:
            continue
        found.setdefault((t["sequence"], int(t["replication"])), {})[name] = (
            trace, experiment_dir(res.results_dir, exp) / t["file"])
    c50 = sequence_of(df, 0.5) if (np.isclose(df["clutter"], 0.5)).any() else None
    order = sorted(found, key=lambda k: (k[0] != c50, k[1], k[0]))
    for key in order:
        entries = found[key]
        needed = [n for n in ("static15", "static50", "staticH", "random", "sins") if n in systems]
        if not all(n in entries for n in needed):
            continue
        common = set.intersection(*[set(entries[n][0]["world_index"].unique()) for n in needed])
        if not common:
            continue
        w = int(max(common))
        seq, rep = key
        traces, outcome = {}, {}
        for n in needed:
            tr = entries[n][0]
            traces[n] = tr[tr["world_index"] == w].sort_values("step")
            row = df[(df["point"] == systems[n]) & (df["sequence"] == seq) & (df["replication"] == rep)
                     & (df["world_index"] == w)]
            outcome[n] = ((bool(row["solved"].iloc[0]), int(row["steps"].iloc[0]),
                           int(row["virtual_collisions"].iloc[0])) if len(row) else None)
        settings = _task_settings(entries[needed[0]][1])
        ranges = {k: tuple(float(v) for v in settings.get("params", {}).get(k, (0.0, 1.0))) for k in PARAM_NAMES}
        world = None
        row = df[(df["sequence"] == seq) & (df["replication"] == rep) & (df["world_index"] == w)]
        try:
            world = world_of_seed(settings["world"], int(row["world_seed"].iloc[0]), float(row["clutter"].iloc[0]))
        except (KeyError, IndexError, TypeError, ValueError):
            world = None
        return SampleRun(seq, rep, w, world, traces, outcome, ranges)
    return None


def _run_panel(fig, cell, run: SampleRun, name: str) -> None:
    """One trajectory over the world (top) and its four schema parameters over time (below)."""
    gs = cell.subgridspec(2, 1, height_ratios=[3.2, 1.3])
    ax = fig.add_subplot(gs[0])
    ax_p = fig.add_subplot(gs[1])
    tr = run.traces[name]
    path = tr[["x", "y"]].to_numpy(float)
    if run.world is not None:
        draw_world_on(ax, run.world, path)
    else:
        ax.plot(path[:, 0], path[:, 1], lw=1.0, color="tab:blue")
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
    out = run.outcome.get(name)
    status = "" if out is None else (f": {'solved' if out[0] else 'not solved'}, {out[1]} steps, "
                                      f"{out[2]} virtual collisions")
    ax.set_title(f"{name}{status}", fontsize=8)
    steps = tr["step"].to_numpy()
    for p in PARAM_NAMES:
        lo, hi = run.ranges[p]
        v = (tr[p].to_numpy(float) - lo) / (hi - lo if hi > lo else 1.0)
        ax_p.plot(steps, v, lw=0.9, color=PARAM_COLORS[p], label=p)
    ax_p.set_ylim(-0.05, 1.05)
    ax_p.set_xlabel("step", fontsize=7)
    ax_p.tick_params(labelsize=6)
    ax_p.grid(alpha=0.3)
    ax_p.set_ylabel("normalised", fontsize=6)


def fig_sample(run: SampleRun, names, layout, figures: FigureDir, stem: str, caption: str) -> Figure:
    rows, cols = layout
    fig = plt.figure(figsize=(4.6 * cols, 6.0 * rows), layout="constrained")
    gs = fig.add_gridspec(rows, cols)
    for i, name in enumerate(names):
        _run_panel(fig, gs[i // cols, i % cols], run, name)
    handles, labels = fig.axes[1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=7, frameon=False)
    fig.suptitle(f"set 1, {run.sequence}, replication {run.replication}, world {run.world_index}", fontsize=9)
    figures.save(fig, stem)
    return Figure(stem, caption)


def sample_figures(res: Results, figures: FigureDir) -> list:
    """Figures 2 (staticH vs SINS) and 5 (static15, static50, random, SINS) on one traced world."""
    return [draw() for draw in sample_figure_jobs(res, figures)]


def sample_figure_jobs(res: Results, figures: FigureDir) -> list:
    """Figures 2 and 5 as functions of no arguments that draw them; the traces are read (and checked) now."""
    run = sample_run(res)
    if run is None:
        return []
    out = []
    where = f"the {run.sequence} sequence of set 1, replication {run.replication}, world {run.world_index}"
    if all(n in run.traces for n in ("staticH", "sins")):
        out.append(lambda: fig_sample(run, ("staticH", "sins"), (1, 2), figures, "fig2_sample_runs",
                                      f"Figure 2: staticH (left; SINS's starting parameters) and SINS (right) on "
                                      f"{where}; under each path, the four schema parameters over time, each "
                                      "normalised to its allowed range."))
    names = [n for n in ("static15", "static50", "random", "sins") if n in run.traces]
    if len(names) == 4:
        out.append(lambda: fig_sample(run, names, (2, 2), figures, "fig5_sample_runs",
                                      f"Figure 5: static15 (top left), static50 (top right), random (bottom left) "
                                      f"and SINS (bottom right) on {where}; black box start, white box goal; under "
                                      "each path the schema parameters over time (normalised)."))
    return out
