"""The paper's curve figures: Figure 6 (set 1), Figures 7-8 (set 2), Figure 9 (set 3), Figure 10 (set 4).

Every curve is a cumulative average over the world sequence (section 3.1), averaged over
replications with its 95% Student-t band; the final values are means over replications
with 95% CI error bars. Figures are written as PNG, and SVG when asked (``figures.FigureDir``,
byte-stable).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
import numpy as np
import pandas as pd
from matplotlib.ticker import MaxNLocator

from sins_cli.analysis.evidence import library_growth
from sins_cli.analysis.estimators import (DEFAULT_SETTINGS, ESTIMATORS, LABELS, EstimatorSettings, cumulative, mean_ci,
                                          per_replication, t_quantile)
from sins_cli.analysis.worlds import sequence_of, sins_grid, sins_points, switch_index
from sins_cli.report.figures import FigureDir, plt
from sins_cli.report.results import PAPER_SYSTEMS, set1_systems, sorted_points
from sins_cli.report.styles import BUILT_IN, styles_for

COLORS = {name: BUILT_IN[name].color for name in PAPER_SYSTEMS}  # the paper's five systems' colours (styles.py)


def band(values: pd.DataFrame):
    """(world number, mean, CI half-width) of replication x world curves (t over replications)."""
    arr = values.to_numpy(float)
    x = values.columns.to_numpy() + 1
    n = np.sum(~np.isnan(arr), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(n > 0, np.nansum(arr, axis=0) / np.maximum(n, 1), np.nan)
        dev = np.where(np.isnan(arr), 0.0, arr - mean)
        sd = np.sqrt(np.sum(dev ** 2, axis=0) / np.maximum(n - 1, 1))
        quantiles = {int(k): t_quantile(int(k) - 1) for k in np.unique(n) if k > 1}
        tq = np.array([quantiles.get(int(k), np.nan) for k in n])
        half = np.where(n > 1, tq * sd / np.sqrt(np.maximum(n, 1)), np.nan)
    return x, mean, half


def curves(cum: pd.DataFrame, sequence: str, points) -> pd.DataFrame:
    """Replication x world cumulative curves, averaged over ``points`` within each replication (NaN where a
    replication has no value of a world). The mean is pandas' grouped mean, computed here on plain arrays:
    a compensated (Kahan) sum over the points in their rows' order, over the count of values."""
    g = cum[(cum["sequence"] == sequence) & cum["point"].isin(list(points))]
    if g.empty:
        return pd.DataFrame()
    reps, r = np.unique(g["replication"].to_numpy(), return_inverse=True)
    worlds, w = np.unique(g["world_index"].to_numpy(), return_inverse=True)
    cell = r * len(worlds) + w
    v = g["value"].to_numpy(float)
    total = np.zeros(len(reps) * len(worlds))
    comp = np.zeros_like(total)
    count = np.zeros_like(total)
    order = np.argsort(cell, kind="stable")  # each cell's values in their rows' order
    first = np.r_[0, np.flatnonzero(np.diff(cell[order])) + 1]
    rank = np.arange(len(order)) - np.repeat(first, np.diff(np.r_[first, len(order)]))
    for k in range(int(rank.max()) + 1):
        rows = order[rank == k]
        c, x = cell[rows], v[rows]
        ok = ~np.isnan(x)
        c, x = c[ok], x[ok]
        y = x - comp[c]
        t = total[c] + y
        e = t - total[c] - y
        comp[c] = np.where(np.isnan(e), 0.0, e)
        total[c] = t
        count[c] += 1
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(count > 0, total / np.where(count > 0, count, 1.0), np.nan)
    return pd.DataFrame(mean.reshape(len(reps), len(worlds)), index=pd.Index(reps, name="replication"),
                        columns=pd.Index(worlds, name="world_index"))


def plot_band(ax, values: pd.DataFrame, label: str, color, ls="-", lw=1.3, shade=True) -> None:
    """The mean curve over replications, with its 95% CI band (shade)."""
    if values.empty:
        return
    x, mean, half = band(values)
    ax.plot(x, mean, color=color, ls=ls, lw=lw, label=label)
    if shade and np.isfinite(half).any():
        ax.fill_between(x, mean - half, mean + half, color=color, alpha=0.18, lw=0)


def _fit_to_lines(ax) -> None:
    """y limits from the plotted lines (means), so that wide CI bands do not flatten them."""
    ys = [np.asarray(line.get_ydata(), dtype=float) for line in ax.get_lines()
          if not str(line.get_label()).startswith("_")]
    ys = np.concatenate([y[np.isfinite(y)] for y in ys]) if ys else np.array([])
    if ys.size:
        lo, hi = float(ys.min()), float(ys.max())
        pad = 0.12 * (hi - lo) if hi > lo else max(1.0, 0.1 * abs(hi))
        ax.set_ylim(lo - pad, hi + pad)


