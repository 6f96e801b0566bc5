"""The report beyond the paper: ``<reports_dir>/beyond/report.md`` and its figures.

It reads only the Parquet results of the ``beyond_*`` experiments (``sins_cli.run.store``), the
static-best search and the timing that ``pipelines/beyond.py`` saved beside them, and the
world seeds in the rows (to redraw example worlds). Every comparison is a paired bootstrap
over replications (within a replication all systems see the same worlds), seeded per
comparison, of the difference of the per-replication estimates A - B; its verdict is

- "better" when the whole 95% CI lies on the favourable side of 0 (more worlds solved,
  fewer steps, fewer collisions, a path ratio nearer 1),
- "worse" when it lies wholly on the other side,
- "no clear difference" otherwise (and "n/a" with fewer than 2 replications).
"""

from __future__ import annotations

import json
import math
import zlib
from pathlib import Path

import numpy as np
import pandas as pd

from sins_cli.analysis.estimators import mean_ci
from sins_cli.run.store import load_manifest, read_metrics

BETTER, WORSE, UNCLEAR, NA = "better", "worse", "no clear difference", "n/a"

# per-replication estimates: name -> (label, +1 if higher is better else -1, decimals)
METRICS = {
    "solved": ("solved %", +1, 1),
    "solvable_solved": ("solved % of solvable", +1, 1),
    "steps": ("steps", -1, 1),
    "collisions": ("virtual collisions", -1, 2),
    "ratio_euclid": ("actual/Euclidean", -1, 3),
    "ratio_shortest": ("actual/shortest", -1, 3),
}
FEW_REPLICATIONS = 5
VERDICT_METRICS = ("solved", "steps", "collisions", "ratio_shortest")
SINS_LABEL = "sins"
BASE_LABELS = {"static15": "static15", "static50": "static50", "staticH": "staticH", "random": "random"}
TRANSFER_ORDER = ("scratch", "frozen_from15", "frozen_from50", "warm_from15", "warm_from50")
UNSEEN_TITLES = {"beyond_unseen_c30": "30% clutter (default geometry)",
                 "beyond_unseen_large": "100 x 100 world, start-goal 80 u",
                 "beyond_unseen_small": "obstacle radii 1-3 u"}


# --- data ------------------------------------------------------------------------------------------

def _label_points(df: pd.DataFrame, mapping) -> pd.DataFrame:
    """Add a 'label' column: the system name, the SINS point as 'sins', or mapping(point)."""
    df = df.copy()
    df["label"] = [mapping(p) if mapping else (SINS_LABEL if s == "sins" else p)
                   for p, s in zip(df["point"], df["system"])]
    return df


def load(results_dir) -> dict[str, pd.DataFrame]:
    """Every beyond_* experiment's rows, with a 'label' per system."""
    root = Path(results_dir) / "metrics"
    out = {}
    for d in sorted(root.glob("experiment=beyond_*")):
        name = d.name.split("=", 1)[1]
        df = read_metrics(results_dir, name)
        if df.empty:
            continue
        if name.endswith("_best"):
            df = _label_points(df, lambda p: {"static15": "static-best15", "static50": "static-best50"}.get(p, p))
        else:
            df = _label_points(df, None)
        out[name] = df
    return out


def rep_stats(rows: pd.DataFrame) -> pd.DataFrame:
    """Per replication: the estimators compared here (index: replication)."""
    out = {}
    for rep, g in rows.groupby("replication", sort=True):
        solved = g["solved"].astype(bool)
        finite = np.isfinite(g["shortest_distance"].astype(float)) if "shortest_distance" in g else solved & False
        out[int(rep)] = {
            "solved": 100.0 * solved.mean(),
            "solvable_solved": 100.0 * solved[finite].mean() if finite.any() else float("nan"),
            "steps": g["steps"].mean(),
            "collisions": g["virtual_collisions"].mean(),
            "ratio_euclid": g.loc[solved, "actual_optimal_ratio"].mean() if solved.any() else float("nan"),
            "ratio_shortest": (g.loc[solved & finite, "actual_shortest_ratio"].mean() if (solved & finite).any()
                               else float("nan")),
        }
    return pd.DataFrame.from_dict(out, orient="index").sort_index()


