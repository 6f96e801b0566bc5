"""The figures of the report beyond the paper: bar charts with 95% CIs, forest plots of paired
differences, and example worlds with their true shortest paths."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sins_cli.analysis.estimators import mean_ci
from sins_cli.analysis.replications import METRICS
from sins_cli.analysis.verdicts import BETTER, WORSE
from sins_cli.kernels.shortest import path_of_world
from sins_cli.model.simulate import world_of_seed
from sins_cli.report.extensions_tables import SINS_LABEL
from sins_cli.report.figures import draw_world_on, plt, save_figure
from sins_cli.run.store import load_manifest


def bar_figure(groups: dict, metric_names, out: Path, title: str) -> None:
    """groups: group title -> list of (label, stats); one panel per metric, bars with 95% CIs."""
    fig, axes = plt.subplots(len(metric_names), len(groups), figsize=(3.6 * len(groups), 2.6 * len(metric_names)),
                             squeeze=False)
    for j, (gname, entries) in enumerate(groups.items()):
        entries = [(lab, s) for lab, s in entries if s is not None]
        for i, m in enumerate(metric_names):
            ax = axes[i, j]
            means, errs = [], []
            for _, s in entries:
                mu, h = mean_ci(list(s[m]))
                means.append(mu)
                errs.append(0.0 if math.isnan(h) else h)
            x = np.arange(len(entries))
            colors = ["tab:red" if lab in (SINS_LABEL, "scratch") else ("tab:green" if lab.startswith("static-best") else "0.6")
                      for lab, _ in entries]
            ax.bar(x, means, yerr=errs, color=colors, capsize=3)
            ax.set_xticks(x)
            ax.set_xticklabels([lab for lab, _ in entries], rotation=45, ha="right", fontsize=7)
            ax.set_ylabel(METRICS[m][0], fontsize=8)
            ax.tick_params(axis="y", labelsize=7)
            ax.set_ylim(bottom=0.0)
            if m in ("solved", "solvable_solved"):
                ax.set_ylim(0.0, 105.0)
            if i == 0:
                ax.set_title(gname, fontsize=9)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save_figure(fig, out)


def forest_figure(items: list[tuple[str, tuple]], out: Path, xlabel: str, title: str) -> None:
    """items: (label, (estimate, lo, hi, verdict)); a horizontal CI per item around 0."""
    fig, ax = plt.subplots(figsize=(6.5, 0.35 * len(items) + 1.2))
    for k, (lab, (est, lo, hi, v)) in enumerate(items):
        color = {BETTER: "tab:green", WORSE: "tab:red"}.get(v, "0.4")
        y = len(items) - 1 - k
        if not math.isnan(lo):
            ax.plot([lo, hi], [y, y], color=color, lw=2)
        ax.plot([est], [y], "o", color=color)
    ax.axvline(0.0, color="black", lw=0.8)
    ax.set_yticks(range(len(items)))
    ax.set_yticklabels([lab for lab, _ in reversed(items)], fontsize=8)
    ax.set_xlabel(xlabel, fontsize=9)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    save_figure(fig, out)


def _world_of(results_dir, experiment: str, row) -> object:
    prov = load_manifest(results_dir, experiment).get("provenance", {})
    return world_of_seed(prov["config"]["world"], int(row["world_seed"]), float(row["clutter"]))


def shortest_figures(results_dir, data: dict, outdir: Path) -> list[tuple[str, str]]:
    """Example worlds with their shortest paths, and the distribution of shortest / Euclidean:
    (file, caption) of each figure written."""
    files = []
    main = data.get("beyond_main")
    if main is None:
        return files
    worlds = main.drop_duplicates(["sequence", "replication", "world_index"])
    picks = []
    for seq in ("c15", "c50"):
        w = worlds[(worlds["sequence"] == seq) & (worlds["replication"] == worlds["replication"].min())]
        fin = w[np.isfinite(w["shortest_distance"])]
        if not fin.empty:
            picks.append((f"{seq}: the longest detour", fin.loc[(fin["shortest_distance"] / fin["optimal_distance"])
                                                                 .idxmax()]))
        inf = w[~np.isfinite(w["shortest_distance"])]
        if not inf.empty:
            picks.append((f"{seq}: an unsolvable world", inf.iloc[0]))
    if picks:
        fig, axes = plt.subplots(1, len(picks), figsize=(3.4 * len(picks), 3.6), squeeze=False)
        for ax, (title, row) in zip(axes[0], picks):
            world = _world_of(results_dir, "beyond_main", row)
            d, line = path_of_world(world)
            draw_world_on(ax, world)
            ax.plot([world.start[0], world.goal[0]], [world.start[1], world.goal[1]], ls=":", color="0.3", lw=1)
            if line.shape[0]:
                ax.plot(line[:, 0], line[:, 1], color="tab:orange", lw=1.6)
            ratio = d / world.optimal_distance
            ax.set_title(f"{title}\nshortest/Euclid = {ratio:.3f}" if math.isfinite(d) else
                         f"{title}\nshortest = inf", fontsize=8)
        fig.tight_layout()
        save_figure(fig, outdir / "shortest_examples.png")
        files.append(("shortest_examples.png", "Example test worlds: the straight start-goal line (dotted) and the "
                      "true shortest path (orange); the world with the longest detour and an unsolvable world per "
                      "clutter."))
    fig, ax = plt.subplots(figsize=(6, 3.2))
    for name, df in sorted(data.items()):
        if name.endswith("_best") or not (name == "beyond_main" or name.startswith("beyond_unseen")):
            continue
        w = df.drop_duplicates(["sequence", "replication", "world_index"])
        for seq, g in w.groupby("sequence"):
            r = (g["shortest_distance"] / g["optimal_distance"]).to_numpy()
            r = np.sort(r[np.isfinite(r)])
            if len(r):
                fam = "test" if name == "beyond_main" else name.replace("beyond_unseen_", "")
                lab = seq if fam == seq else f"{fam} {seq}"
                ax.step(r, 1.0 - np.arange(len(r)) / len(r), where="post", lw=1.2, label=lab)
    ax.set_yscale("log")
    ax.set_xlabel("shortest / Euclidean distance", fontsize=9)
    ax.set_ylabel("fraction of solvable worlds >= x (log)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, outdir / "shortest_ratio.png")
    files.append(("shortest_ratio.png", "How much the obstacles lengthen the path: the share of solvable worlds "
                  "whose shortest / Euclidean distance is at least x, per world family (log scale)."))
    return files