def _style(ax, estimator: str, xlabel="worlds") -> None:
    ax.set_title(LABELS[estimator], fontsize=9)
    ax.set_xlabel(xlabel, fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    _fit_to_lines(ax)


def sins_colors(points) -> dict:
    cmap = plt.get_cmap("viridis")
    n = max(1, len(points) - 1)
    return {p: cmap(0.05 + 0.8 * i / n) for i, p in enumerate(points)}


@dataclass
class Figure:
    """A written figure: figures/<stem>.png (and .svg when asked, ``figures.FigureDir``), and its caption."""

    stem: str
    caption: str


def fig6(df: pd.DataFrame, sequence: str, figures: FigureDir, stem: str, *,
         settings: EstimatorSettings = DEFAULT_SETTINGS) -> Figure:
    """Figure 6: cumulative average of each of the six estimators over the world sequence, five systems
    (mean over replications, 95% CI band)."""
    systems = set1_systems(df)
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5), layout="constrained")
    for ax, est in zip(axes.flat, ESTIMATORS):
        cum = cumulative(df[df["sequence"] == sequence], est, settings=settings)
        for name in PAPER_SYSTEMS:
            if name in systems:
                st = BUILT_IN[name]
                plot_band(ax, curves(cum, sequence, [systems[name]]), name, st.color, ls=st.ls)
        _style(ax, est)
    axes.flat[0].legend(fontsize=7)
    clutter = float(df[df["sequence"] == sequence]["clutter"].iloc[0])
    fig.suptitle(f"Cumulative performance on {clutter:.0%} cluttered worlds (set 1, {sequence})", fontsize=10)
    figures.save(fig, stem)
    return Figure(stem, f"Figure 6 ({clutter:.0%} clutter): cumulative average of each estimator over the "
                        f"{sequence} sequence for the five systems; line = mean over replications, band = 95% CI.")


class _Reps:
    """``per_replication`` of the rows of a sequence and some points, computed once for every estimator
    (a figure asks for several)."""

    def __init__(self, df: pd.DataFrame, settings: EstimatorSettings):
        self.df = df
        self.settings = settings
        self.memo: dict = {}

    def __call__(self, sequence: str, points) -> pd.DataFrame:
        key = (sequence, tuple(points))
        if key not in self.memo:
            df = self.df
            self.memo[key] = per_replication(df[(df["sequence"] == sequence) & df["point"].isin(list(points))],
                                             keys=("point",), settings=self.settings)
        return self.memo[key]


def _baselines(ax, df: pd.DataFrame, sequence: str, est: str, cum: pd.DataFrame | None = None,
               reps: _Reps | None = None) -> None:
    """The four baselines: as cumulative curves (cum given) or as horizontal lines of their final value."""
    present = set(df["point"].unique())  # not set(column): iterating Arrow strings one by one is slow
    for name in PAPER_SYSTEMS[:4]:
        if name not in present:
            continue
        if cum is not None:
            plot_band(ax, curves(cum, sequence, [name]), name, BUILT_IN[name].color, ls=BUILT_IN[name].ls, lw=1.0,
                      shade=False)
        else:
            m, _ = mean_ci(reps(sequence, [name])[est])
            ax.axhline(m, color=BUILT_IN[name].color, ls=BUILT_IN[name].ls, lw=1.0, label=name)


def _final_by(reps: _Reps, sequence: str, points, est: str):
    """mean and CI over replications of an estimator averaged over ``points`` per replication."""
    per_rep = reps(sequence, points).groupby("replication", sort=True)[est].mean()
    return mean_ci(per_rep)