def stats_of(df: pd.DataFrame, sequence: str, label: str) -> pd.DataFrame | None:
    rows = df[(df["sequence"] == sequence) & (df["label"] == label)]
    return None if rows.empty else rep_stats(rows)


# --- the paired bootstrap --------------------------------------------------------------------------

def paired_difference(a: pd.Series, b: pd.Series, key: str, resamples: int = 2000, seed: int = 1993):
    """(estimate, lo, hi, n) of mean(a - b) over the replications both have; percentile 95% CI of a
    bootstrap over replications, seeded by (seed, crc32(key))."""
    d = (a - b).dropna()
    n = len(d)
    if n == 0:
        return float("nan"), float("nan"), float("nan"), 0
    est = float(d.mean())
    if n < 2:
        return est, float("nan"), float("nan"), n
    rng = np.random.default_rng([int(seed), zlib.crc32(key.encode("utf-8"))])
    idx = rng.integers(0, n, size=(int(resamples), n))
    boot = d.to_numpy()[idx].mean(axis=1)
    lo, hi = np.quantile(boot, [0.025, 0.975])
    return est, float(lo), float(hi), n


def verdict(lo: float, hi: float, direction: int) -> str:
    if math.isnan(lo) or math.isnan(hi):
        return NA
    if lo > 0:
        return BETTER if direction > 0 else WORSE
    if hi < 0:
        return WORSE if direction > 0 else BETTER
    return UNCLEAR


def compare(sa: pd.DataFrame, sb: pd.DataFrame, key: str, boot: dict, metrics=VERDICT_METRICS) -> dict:
    """metric -> (estimate, lo, hi, verdict) of A - B."""
    out = {}
    for m in metrics:
        est, lo, hi, _ = paired_difference(sa[m], sb[m], f"{key}|{m}", boot["resamples"], boot["seed"])
        out[m] = (est, lo, hi, verdict(lo, hi, METRICS[m][1]))
    return out


# --- formatting ------------------------------------------------------------------------------------

def _fmt(v: float, dec: int) -> str:
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{dec}f}"


def cell(values, dec: int) -> str:
    m, h = mean_ci(list(values))
    if math.isnan(m):
        return "n/a"
    return _fmt(m, dec) if math.isnan(h) else f"{_fmt(m, dec)} ± {_fmt(h, dec)}"


def diff_cell(c, dec: int) -> str:
    est, lo, hi, v = c
    return f"{est:+.{dec}f} [{lo:+.{dec}f}, {hi:+.{dec}f}] **{v}**" if not math.isnan(lo) else \
        f"{_fmt(est, dec)} ({v})"


class Doc:
    def __init__(self):
        self.lines: list[str] = []

    def h(self, level: int, text: str):
        self.lines += [f"{'#' * level} {text}", ""]

    def p(self, text: str):
        self.lines += [text, ""]

    def table(self, header: list[str], rows: list[list[str]]):
        if not rows:
            self.p("(no results)")
            return
        self.lines.append("| " + " | ".join(header) + " |")
        self.lines.append("|" + "---|" * len(header))
        for r in rows:
            self.lines.append("| " + " | ".join(str(x) for x in r) + " |")
        self.lines.append("")

    def text(self) -> str:
        return "\n".join(self.lines).rstrip() + "\n"


def stats_rows(entries: list[tuple[str, pd.DataFrame]], metrics) -> list[list[str]]:
    return [[name] + [cell(s[m], METRICS[m][2]) for m in metrics] for name, s in entries if s is not None]


def verdict_rows(pairs, boot, metrics=VERDICT_METRICS) -> list[list[str]]:
    rows = []
    for label, sa, sb, key in pairs:
        if sa is None or sb is None:
            continue
        c = compare(sa, sb, key, boot, metrics)
        rows.append([label] + [diff_cell(c[m], METRICS[m][2]) for m in metrics])
    return rows


def verdict_of(sa, sb, key, boot, metric):
    if sa is None or sb is None:
        return None
    return compare(sa, sb, key, boot, (metric,))[metric]


# --- figures ---------------------------------------------------------------------------------------

def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def bar_figure(groups: dict, metric_names, out: Path, title: str) -> None:
    """groups: group title -> list of (label, stats); one panel per metric, bars with 95% CIs."""
    from sins_cli.report.figures import save_figure

    plt = _plt()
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
    from sins_cli.report.figures import save_figure

    plt = _plt()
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
    from sins_cli.model.simulate import world_of_seed

    prov = load_manifest(results_dir, experiment).get("provenance", {})
    return world_of_seed(prov["config"]["world"], int(row["world_seed"]), float(row["clutter"]))