def fig_set2(df: pd.DataFrame, sequence: str, figures: FigureDir, stem: str, number: int, *,
             settings: EstimatorSettings = DEFAULT_SETTINGS) -> Figure:
    """Figures 7 (15%) and 8 (50%): effect of max-cases and max-size on average steps and average virtual
    collisions. Top: final value vs max_size, one line per max_cases (95% CI error bars), baselines dashed;
    middle: cumulative curves per max_cases (averaged over max_size); bottom: per max_size (over max_cases)."""
    grid = sins_grid(df)
    mcs = sorted({g[0] for g in grid.values()})
    mss = sorted({g[1] for g in grid.values()})
    ests = ("avg_steps", "avg_virtual_collisions")
    fig, axes = plt.subplots(3, 2, figsize=(11, 12), layout="constrained")
    reps = _Reps(df, settings)
    mc_col = sins_colors([f"mc{m}" for m in mcs])
    ms_col = sins_colors([f"ms{m}" for m in mss])
    for j, est in enumerate(ests):
        ax = axes[0, j]
        spacing = float(np.min(np.diff(mss))) if len(mss) > 1 else 1.0
        for i, mc in enumerate(mcs):
            xs, ms_, hs = [], [], []
            dodge = 0.08 * spacing * (i - (len(mcs) - 1) / 2)  # side by side, so the error bars stay apart
            for ms in mss:
                pts = [p for p, g in grid.items() if g[0] == mc and g[1] == ms]
                if pts:
                    m, h = _final_by(reps, sequence, pts, est)
                    xs.append(ms + dodge)
                    ms_.append(m)
                    hs.append(0.0 if math.isnan(h) else h)
            ax.errorbar(xs, ms_, yerr=hs, marker="o", ms=4, capsize=3, color=mc_col[f"mc{mc}"],
                        label=f"max-cases {mc}")
        _baselines(ax, df, sequence, est, reps=reps)
        _style(ax, est, xlabel="max-size")
        ax.set_xticks(mss)
        ax.set_title(f"final {LABELS[est].lower()}", fontsize=9)
        cum = cumulative(df[df["sequence"] == sequence], est, settings=settings)
        for mc in mcs:
            plot_band(axes[1, j], curves(cum, sequence, [p for p, g in grid.items() if g[0] == mc]),
                      f"max-cases {mc}", mc_col[f"mc{mc}"])
        for ms in mss:
            plot_band(axes[2, j], curves(cum, sequence, [p for p, g in grid.items() if g[1] == ms]),
                      f"max-size {ms}", ms_col[f"ms{ms}"])
        for i in (1, 2):
            _baselines(axes[i, j], df, sequence, est, cum)
            _style(axes[i, j], est)
        axes[1, j].set_title(f"{LABELS[est]}, per max-cases (mean over max-size)", fontsize=9)
        axes[2, j].set_title(f"{LABELS[est]}, per max-size (mean over max-cases)", fontsize=9)
    for ax in axes[:, 0]:
        ax.legend(fontsize=7)
    clutter = float(df[df["sequence"] == sequence]["clutter"].iloc[0])
    fig.suptitle(f"Effect of max-cases and max-size on {clutter:.0%} cluttered worlds (set 2, {sequence})",
                 fontsize=10)
    figures.save(fig, stem)
    return Figure(stem, f"Figure {number} ({clutter:.0%} clutter): top, final average steps and virtual collisions "
                        "vs max-size, one line per max-cases (95% CI over replications), baselines dashed; middle "
                        "and bottom, cumulative curves per max-cases and per max-size (mean and 95% CI band).")