def shortest_figures(results_dir, data: dict, outdir: Path) -> list[str]:
    """Example worlds with their shortest paths, and the distribution of shortest / Euclidean."""
    from sins_cli.report.figures import draw_world_on, save_figure
    from sins_cli.kernels.shortest import path_of_world

    plt = _plt()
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
        files.append("shortest_examples.png")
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
    files.append("shortest_ratio.png")
    return files


# --- the sections ----------------------------------------------------------------------------------

def _seqs(df: pd.DataFrame) -> list[str]:
    return sorted(df["sequence"].unique())


def section_shortest(doc: Doc, results_dir, data: dict, meta: dict, outdir: Path, summary: dict) -> None:
    doc.h(2, "1. The true shortest path")
    doc.p("The paper's 'optimal distance' is the straight start-goal line, which ignores the obstacles. "
          "`sins_cli/shortest.py` computes the exact shortest collision-free path of a point robot around the "
          "circular obstacles (overlaps allowed) inside the world rectangle: a tangent visibility graph (tangent "
          "segments start/goal-circle and circle-circle, arcs of the circles' free boundary) searched by Dijkstra. "
          "It is exact up to floating point (tolerance 1e-9 u); a goal enclosed by obstacles (or obstacles and "
          "walls) has shortest distance inf. Every row now has `shortest_distance` and `actual_shortest_ratio` "
          "(= distance / shortest_distance); the paper's `actual_optimal_ratio` (Euclidean) is unchanged. Tests: "
          "`tests/test_shortest.py` (hand-solved worlds, an independent sampled-graph bound, the py_func twin).")
    timing = meta.get("shortest_timing") or {}
    if timing:
        doc.p("Cost per world (one core, outside the timed simulation):")
        doc.table(["worlds", "mean obstacles", "ms per world"],
                  [[k.replace("beyond_", ""), f"{v['obstacles']:.1f}", f"{v['ms_per_world']:.3f}"]
                   for k, v in timing.items()])
    rows = []
    for name, df in sorted(data.items()):
        if name.endswith("_best") or not (name == "beyond_main" or name.startswith("beyond_unseen")):
            continue
        w = df.drop_duplicates(["sequence", "replication", "world_index"])
        for seq, g in w.groupby("sequence"):
            sd = g["shortest_distance"].to_numpy(float)
            fin = np.isfinite(sd)
            r = sd[fin] / g["optimal_distance"].to_numpy(float)[fin]
            key = f"{name.replace('beyond_', '')}/{seq}"
            rows.append([key, len(g), f"{r.mean():.4f}" if len(r) else "n/a", f"{np.median(r):.4f}" if len(r) else "n/a",
                         f"{r.max():.3f}" if len(r) else "n/a", f"{100 * np.mean(r > 1.0 + 1e-9):.1f}",
                         f"{100 * np.mean(~fin):.1f}"])
            summary.setdefault("shortest", {})[key] = {"mean_ratio": float(r.mean()) if len(r) else None,
                                                       "unsolvable_pct": float(100 * np.mean(~fin))}
    doc.p("The worlds themselves (every world of every replication once): shortest / Euclidean over the "
          "solvable worlds, the share whose obstacles lengthen the path at all, and the share that no robot "
          "can solve.")
    doc.table(["worlds", "n", "mean shortest/Euclid", "median", "max", "% lengthened", "% unsolvable"], rows)
    main = data.get("beyond_main")
    if main is not None:
        labels = [x for x in ("static15", "static50", "staticH", "random", SINS_LABEL) if x in set(main["label"])]
        for seq in _seqs(main):
            ent = [(lab, stats_of(main, seq, lab)) for lab in labels]
            doc.p(f"**{seq}** (test worlds, mean ± 95% CI over replications): the paper's ratio against the true "
                  "one, and percent solved of all worlds and of the solvable ones.")
            doc.table(["system"] + [METRICS[m][0] for m in ("ratio_euclid", "ratio_shortest", "solved",
                                                             "solvable_solved")],
                      stats_rows(ent, ("ratio_euclid", "ratio_shortest", "solved", "solvable_solved")))
            for lab, s in ent:
                if s is not None:
                    summary.setdefault("ratios", {})[f"{seq}/{lab}"] = {
                        "euclid": float(s["ratio_euclid"].mean()), "shortest": float(s["ratio_shortest"].mean()),
                        "solvable_solved": float(s["solvable_solved"].mean()), "solved": float(s["solved"].mean())}
        # solved worlds that beat the optimum: the step rule checks only a step's end point (D4)
        solved = main[main["solved"].astype(bool)]
        goal_radius = 1.0
        prov = load_manifest(results_dir, "beyond_main").get("provenance", {})
        goal_radius = float(prov.get("config", {}).get("robot", {}).get("goal_radius", goal_radius))
        crossed = solved[~np.isfinite(solved["shortest_distance"])]
        beat = solved[np.isfinite(solved["shortest_distance"])
                      & (solved["distance"] < solved["shortest_distance"] - goal_radius - 1e-9)]
        below = solved[np.isfinite(solved["shortest_distance"])
                       & (solved["distance"] < solved["shortest_distance"] - 1e-9)]
        doc.p(f"Checks of the simulation against the optimum, over all {len(solved)} solved runs of beyond_main: "
              f"{len(crossed)} solved an *unsolvable* world and {len(beat)} travelled less than the shortest "
              f"distance minus the goal radius ({goal_radius:g} u); {len(below)} ended below the shortest distance "
              "at all (allowed: the robot stops within the goal radius). A step is checked at its end point "
              "only (D4), so a 1 u step could in principle cut the rim of an obstacle or the neck where two "
              "overlapping obstacles meet; "
              + ("this never happened measurably here." if len(crossed) == 0 and len(beat) == 0 else
                 "the runs above are such cuts."))
        summary["shortest_checks"] = {"solved_runs": int(len(solved)), "solved_unsolvable": int(len(crossed)),
                                      "beat_optimum": int(len(beat)), "below_shortest": int(len(below))}
    for f in shortest_figures(results_dir, data, outdir):
        doc.p(f"![{f}]({f})")