def fig_library_growth(df: pd.DataFrame, figures: FigureDir, stem: str) -> Figure:
    """The library's life in set 2: its size and the cases created so far over the worlds, per max-cases
    (mean over max-size and replications), at each clutter."""
    growth = library_growth(df)
    seqs = [sequence_of(df, c) for c in (0.15, 0.5) if np.isclose(df["clutter"], c).any()]
    mcs = sorted(growth["max_cases"].unique())
    colors = sins_colors([f"mc{m}" for m in mcs])
    fig, axes = plt.subplots(2, len(seqs), figsize=(5.5 * len(seqs), 7), layout="constrained", squeeze=False)
    for j, seq in enumerate(seqs):
        g = growth[growth["sequence"] == seq]
        for mc in mcs:
            h = g[g["max_cases"] == mc]
            axes[0, j].plot(h["world_index"] + 1, h["n_cases"], color=colors[f"mc{mc}"], label=f"max-cases {mc}")
            axes[1, j].plot(h["world_index"] + 1, h["created_cum"], color=colors[f"mc{mc}"],
                            label=f"max-cases {mc}")
        clutter = float(df[df["sequence"] == seq]["clutter"].iloc[0])
        axes[0, j].set_title(f"library size after each world, {clutter:.0%} clutter", fontsize=9)
        axes[1, j].set_title(f"cases created so far (replacements included), {clutter:.0%} clutter", fontsize=9)
        for ax in axes[:, j]:
            ax.set_xscale("log")
            ax.set_xlabel("worlds (log scale)", fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("The library's life in set 2 (mean over max-size and replications)", fontsize=10)
    figures.save(fig, stem)
    return Figure(stem, "The library's life in set 2: top, the number of cases after each world; bottom, the "
                        "cases created so far (a replacement counts as a creation), one line per max-cases, mean "
                        "over max-size and replications. A library that is full early and never changes cannot "
                        "show the slower learning of large libraries that Figures 7-8 describe.")


def fig9(df: pd.DataFrame, figures: FigureDir, stem: str, *, settings: EstimatorSettings = DEFAULT_SETTINGS) -> Figure:
    """Figure 9: effect of control-interval on 50% cluttered worlds (max-cases 20, max-size 15): cumulative
    curves per control interval (top) and final values per control interval (bottom)."""
    grid = sins_grid(df)
    seq = sequence_of(df, 0.5)
    by_ci = sorted(grid.items(), key=lambda kv: kv[1][2])
    colors = sins_colors([p for p, _ in by_ci])
    ests = ("percent_solved", "avg_steps", "avg_virtual_collisions")
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5), layout="constrained")
    reps = _Reps(df, settings)
    for j, est in enumerate(ests):
        cum = cumulative(df[df["sequence"] == seq], est, settings=settings)
        for p, g in by_ci:
            plot_band(axes[0, j], curves(cum, seq, [p]), f"control-interval {g[2]}", colors[p])
        _baselines(axes[0, j], df, seq, est, cum)
        _style(axes[0, j], est)
    for j, est in enumerate(("percent_solved", "avg_steps", "avg_time_ms")):
        ax = axes[1, j]
        cis, ms_, hs = [], [], []
        for p, g in by_ci:
            m, h = _final_by(reps, seq, [p], est)
            cis.append(g[2])
            ms_.append(m)
            hs.append(0.0 if math.isnan(h) else h)
        ax.errorbar(cis, ms_, yerr=hs, marker="o", capsize=3, color="tab:red", label="sins")
        _baselines(ax, df, seq, est, reps=reps)
        _style(ax, est, xlabel="control-interval")
        ax.set_xticks(cis)
        ax.set_title(f"final {LABELS[est].lower()}", fontsize=9)
    axes[0, 0].legend(fontsize=7)
    axes[1, 0].legend(fontsize=7)
    fig.suptitle(f"Effect of control-interval on 50% cluttered worlds (set 3, {seq})", fontsize=10)
    figures.save(fig, stem)
    return Figure(stem, "Figure 9: control-interval at 50% clutter. Top, cumulative percent solved, steps and "
                        "virtual collisions per control interval (baselines dashed); bottom, final percent solved, "
                        "steps and time per control interval (95% CI over replications).")


def fig10(df: pd.DataFrame, figures: FigureDir, stem: str, *, settings: EstimatorSettings = DEFAULT_SETTINGS) -> Figure:
    """Figure 10: a sudden change in clutter (15% then 50% after the switch world): cumulative average steps
    and virtual collisions (and percent solved) over the whole sequence, SINS configs and baselines."""
    seq = sorted(df["sequence"].unique())[0]
    d = df[df["sequence"] == seq]
    sw = switch_index(d)
    pts = sins_points(d)
    colors = sins_colors(pts)
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.5), layout="constrained")
    for ax, est in zip(axes, ("avg_steps", "avg_virtual_collisions", "percent_solved")):
        cum = cumulative(d, est, settings=settings)
        for p in pts:
            plot_band(ax, curves(cum, seq, [p]), p, colors[p])
        _baselines(ax, d, seq, est, cum)
        ax.axvline(sw + 0.5, color="black", lw=0.8, ls=":")
        _style(ax, est)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"Effect of a sudden change in clutter after world {sw} (set 4, {seq})", fontsize=10)
    figures.save(fig, stem)
    return Figure(stem, f"Figure 10: cumulative averages over the {seq} sequence; the dotted line marks the switch "
                        f"from 15% to 50% clutter after world {sw}; SINS configurations solid, baselines dashed "
                        "(mean and 95% CI band over replications).")


def fig_cumulative(df: pd.DataFrame, experiment: str, sequence: str, figures: FigureDir, stem: str, *,
                   settings: EstimatorSettings = DEFAULT_SETTINGS) -> Figure:
    """Cumulative curves of the six estimators of every point of an experiment without a paper figure."""
    pts = sorted_points(df[df["sequence"] == sequence])
    styles = styles_for(pts, colours=sins_colors([p for p in pts if p not in COLORS]))
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5), layout="constrained")
    for ax, est in zip(axes.flat, ESTIMATORS):
        cum = cumulative(df[df["sequence"] == sequence], est, settings=settings)
        for p in pts:
            plot_band(ax, curves(cum, sequence, [p]), p, styles[p].color, ls=styles[p].ls)
        _style(ax, est)
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(f"{experiment}, {sequence}: cumulative estimators", fontsize=10)
    figures.save(fig, stem)
    return Figure(stem, f"{experiment}, sequence {sequence}: cumulative average of each estimator per point "
                        "(mean and 95% CI band over replications).")