def section_static_best(doc: Doc, data: dict, meta: dict, boot: dict, outdir: Path, summary: dict) -> None:
    doc.h(2, "2. SINS against static-best")
    best = meta.get("static_best")
    main, bestdf = data.get("beyond_main"), data.get("beyond_best")
    if best:
        spec = best["spec"]
        doc.p(f"Static-best is the best fixed parameter set per clutter found offline on *training* worlds (seed "
              f"stream `{best['stream']}`, disjoint from the test worlds `beyond-test`): a seeded random search "
              f"({spec['points']} points uniform in the parameter ranges, noise persistence an integer, plus the "
              f"calibrated static15 and static50) refined by {spec['refine_rounds']} rounds of "
              f"{spec['refine_points']} Gaussian perturbations (sd {spec['refine_sd']} x range) of the best so far, "
              f"each point on {spec['worlds']} training worlds; the {spec['finalists']} best and the two calibrated "
              f"points are re-evaluated on {spec['select_worlds']} fresh training worlds and the lowest objective "
              "there wins (so static-best is never worse than the calibration on those worlds). Objective: mean steps "
              "(an unsolved world counts max_steps) + mean virtual collisions, the calibration's cost. Seed "
              f"{spec['seed']}.")
        rows = []
        for seq, r in best["per_clutter"].items():
            p = r["params"]
            rows.append([seq, f"{p['obstacle_gain']:g}, {p['goal_gain']:g}, {p['noise_gain']:g}, "
                              f"{p['noise_persistence']:g}", r.get("winner", ""), r["evaluations"],
                         f"{r['search_objective']:.1f}",
                         f"{r['select']['objective']:.1f} ({100 * r['select']['solved']:.1f}% solved)",
                         f"{r['calibrated_select']['static15']['objective']:.1f}",
                         f"{r['calibrated_select']['static50']['objective']:.1f}"])
            summary.setdefault("static_best", {})[seq] = p
        doc.table(["clutter", "static-best (obstacle, goal, noise gain, persistence)", "winner", "points evaluated",
                   "search objective", "selection objective", "static15 on selection", "static50 on selection"],
                  rows)
    if main is None:
        return
    groups = {}
    for seq in _seqs(main):
        matched = "static-best15" if seq == "c15" else "static-best50"
        other = "static-best50" if seq == "c15" else "static-best15"
        ent = [(lab, stats_of(main, seq, lab)) for lab in ("static15", "static50", "staticH", "random")]
        if bestdf is not None:
            ent += [(lab, stats_of(bestdf, seq, lab)) for lab in (matched, other)]
        ent.append((SINS_LABEL, stats_of(main, seq, SINS_LABEL)))
        groups[seq] = ent
        doc.p(f"**{seq}**, test worlds, mean ± 95% CI over replications:")
        doc.table(["system"] + [METRICS[m][0] for m in ("solved", "steps", "collisions", "ratio_shortest")],
                  stats_rows(ent, ("solved", "steps", "collisions", "ratio_shortest")))
        d = dict(ent)
        pairs = [(f"sins - {lab}", d[SINS_LABEL], d.get(lab), f"{seq}|sins-{lab}")
                 for lab in (matched, other, "static15", "static50", "staticH") if d.get(lab) is not None]
        doc.p(f"Paired differences SINS - X on {seq} (estimate [95% CI], verdict for SINS):")
        doc.table(["comparison"] + [METRICS[m][0] for m in VERDICT_METRICS], verdict_rows(pairs, boot))
        v = verdict_of(d[SINS_LABEL], d.get(matched), f"{seq}|sins-{matched}", boot, "steps")
        vs = verdict_of(d[SINS_LABEL], d.get(matched), f"{seq}|sins-{matched}", boot, "solved")
        if v is not None:
            summary.setdefault("sins_vs_static_best", {})[seq] = {
                "sins_steps": float(d[SINS_LABEL]["steps"].mean()), "best_steps": float(d[matched]["steps"].mean()),
                "sins_solved": float(d[SINS_LABEL]["solved"].mean()),
                "best_solved": float(d[matched]["solved"].mean()),
                "steps_diff": v[:3], "steps_verdict": v[3], "solved_diff": vs[:3], "solved_verdict": vs[3]}
    bar_figure(groups, ("solved", "steps", "collisions"), outdir / "static_best.png",
               "Test worlds: SINS (red), static-best (green), the paper's systems")
    doc.p("![static_best.png](static_best.png)")


def section_transfer(doc: Doc, data: dict, meta: dict, boot: dict, outdir: Path, summary: dict) -> None:
    doc.h(2, "3. Transfer of a learned case library")
    main = data.get("beyond_main")
    doc.p("Each replication r of `beyond_learn` lets SINS (default settings) learn a library from nothing on "
          "200 *training* worlds (stream `beyond-training`) at 15% or 50% clutter; test replication r then starts "
          "from library r on the test worlds: **frozen** (`sins.learning=false`: retrieve and adapt only) or "
          "**warm** (`sins.initial_cases=...` with learning on), compared with **scratch** (an empty library, "
          "the beyond_main SINS run, on the same worlds and noise).")
    if main is None:
        return
    groups = {}
    for seq in _seqs(main):
        ent = [("scratch", stats_of(main, seq, SINS_LABEL))]
        for name in TRANSFER_ORDER[1:]:
            df = data.get(f"beyond_{name}")
            ent.append((name.replace("_", "-"), stats_of(df, seq, SINS_LABEL) if df is not None else None))
        groups[seq] = ent
        doc.p(f"**test {seq}**, mean ± 95% CI over replications:")
        doc.table(["library"] + [METRICS[m][0] for m in ("solved", "steps", "collisions", "ratio_shortest")],
                  stats_rows(ent, ("solved", "steps", "collisions", "ratio_shortest")))
        base = ent[0][1]
        pairs = [(f"{lab} - scratch", s, base, f"{seq}|{lab}-scratch") for lab, s in ent[1:] if s is not None]
        doc.p(f"Paired differences X - scratch on {seq} (verdict for X):")
        doc.table(["comparison"] + [METRICS[m][0] for m in VERDICT_METRICS], verdict_rows(pairs, boot))
        for lab, s in ent[1:]:
            if s is not None and base is not None:
                c = compare(s, base, f"{seq}|{lab}-scratch", boot, ("steps", "solved"))
                summary.setdefault("transfer", {})[f"{seq}/{lab}"] = {
                    "steps": float(s["steps"].mean()), "scratch_steps": float(base["steps"].mean()),
                    "steps_diff": c["steps"][:3], "steps_verdict": c["steps"][3],
                    "solved": float(s["solved"].mean()), "solved_verdict": c["solved"][3]}
    bar_figure(groups, ("solved", "steps", "collisions"), outdir / "transfer.png",
               "Transfer: libraries learned on training worlds at 15% / 50%, frozen or warm")
    doc.p("![transfer.png](transfer.png)")


def section_ablations(doc: Doc, data: dict, meta: dict, boot: dict, outdir: Path, summary: dict) -> None:
    doc.h(2, "4. Ablations")
    main = data.get("beyond_main")
    abl = meta.get("ablations", {})
    doc.p("SINS at its default settings (max-cases 20, max-size 15, control-interval 4, lambda 0.9, rho text "
          "reading) against one change at a time, on the same test worlds:")
    doc.table(["variant", "overrides", "what it is"],
              [[k, " ".join(f"`{o}`" for o in v["overrides"]), v["what"]] for k, v in abl.items()])
    if main is None:
        return
    items = []
    for seq in _seqs(main):
        base = stats_of(main, seq, SINS_LABEL)
        ent = [("default", base)]
        for name in abl:
            df = data.get(f"beyond_ablate_{name}")
            ent.append((name, stats_of(df, seq, SINS_LABEL) if df is not None else None))
        doc.p(f"**{seq}**, mean ± 95% CI over replications:")
        doc.table(["variant"] + [METRICS[m][0] for m in ("solved", "steps", "collisions", "ratio_shortest")],
                  stats_rows(ent, ("solved", "steps", "collisions", "ratio_shortest")))
        pairs = [(f"{lab} - default", s, base, f"{seq}|{lab}-default") for lab, s in ent[1:] if s is not None]
        doc.p(f"Paired differences variant - default on {seq} (verdict for the variant):")
        doc.table(["comparison"] + [METRICS[m][0] for m in VERDICT_METRICS], verdict_rows(pairs, boot))
        for lab, s in ent[1:]:
            if s is not None and base is not None:
                c = compare(s, base, f"{seq}|{lab}-default", boot, ("steps", "solved"))
                items.append((f"{seq} {lab}", c["steps"]))
                summary.setdefault("ablations", {})[f"{seq}/{lab}"] = {
                    "steps": float(s["steps"].mean()), "default_steps": float(base["steps"].mean()),
                    "steps_diff": c["steps"][:3], "steps_verdict": c["steps"][3],
                    "solved": float(s["solved"].mean()), "solved_verdict": c["solved"][3]}
    if items:
        forest_figure(items, outdir / "ablations.png", "steps: variant - default (95% CI)",
                      "Ablations (green: fewer steps, red: more)")
        doc.p("![ablations.png](ablations.png)")


def section_unseen(doc: Doc, data: dict, meta: dict, boot: dict, outdir: Path, summary: dict) -> None:
    doc.h(2, "5. Unseen worlds")
    doc.p("World families never used by the calibration or the static-best search (own seed streams): "
          + "; ".join(f"`{k.replace('beyond_', '')}`: {v}" for k, v in UNSEEN_TITLES.items())
          + ". Static-best15 and static-best50 keep the parameters found for 15% and 50% default worlds.")
    groups = {}
    for exp, title in UNSEEN_TITLES.items():
        df = data.get(exp)
        if df is None:
            continue
        bestdf = data.get(f"{exp}_best")
        for seq in _seqs(df):
            ent = [(lab, stats_of(df, seq, lab)) for lab in ("static15", "static50", "staticH", "random")]
            if bestdf is not None:
                ent += [(lab, stats_of(bestdf, seq, lab)) for lab in ("static-best15", "static-best50")]
            ent.append((SINS_LABEL, stats_of(df, seq, SINS_LABEL)))
            fam = exp.replace("beyond_unseen_", "")
            key = seq if fam == seq else f"{fam} {seq}"
            groups[key] = ent
            doc.p(f"**{title}, {seq}**, mean ± 95% CI over replications:")
            doc.table(["system"] + [METRICS[m][0] for m in ("solved", "steps", "collisions", "ratio_shortest")],
                      stats_rows(ent, ("solved", "steps", "collisions", "ratio_shortest")))
            d = dict(ent)
            pairs = [(f"sins - {lab}", d[SINS_LABEL], s, f"{exp}|{seq}|sins-{lab}") for lab, s in ent
                     if lab != SINS_LABEL and s is not None and d.get(SINS_LABEL) is not None]
            doc.p("Paired differences SINS - X (verdict for SINS):")
            doc.table(["comparison"] + [METRICS[m][0] for m in VERDICT_METRICS], verdict_rows(pairs, boot))
            if d.get(SINS_LABEL) is not None:
                best_static = min(((lab, s) for lab, s in ent if lab != SINS_LABEL and lab != "random" and s is not None),
                                  key=lambda t: t[1]["steps"].mean(), default=None)
                if best_static is not None:
                    c = compare(d[SINS_LABEL], best_static[1], f"{exp}|{seq}|sins-{best_static[0]}", boot,
                                ("steps", "solved"))
                    summary.setdefault("unseen", {})[key] = {
                        "sins_steps": float(d[SINS_LABEL]["steps"].mean()),
                        "sins_solved": float(d[SINS_LABEL]["solved"].mean()),
                        "best_fixed": best_static[0], "best_fixed_steps": float(best_static[1]["steps"].mean()),
                        "best_fixed_solved": float(best_static[1]["solved"].mean()),
                        "steps_diff": c["steps"][:3], "steps_verdict": c["steps"][3],
                        "solved_verdict": c["solved"][3]}
    if groups:
        bar_figure(groups, ("solved", "steps"), outdir / "unseen.png", "Unseen worlds")
        doc.p("![unseen.png](unseen.png)")


def build_report(results_dir, reports_dir, meta: dict | None = None) -> Path:
    """Write <reports_dir>/beyond/report.md (+ PNG figures, summary.json); returns the report's path."""
    results_dir = Path(results_dir)
    if meta is None:
        path = results_dir / "beyond" / "meta.json"
        meta = json.loads(path.read_text()) if path.is_file() else {}
    boot = meta.get("bootstrap") or {"resamples": 2000, "seed": 1993}
    outdir = Path(reports_dir) / "beyond"
    outdir.mkdir(parents=True, exist_ok=True)
    data = load(results_dir)
    main = data.get("beyond_main")
    reps = int(main["replication"].nunique()) if main is not None else 0
    worlds = int(main.groupby(["sequence", "replication"]).size().max() / main["point"].nunique()) \
        if main is not None else 0
    summary: dict = {"replications": reps, "worlds_per_sequence": worlds}
    doc = Doc()
    doc.h(1, "Beyond the paper")
    doc.p("Generated by `python -m pipelines.beyond` (`pipelines/beyond.py`, `sins_cli/beyond_report.py`; "
          "method in `docs/beyond.md`) from the results alone. "
          f"{reps} replications x {worlds} worlds per clutter and system; within a replication all systems see "
          "the same worlds. Cells are means over replications ± the half-width of a 95% Student-t CI. "
          "A comparison A - B is the mean over replications of the per-replication difference, with a paired "
          f"percentile bootstrap 95% CI over replications ({boot['resamples']} resamples, seed {boot['seed']} "
          "+ crc32 of the comparison's label); verdict **better** / **worse** when the CI excludes 0 on the "
          "favourable / unfavourable side for A (more solved, fewer steps or collisions, a ratio nearer 1), "
          "else **no clear difference**. Steps count an unsolved world as max_steps (the paper's estimator); "
          "path ratios are over solved worlds (actual/shortest over solved, solvable worlds), so a system "
          "that solves only the easy worlds can show a better ratio.")
    if 0 < reps < FEW_REPLICATIONS:
        doc.p(f"**Only {reps} replications**: the bootstrap over replications is coarse below "
              f"{FEW_REPLICATIONS} (with 2 there are 3 distinct resamples), so read the verdicts as indicative.")
    section_shortest(doc, results_dir, data, meta, outdir, summary)
    section_static_best(doc, data, meta, boot, outdir, summary)
    section_transfer(doc, data, meta, boot, outdir, summary)
    section_ablations(doc, data, meta, boot, outdir, summary)
    section_unseen(doc, data, meta, boot, outdir, summary)
    path = outdir / "report.md"
    path.write_text(doc.text())
    (outdir / "summary.json").write_text(json.dumps(summary, indent=1, sort_keys=True, default=float) + "\n")
    return path
