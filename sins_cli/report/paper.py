"""The report: the paper's tables, figures and claims, regenerated from the results alone.

``build_report(results_dir, experiments, name)`` reads only the Parquet results
and their manifests (``sins_cli.run.store``) plus the paper's Tables 2-3
(``sins_cli/data/paper_tables.csv``) and writes ``reports/<name>/``:

- ``report.md`` and ``report.html`` (self-contained: figures embedded as PNG);
- ``figures/<fig>.png`` and ``.svg``;
- ``tables/*.csv``: Tables 2-3, every experiment's final estimators, the claims,
  the tasks and their config hashes.

Everything is byte-stable for the same results: no current time (the date shown
is the newest manifest's), sorted iteration, a seeded bootstrap
(``sins_cli.analysis.claims``) and ``plots.save_figure``. An experiment named
``set1__<swept key>-<value>`` (a sweep point) is reported as set 1, and so on; other
experiments get their final-estimator table and cumulative curves.
"""

from __future__ import annotations

import base64
import datetime as _dt
import hashlib
import html
import io
import json
import math
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
from matplotlib.ticker import MaxNLocator

from sins_cli.analysis import claims as C
from sins_cli.analysis.estimators import ESTIMATORS, LABELS, cumulative, mean_ci, per_replication, ratio_over, t_quantile
from sins_cli.report.figures import draw_world_on, plt, save_figure
from sins_cli.run.store import experiment_dir, load_manifest, read_metrics
from sins_cli.model.simulate import world_of_seed

ROLES = ("set1", "set2", "set3", "set4")
PAPER_SYSTEMS = ("static15", "static50", "staticH", "random", "sins")
PARAM_NAMES = ("obstacle_gain", "goal_gain", "noise_gain", "noise_persistence")
COLORS = {"static15": "tab:blue", "static50": "tab:orange", "staticH": "tab:green", "random": "tab:gray",
          "sins": "tab:red"}
PARAM_COLORS = {"obstacle_gain": "tab:purple", "goal_gain": "tab:green", "noise_gain": "tab:orange",
                "noise_persistence": "tab:brown"}
DECIMALS = {"percent_solved": 1, "avg_steps": 1, "avg_distance": 1, "avg_actual_optimal": 2,
            "avg_virtual_collisions": 2, "avg_time_ms": 3}
SHORT = {"percent_solved": "solved %", "avg_steps": "steps", "avg_distance": "distance",
         "avg_actual_optimal": "actual/optimal", "avg_virtual_collisions": "virtual collisions",
         "avg_time_ms": "time, ms"}
CALIBRATION_DOC = "../../docs/calibration.md"
DECISIONS_DOC = "../../docs/decisions.md"


# --- loading ---------------------------------------------------------------------------------------

def role_of(experiment: str) -> str:
    """set1-set4 for an experiment of that grid (also a sweep point: 'set2__max_cases-30'), else ''."""
    base = re.split(r"__|\[", str(experiment), maxsplit=1)[0]
    return base if base in ROLES else ""


@dataclass
class Results:
    """The result rows and manifests of the experiments of one report."""

    results_dir: Path
    experiments: list
    frames: dict = field(default_factory=dict)
    manifests: dict = field(default_factory=dict)

    def present(self) -> list:
        return [e for e in self.experiments if len(self.frames.get(e, ())) > 0]

    def by_role(self) -> dict:
        """role -> rows of the first experiment of that role with results."""
        out = {}
        for e in self.present():
            r = role_of(e)
            if r and r not in out:
                out[r] = self.frames[e]
        return out

    def experiment_of(self, role: str) -> str | None:
        for e in self.present():
            if role_of(e) == role:
                return e
        return None


def load_results(results_dir, experiments) -> Results:
    res = Results(Path(results_dir), [str(e) for e in experiments])
    for e in res.experiments:
        res.manifests[e] = load_manifest(results_dir, e)
        res.frames[e] = read_metrics(results_dir, e)
    return res


def paper_tables() -> pd.DataFrame:
    """The paper's Tables 2 and 3 (long form: table, clutter, estimator, one column per system)."""
    text = (resources.files("sins_cli") / "data" / "paper_tables.csv").read_text()
    return pd.read_csv(io.StringIO(text))


# --- ordering and labels ---------------------------------------------------------------------------

def point_key(point: str):
    """Baselines in the paper's order, then SINS points by (max_cases, max_size, control_interval)."""
    point = str(point)
    if point in PAPER_SYSTEMS[:4]:
        return (0, PAPER_SYSTEMS.index(point), 0, 0, 0, point)
    m = C.SINS_POINT.match(point)
    if m:
        return (1, 0, int(m["mc"]), int(m["ms"]), int(m["ci"]), point)
    return (2, 0, 0, 0, 0, point)


def sorted_points(df: pd.DataFrame) -> list:
    return sorted(df["point"].unique(), key=point_key) if len(df) else []


def safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", str(name)).strip("_") or "x"


def fmt(value, estimator: str | None = None, decimals: int | None = None) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    d = decimals if decimals is not None else DECIMALS.get(estimator, 2)
    return f"{value:.{d}f}"


def fmt_ci(mean: float, half: float, estimator: str) -> str:
    if half is None or (isinstance(half, float) and math.isnan(half)):
        return fmt(mean, estimator)
    return f"{fmt(mean, estimator)} ± {fmt(half, estimator)}"


# --- the document model (one source, two renderings) ---------------------------------------------

_INLINE = re.compile(r"`([^`]+)`|\*\*([^*]+)\*\*|\*([^*]+)\*|\[([^\]]+)\]\(([^)]+)\)")


def _inline_html(text: str) -> str:
    out, pos = [], 0
    for m in _INLINE.finditer(text):
        out.append(html.escape(text[pos:m.start()]))
        if m.group(1) is not None:
            out.append(f"<code>{html.escape(m.group(1))}</code>")
        elif m.group(2) is not None:
            out.append(f"<strong>{html.escape(m.group(2))}</strong>")
        elif m.group(3) is not None:
            out.append(f"<em>{html.escape(m.group(3))}</em>")
        else:
            out.append(f'<a href="{html.escape(m.group(5), quote=True)}">{html.escape(m.group(4))}</a>')
        pos = m.end()
    out.append(html.escape(text[pos:]))
    return "".join(out)


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


class Doc:
    """Headings, paragraphs, lists, tables and figures, rendered as Markdown and as HTML."""

    def __init__(self, title: str):
        self.title = title
        self.blocks: list = []

    def h(self, level: int, text: str) -> None:
        self.blocks.append(("h", level, text))

    def p(self, text: str) -> None:
        self.blocks.append(("p", text))

    def ul(self, items) -> None:
        self.blocks.append(("ul", list(items)))

    def table(self, header, rows, right=None) -> None:
        """right: the indices of right-aligned (numeric) columns."""
        self.blocks.append(("table", list(header), [list(r) for r in rows], set(right or ())))

    def figure(self, stem: str, caption: str) -> None:
        self.blocks.append(("figure", stem, caption))

    def markdown(self) -> str:
        out = [f"# {self.title}", ""]
        for b in self.blocks:
            if b[0] == "h":
                out += ["#" * b[1] + " " + b[2], ""]
            elif b[0] == "p":
                out += [b[1], ""]
            elif b[0] == "ul":
                out += [f"- {i}" for i in b[1]] + [""]
            elif b[0] == "table":
                _, header, rows, right = b
                cell = lambda v: str(v).replace("|", "\\|").replace("\n", " ")  # noqa: E731
                out.append("| " + " | ".join(cell(h) for h in header) + " |")
                out.append("|" + "|".join("---:" if i in right else "---" for i in range(len(header))) + "|")
                out += ["| " + " | ".join(cell(v) for v in r) + " |" for r in rows]
                out.append("")
            elif b[0] == "figure":
                _, stem, caption = b
                out += [f"![{stem}](figures/{stem}.png)", "",
                        f"*{caption}* ([SVG](figures/{stem}.svg))", ""]
        return "\n".join(out).rstrip() + "\n"

    def html(self, figures_dir: Path) -> str:
        body = [f"<h1>{html.escape(self.title)}</h1>"]
        for b in self.blocks:
            if b[0] == "h":
                body.append(f'<h{b[1]} id="{_slug(b[2])}">{_inline_html(b[2])}</h{b[1]}>')
            elif b[0] == "p":
                body.append(f"<p>{_inline_html(b[1])}</p>")
            elif b[0] == "ul":
                body.append("<ul>" + "".join(f"<li>{_inline_html(i)}</li>" for i in b[1]) + "</ul>")
            elif b[0] == "table":
                _, header, rows, right = b
                cls = lambda i: ' class="num"' if i in right else ""  # noqa: E731
                head = "".join(f"<th{cls(i)}>{_inline_html(str(h))}</th>" for i, h in enumerate(header))
                trs = "".join("<tr>" + "".join(f"<td{cls(i)}>{_inline_html(str(v))}</td>" for i, v in enumerate(r))
                              + "</tr>" for r in rows)
                body.append(f'<div class="tw"><table><thead><tr>{head}</tr></thead><tbody>{trs}</tbody></table></div>')
            elif b[0] == "figure":
                _, stem, caption = b
                data = base64.b64encode((figures_dir / f"{stem}.png").read_bytes()).decode("ascii")
                body.append(f'<figure id="{_slug(stem)}"><img alt="{html.escape(stem, quote=True)}" '
                            f'src="data:image/png;base64,{data}"><figcaption>{_inline_html(caption)}</figcaption>'
                            "</figure>")
        style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;line-height:1.4;"
                 "color:#222}table{border-collapse:collapse;font-size:0.85em;margin:0.5em 0}"
                 "th,td{border:1px solid #bbb;padding:0.2em 0.45em;vertical-align:top}th{background:#eee}"
                 ".num{text-align:right;white-space:nowrap}.tw{overflow-x:auto}img{max-width:100%}"
                 "figure{margin:1em 0}figcaption{font-style:italic;font-size:0.9em}code{background:#f3f3f3}")
        return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
                f"<title>{html.escape(self.title)}</title>\n<style>{style}</style>\n</head>\n<body>\n"
                + "\n".join(body) + "\n</body>\n</html>\n")


# --- provenance ------------------------------------------------------------------------------------

def config_digest(manifest: dict) -> str:
    """One hash of every task's config hash (sha256 of the sorted 'task config_hash' lines)."""
    lines = sorted(f"{k} {v.get('config_hash', '')}" for k, v in manifest.get("tasks", {}).items())
    return hashlib.sha256("\n".join(lines).encode("utf-8")).hexdigest()[:16]


def _created(manifest: dict):
    text = manifest.get("provenance", {}).get("created")
    if not text:
        return None
    try:
        return _dt.datetime.fromisoformat(str(text))
    except ValueError:
        return None


def report_date(res: Results) -> str:
    """The newest provenance date of the report's manifests (never the current time)."""
    dates = [d for d in (_created(res.manifests[e]) for e in res.present()) if d is not None]
    return max(dates).isoformat() if dates else "unknown"


def worlds_per_sequence(df: pd.DataFrame) -> str:
    counts = df.groupby(["sequence", "point", "replication"], sort=True)["world_index"].nunique()
    parts = []
    for seq, g in counts.groupby(level="sequence", sort=True):
        lo, hi = int(g.min()), int(g.max())
        parts.append(f"{seq}: {lo}" if lo == hi else f"{seq}: {lo}-{hi}")
    return ", ".join(parts)


def provenance_section(doc: Doc, res: Results) -> None:
    """The header: git commit, config hashes, seed, replications, worlds, date, package versions."""
    rows, packages = [], {}
    for e in res.experiments:
        m = res.manifests.get(e, {})
        df = res.frames.get(e, pd.DataFrame())
        if len(df) == 0:
            rows.append([e, "not run", "", "", "", "", "", ""])
            continue
        prov = m.get("provenance", {})
        git = prov.get("git", {})
        commit = str(git.get("commit", "unknown"))[:12]
        dirty = {True: " (dirty)", False: "", None: " (dirty: unknown)"}.get(git.get("dirty"), "")
        reps = df.groupby("point")["replication"].nunique()
        rep_text = str(int(reps.max())) if reps.min() == reps.max() else f"{int(reps.min())}-{int(reps.max())}"
        rows.append([e, str(len(m.get("tasks", {}))), f"`{config_digest(m)}`", commit + dirty,
                     str(prov.get("seed", "unknown")), rep_text, worlds_per_sequence(df),
                     str(prov.get("created", "unknown"))])
        pk = prov.get("packages", {})
        if pk:
            packages.setdefault(json.dumps(pk, sort_keys=True), []).append(e)
    doc.p(f"Results of {', '.join(res.experiments)}; report date {report_date(res)} (the newest run's date). "
          "Generated from the Parquet results and their manifests alone.")
    doc.table(["experiment", "tasks", "config hash (all tasks)", "git commit", "root seed", "replications",
               "worlds per sequence", "created"], rows, right={1, 4, 5})
    for pk, exps in sorted(packages.items()):
        versions = ", ".join(f"{k} {v}" for k, v in sorted(json.loads(pk).items()))
        doc.p(f"Package versions ({', '.join(exps)}): {versions}.")
    doc.p("The config hash digests every task's own config hash (listed in `tables/tasks_<experiment>.csv`).")


def write_task_tables(res: Results, tables: Path) -> None:
    for e in res.present():
        rows = [{"task": k, **{f: v.get(f) for f in ("system", "point", "sequence", "replication", "rows",
                                                     "config_hash")}}
                for k, v in sorted(res.manifests[e].get("tasks", {}).items())]
        _csv(pd.DataFrame(rows), tables / f"tasks_{safe_name(e)}.csv")


def _csv(df: pd.DataFrame, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(df.to_csv(index=False, float_format="%.10g", lineterminator="\n"))


# --- Tables 2 and 3 ----------------------------------------------------------------------------------

def set1_systems(df: pd.DataFrame) -> dict:
    """The paper's five system names -> the set-1 point that plays each (sins: its one SINS point)."""
    out = {s: s for s in PAPER_SYSTEMS[:4] if s in set(df["point"])}
    pts = C.sins_points(df)
    if pts:
        out["sins"] = pts[0]
    return out


def paper_table(df: pd.DataFrame, clutter: float, table_no: int) -> pd.DataFrame:
    """Table 2 (15%) or Table 3 (50%): each estimator x system, our mean and 95% CI over replications
    (``mean_ci`` of ``per_replication``) beside the paper's value."""
    paper = paper_tables()
    paper = paper[paper["table"] == table_no].set_index("estimator")
    seq = C.sequence_of(df, clutter)
    systems = set1_systems(df)
    reps = per_replication(df[df["sequence"] == seq], keys=("point",))
    rows = []
    for est in ESTIMATORS:
        for name in PAPER_SYSTEMS:
            point = systems.get(name)
            g = reps[reps["point"] == point] if point is not None else reps.iloc[0:0]
            m, h = mean_ci(g[est]) if len(g) else (float("nan"), float("nan"))
            rows.append({"table": table_no, "clutter": clutter, "sequence": seq, "estimator": est, "system": name,
                         "point": point or "", "replications": int(len(g)), "mean": m, "ci95": h,
                         "paper": float(paper.loc[est, name]) if est in paper.index else float("nan")})
    return pd.DataFrame(rows)


def paper_table_section(doc: Doc, table: pd.DataFrame, table_no: int, clutter: float) -> None:
    header = ["estimator"]
    for s in PAPER_SYSTEMS:
        header += [f"{s} (ours)", f"{s} (paper)"]
    rows = []
    for est in ESTIMATORS:
        row = [LABELS[est]]
        for s in PAPER_SYSTEMS:
            r = table[(table["estimator"] == est) & (table["system"] == s)].iloc[0]
            row += [fmt_ci(r["mean"], r["ci95"], est), "n/a" if math.isnan(r["paper"]) else f"{r['paper']:g}"]
        rows.append(row)
    n = int(table["replications"].max())
    sins_point = table[table["system"] == "sins"]["point"].iloc[0] or "missing"
    doc.h(3, f"Table {table_no}: final performance at {clutter:.0%} clutter")
    doc.table(header, rows, right=set(range(1, len(header))))
    doc.p(f"Ours: mean ± 95% CI half-width (Student's t) over {n} replication(s) of each estimator over the whole "
          f"sequence; the paper ran one replication. SINS is `{sins_point}`. Times are this machine's wall time "
          "per world, not comparable with the paper's.")


# --- final tables of every experiment ---------------------------------------------------------------

def final_estimators(df: pd.DataFrame) -> pd.DataFrame:
    """Per (sequence, point): each estimator's mean and 95% CI over replications."""
    reps = per_replication(df, keys=("sequence", "point"))
    rows = []
    for (seq, point), g in reps.groupby(["sequence", "point"], sort=True):
        row = {"sequence": seq, "point": point, "replications": int(len(g))}
        for e in ESTIMATORS:
            row[e], row[e + "_ci95"] = mean_ci(g[e])
        rows.append(row)
    out = pd.DataFrame(rows)
    out["_k"] = out["point"].map(point_key)
    return out.sort_values(["sequence", "_k"]).drop(columns="_k").reset_index(drop=True)


def final_table_section(doc: Doc, experiment: str, table: pd.DataFrame) -> None:
    header = ["sequence", "point", "reps"] + [SHORT[e] for e in ESTIMATORS]
    rows = [[r["sequence"], r["point"], r["replications"]] + [fmt_ci(r[e], r[e + "_ci95"], e) for e in ESTIMATORS]
            for _, r in table.iterrows()]
    doc.h(3, f"{experiment}: final estimators")
    doc.table(header, rows, right=set(range(2, len(header))))


# --- curves --------------------------------------------------------------------------------------------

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
    """Replication x world cumulative curves, averaged over ``points`` within each replication."""
    g = cum[(cum["sequence"] == sequence) & cum["point"].isin(list(points))]
    return g.pivot_table(index="replication", columns="world_index", values="value", aggfunc="mean",
                         dropna=False).sort_index().sort_index(axis=1)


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


def _sins_colors(points) -> dict:
    cmap = plt.get_cmap("viridis")
    n = max(1, len(points) - 1)
    return {p: cmap(0.05 + 0.8 * i / n) for i, p in enumerate(points)}


@dataclass
class Figure:
    stem: str
    caption: str


def _save(fig, figures: Path, stem: str) -> None:
    """SVG then PNG; the layout computed for the first is kept for the second (half the layout time)."""
    save_figure(fig, figures / f"{stem}.svg")
    fig.set_layout_engine("none")
    save_figure(fig, figures / f"{stem}.png")


def fig6(df: pd.DataFrame, sequence: str, figures: Path, stem: str) -> Figure:
    """Figure 6: cumulative average of each of the six estimators over the world sequence, five systems
    (mean over replications, 95% CI band)."""
    systems = set1_systems(df)
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5), layout="constrained")
    for ax, est in zip(axes.flat, ESTIMATORS):
        cum = cumulative(df[df["sequence"] == sequence], est)
        for name in PAPER_SYSTEMS:
            if name in systems:
                plot_band(ax, curves(cum, sequence, [systems[name]]), name, COLORS[name])
        _style(ax, est)
    axes.flat[0].legend(fontsize=7)
    clutter = float(df[df["sequence"] == sequence]["clutter"].iloc[0])
    fig.suptitle(f"Cumulative performance on {clutter:.0%} cluttered worlds (set 1, {sequence})", fontsize=10)
    _save(fig, figures, stem)
    return Figure(stem, f"Figure 6 ({clutter:.0%} clutter): cumulative average of each estimator over the "
                        f"{sequence} sequence for the five systems; line = mean over replications, band = 95% CI.")


def _baselines(ax, df: pd.DataFrame, sequence: str, est: str, cum: pd.DataFrame | None = None) -> None:
    """The four baselines: as cumulative curves (cum given) or as horizontal lines of their final value."""
    for name in PAPER_SYSTEMS[:4]:
        if name not in set(df["point"]):
            continue
        if cum is not None:
            plot_band(ax, curves(cum, sequence, [name]), name, COLORS[name], ls="--", lw=1.0, shade=False)
        else:
            reps = per_replication(df[(df["sequence"] == sequence) & (df["point"] == name)], keys=("point",))
            m, _ = mean_ci(reps[est])
            ax.axhline(m, color=COLORS[name], ls="--", lw=1.0, label=name)


def _final_by(df: pd.DataFrame, sequence: str, points, est: str):
    """mean and CI over replications of an estimator averaged over ``points`` per replication."""
    reps = per_replication(df[(df["sequence"] == sequence) & df["point"].isin(list(points))], keys=("point",))
    per_rep = reps.groupby("replication", sort=True)[est].mean()
    return mean_ci(per_rep)


def fig_set2(df: pd.DataFrame, sequence: str, figures: Path, stem: str, number: int) -> Figure:
    """Figures 7 (15%) and 8 (50%): effect of max-cases and max-size on average steps and average virtual
    collisions. Top: final value vs max_size, one line per max_cases (95% CI error bars), baselines dashed;
    middle: cumulative curves per max_cases (averaged over max_size); bottom: per max_size (over max_cases)."""
    grid = C.sins_grid(df)
    mcs = sorted({g[0] for g in grid.values()})
    mss = sorted({g[1] for g in grid.values()})
    ests = ("avg_steps", "avg_virtual_collisions")
    fig, axes = plt.subplots(3, 2, figsize=(11, 12), layout="constrained")
    mc_col = _sins_colors([f"mc{m}" for m in mcs])
    ms_col = _sins_colors([f"ms{m}" for m in mss])
    for j, est in enumerate(ests):
        ax = axes[0, j]
        spacing = float(np.min(np.diff(mss))) if len(mss) > 1 else 1.0
        for i, mc in enumerate(mcs):
            xs, ms_, hs = [], [], []
            dodge = 0.08 * spacing * (i - (len(mcs) - 1) / 2)  # side by side, so the error bars stay apart
            for ms in mss:
                pts = [p for p, g in grid.items() if g[0] == mc and g[1] == ms]
                if pts:
                    m, h = _final_by(df, sequence, pts, est)
                    xs.append(ms + dodge)
                    ms_.append(m)
                    hs.append(0.0 if math.isnan(h) else h)
            ax.errorbar(xs, ms_, yerr=hs, marker="o", ms=4, capsize=3, color=mc_col[f"mc{mc}"],
                        label=f"max-cases {mc}")
        _baselines(ax, df, sequence, est)
        _style(ax, est, xlabel="max-size")
        ax.set_xticks(mss)
        ax.set_title(f"final {LABELS[est].lower()}", fontsize=9)
        cum = cumulative(df[df["sequence"] == sequence], est)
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
    _save(fig, figures, stem)
    return Figure(stem, f"Figure {number} ({clutter:.0%} clutter): top, final average steps and virtual collisions "
                        "vs max-size, one line per max-cases (95% CI over replications), baselines dashed; middle "
                        "and bottom, cumulative curves per max-cases and per max-size (mean and 95% CI band).")


def library_growth(df: pd.DataFrame) -> pd.DataFrame:
    """Per (sequence, max_cases, world): the library size after the world and the cumulative case
    creations (replacements included), averaged over max_size and replications."""
    grid = C.sins_grid(df)
    rows = df[df["point"].isin(list(grid))].copy()
    rows["max_cases"] = rows["point"].map(lambda p: grid[p][0])
    rows = rows.sort_values(["sequence", "point", "replication", "world_index"])
    rows["created_cum"] = rows.groupby(["sequence", "point", "replication"])["created"].cumsum()
    return (rows.groupby(["sequence", "max_cases", "world_index"], sort=True)[["n_cases", "created_cum"]]
            .mean().reset_index())


def fig_library_growth(df: pd.DataFrame, figures: Path, stem: str) -> Figure:
    """The library's life in set 2: its size and the cases created so far over the worlds, per max-cases
    (mean over max-size and replications), at each clutter."""
    growth = library_growth(df)
    seqs = [C.sequence_of(df, c) for c in (0.15, 0.5) if np.isclose(df["clutter"], c).any()]
    mcs = sorted(growth["max_cases"].unique())
    colors = _sins_colors([f"mc{m}" for m in mcs])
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
    _save(fig, figures, stem)
    return Figure(stem, "The library's life in set 2: top, the number of cases after each world; bottom, the "
                        "cases created so far (a replacement counts as a creation), one line per max-cases, mean "
                        "over max-size and replications. A library that is full early and never changes cannot "
                        "show the slower learning of large libraries that Figures 7-8 describe.")


def fig9(df: pd.DataFrame, figures: Path, stem: str) -> Figure:
    """Figure 9: effect of control-interval on 50% cluttered worlds (max-cases 20, max-size 15): cumulative
    curves per control interval (top) and final values per control interval (bottom)."""
    grid = C.sins_grid(df)
    seq = C.sequence_of(df, 0.5)
    by_ci = sorted(grid.items(), key=lambda kv: kv[1][2])
    colors = _sins_colors([p for p, _ in by_ci])
    ests = ("percent_solved", "avg_steps", "avg_virtual_collisions")
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5), layout="constrained")
    for j, est in enumerate(ests):
        cum = cumulative(df[df["sequence"] == seq], est)
        for p, g in by_ci:
            plot_band(axes[0, j], curves(cum, seq, [p]), f"control-interval {g[2]}", colors[p])
        _baselines(axes[0, j], df, seq, est, cum)
        _style(axes[0, j], est)
    for j, est in enumerate(("percent_solved", "avg_steps", "avg_time_ms")):
        ax = axes[1, j]
        cis, ms_, hs = [], [], []
        for p, g in by_ci:
            m, h = _final_by(df, seq, [p], est)
            cis.append(g[2])
            ms_.append(m)
            hs.append(0.0 if math.isnan(h) else h)
        ax.errorbar(cis, ms_, yerr=hs, marker="o", capsize=3, color="tab:red", label="sins")
        _baselines(ax, df, seq, est)
        _style(ax, est, xlabel="control-interval")
        ax.set_xticks(cis)
        ax.set_title(f"final {LABELS[est].lower()}", fontsize=9)
    axes[0, 0].legend(fontsize=7)
    axes[1, 0].legend(fontsize=7)
    fig.suptitle(f"Effect of control-interval on 50% cluttered worlds (set 3, {seq})", fontsize=10)
    _save(fig, figures, stem)
    return Figure(stem, "Figure 9: control-interval at 50% clutter. Top, cumulative percent solved, steps and "
                        "virtual collisions per control interval (baselines dashed); bottom, final percent solved, "
                        "steps and time per control interval (95% CI over replications).")


def fig10(df: pd.DataFrame, figures: Path, stem: str) -> Figure:
    """Figure 10: a sudden change in clutter (15% then 50% after the switch world): cumulative average steps
    and virtual collisions (and percent solved) over the whole sequence, SINS configs and baselines."""
    seq = sorted(df["sequence"].unique())[0]
    d = df[df["sequence"] == seq]
    sw = C.switch_index(d)
    pts = C.sins_points(d)
    colors = _sins_colors(pts)
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.5), layout="constrained")
    for ax, est in zip(axes, ("avg_steps", "avg_virtual_collisions", "percent_solved")):
        cum = cumulative(d, est)
        for p in pts:
            plot_band(ax, curves(cum, seq, [p]), p, colors[p])
        _baselines(ax, d, seq, est, cum)
        ax.axvline(sw + 0.5, color="black", lw=0.8, ls=":")
        _style(ax, est)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"Effect of a sudden change in clutter after world {sw} (set 4, {seq})", fontsize=10)
    _save(fig, figures, stem)
    return Figure(stem, f"Figure 10: cumulative averages over the {seq} sequence; the dotted line marks the switch "
                        f"from 15% to 50% clutter after world {sw}; SINS configurations solid, baselines dashed "
                        "(mean and 95% CI band over replications).")


def fig_cumulative(df: pd.DataFrame, experiment: str, sequence: str, figures: Path, stem: str) -> Figure:
    """Cumulative curves of the six estimators of every point of an experiment without a paper figure."""
    pts = sorted_points(df[df["sequence"] == sequence])
    sins_col = _sins_colors([p for p in pts if p not in COLORS])
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5), layout="constrained")
    for ax, est in zip(axes.flat, ESTIMATORS):
        cum = cumulative(df[df["sequence"] == sequence], est)
        for p in pts:
            plot_band(ax, curves(cum, sequence, [p]), p, COLORS.get(p, sins_col.get(p)))
        _style(ax, est)
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(f"{experiment}, {sequence}: cumulative estimators", fontsize=10)
    _save(fig, figures, stem)
    return Figure(stem, f"{experiment}, sequence {sequence}: cumulative average of each estimator per point "
                        "(mean and 95% CI band over replications).")


# --- sample runs (Figures 2 and 5) ---------------------------------------------------------------------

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
        path = res.results_dir / "traces" / f"experiment={exp}" / t["file"]
        if name is None or not path.is_file():
            continue
        found.setdefault((t["sequence"], int(t["replication"])), {})[name] = (
            pq.read_table(path).to_pandas(), experiment_dir(res.results_dir, exp) / t["file"])
    c50 = C.sequence_of(df, 0.5) if (np.isclose(df["clutter"], 0.5)).any() else None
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


def fig_sample(run: SampleRun, names, layout, figures: Path, stem: str, caption: str) -> Figure:
    rows, cols = layout
    fig = plt.figure(figsize=(4.6 * cols, 6.0 * rows), layout="constrained")
    gs = fig.add_gridspec(rows, cols)
    for i, name in enumerate(names):
        _run_panel(fig, gs[i // cols, i % cols], run, name)
    handles, labels = fig.axes[1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=7, frameon=False)
    fig.suptitle(f"set 1, {run.sequence}, replication {run.replication}, world {run.world_index}", fontsize=9)
    _save(fig, figures, stem)
    return Figure(stem, caption)


def sample_figures(res: Results, figures: Path) -> list:
    """Figures 2 (staticH vs SINS) and 5 (static15, static50, random, SINS) on one traced world."""
    run = sample_run(res)
    if run is None:
        return []
    out = []
    where = f"the {run.sequence} sequence of set 1, replication {run.replication}, world {run.world_index}"
    if all(n in run.traces for n in ("staticH", "sins")):
        out.append(fig_sample(run, ("staticH", "sins"), (1, 2), figures, "fig2_sample_runs",
                              f"Figure 2: staticH (left; SINS's starting parameters) and SINS (right) on {where}; "
                              "under each path, the four schema parameters over time, each normalised to its "
                              "allowed range."))
    names = [n for n in ("static15", "static50", "random", "sins") if n in run.traces]
    if len(names) == 4:
        out.append(fig_sample(run, names, (2, 2), figures, "fig5_sample_runs",
                              f"Figure 5: static15 (top left), static50 (top right), random (bottom left) and SINS "
                              f"(bottom right) on {where}; black box start, white box goal; under each path the "
                              "schema parameters over time (normalised)."))
    return out


# --- claims ---------------------------------------------------------------------------------------------

def claims_section(doc: Doc, res: Results, tables: Path) -> list:
    """The claims table (one row per claim), its comparisons and the verdict summary."""
    claims = C.evaluate(res.by_role())
    doc.h(2, "Claims")
    doc.p("Each claim of the paper is tested on the results (`sins_cli/claims.py`): a seeded paired bootstrap "
          f"({C.BOOTSTRAP_RESAMPLES} resamples) gives a {C.CONFIDENCE:.0%} CI of each difference or ratio, and the "
          "verdict compares the CI with the tolerance. Resampling unit: replications when there are two or more "
          "(same replication = same worlds for every system), else worlds (paired). Estimates are means over "
          "replications; pp = percentage points.")
    summary = verdict_summary(claims, res)
    doc.p(summary)
    rows = [[c.id, c.text, c.experiment, c.quantity, c.test, c.ours or c.note, f"**{c.verdict}**"]
            for c in claims]
    doc.table(["claim", "statement", "experiment", "quantity", "test", "ours: estimate [95% CI]", "verdict"], rows)
    doc.h(3, "Claim comparisons")
    detail = []
    for c in claims:
        if not c.comparisons:
            detail.append([c.id, c.note, "", "", "", "", c.verdict])
        for comp in c.comparisons:
            detail.append([c.id, comp.label, comp.statistic, C.describe(comp).split(": ", 1)[1], comp.criterion,
                           comp.unit, comp.verdict])
    doc.table(["claim", "comparison", "statistic", "estimate [95% CI]", "criterion", "bootstrap over", "verdict"],
              detail)
    notes = [f"{c.id}: {c.note}" for c in claims if c.note and c.comparisons]
    if notes:
        doc.ul(notes)
    found = controls_section(doc, res, tables)
    why_section(doc, claims, found, res)
    _csv(pd.DataFrame([{"claim": c.id, "experiment": c.experiment, "statement": c.text, "quantity": c.quantity,
                        "test": c.test, "ours": c.ours, "verdict": c.verdict, "note": c.note} for c in claims]),
         tables / "claims.csv")
    _csv(pd.DataFrame([{"claim": c.id, "comparison": comp.label, "statistic": comp.statistic,
                        "estimate": comp.estimate, "ci_lo": comp.lo, "ci_hi": comp.hi, "criterion": comp.criterion,
                        "unit": comp.unit, "verdict": comp.verdict} for c in claims for comp in c.comparisons],
                      columns=["claim", "comparison", "statistic", "estimate", "ci_lo", "ci_hi", "criterion", "unit",
                               "verdict"]),
         tables / "claim_comparisons.csv")
    return claims


def controls_section(doc: Doc, res: Results, tables: Path) -> None:
    """The claim tests on controls whose verdict is known by construction (``sins_cli.analysis.controls``)."""
    from sins_cli.analysis import controls as K

    found = K.run_controls(res.by_role())
    doc.h(3, "Controls of the claim tests")
    doc.p("Before a claim's test decides anything it must give the known answer on controls: the same test on the "
          "same result rows with one system's rows replaced by a copy of another's, or changed by a known amount "
          "(`sins_cli/controls.py`). Expected *not holds* means does not hold or inconclusive. "
          + K.summary(found))
    t = K.table(found)
    doc.table(["claim", "control", "expected", "verdict", "passed"], t.to_numpy().tolist())
    _csv(t, tables / "null_controls.csv")
    return found


def why_section(doc: Doc, claims: list, found: list, res: Results) -> None:
    """For each claim that does not hold or is inconclusive: why, from the results (``sins_cli.analysis.evidence``)."""
    from sins_cli.analysis import evidence as E

    items = E.why(claims, found, res.by_role())
    if not items:
        return
    doc.h(3, "Why the claims that do not hold do not")
    doc.p("Computed from the same results: the comparisons that fail, whether the claim's test passed its controls, "
          "and for some claims a measurement that explains the verdict.")
    doc.ul([f"**{cid}** ({verdict}): " + " ".join(lines) for cid, verdict, lines in items])


PLURAL = {C.HOLDS: "hold", C.FAILS: "do not hold", C.INCONCLUSIVE: "inconclusive", C.NOT_RUN: "not run"}


def verdict_summary(claims: list, res: Results) -> str:
    """The verdict counts, from the claims table."""
    counts = C.verdict_counts(claims)
    ids = {v: [c.id for c in claims if c.verdict == v] for v in C.VERDICTS}
    parts = [f"{counts[v]} {v if counts[v] == 1 else PLURAL[v]}"
             + (f" ({', '.join(ids[v])})" if ids[v] else "") for v in C.VERDICTS]
    text = (f"**Verdict summary.** Of the {len(claims)} claims, {parts[0]}, {parts[1]}, {parts[2]} and "
            f"{parts[3]}.")
    reps = [int(df["replication"].nunique()) for df in res.by_role().values()]
    if reps and min(reps) < C.FEW_REPLICATIONS:
        text += (f" With only {min(reps)} replication(s) the bootstrap CIs are coarse (fewer than "
                 f"{C.FEW_REPLICATIONS}); treat the verdicts as provisional.")
    return text


def tolerances_section(doc: Doc) -> None:
    doc.h(3, "Tolerances")
    doc.table(["constant", "value", "reason"],
              [[f"`{k}`", f"{getattr(C, k):g}", v] for k, v in C.REASONS.items()], right={1})


# --- the report --------------------------------------------------------------------------------------------

def build_report(results_dir, experiments, name, reports_dir="reports") -> Path:
    """Write reports/<name>/ (report.md, report.html, figures/, tables/) from the results; returns report.md."""
    res = load_results(results_dir, experiments)
    out = Path(reports_dir) / name
    figures, tables = out / "figures", out / "tables"
    figures.mkdir(parents=True, exist_ok=True)
    tables.mkdir(parents=True, exist_ok=True)
    doc = Doc(f"SINS re-implementation: report {name}")
    doc.p("Ram & Santamaria (1993), *Multistrategy learning in reactive control systems for autonomous robotic "
          "navigation*: the paper's Tables 2-3, Figures 2 and 5-10 and its claims, regenerated from this "
          "project's results.")
    doc.h(2, "Provenance")
    provenance_section(doc, res)
    write_task_tables(res, tables)
    roles = res.by_role()

    claims_section(doc, res, tables)

    if "set1" in roles:
        df = roles["set1"]
        doc.h(2, "Experiment set 1: Tables 2 and 3")
        both = []
        for clutter, no in ((0.15, 2), (0.5, 3)):
            try:
                t = paper_table(df, clutter, no)
            except C.NotRun as exc:
                doc.p(f"Table {no}: {exc}.")
                continue
            both.append(t)
            paper_table_section(doc, t, no, clutter)
            _csv(t, tables / f"table{no}.csv")
    figs = []
    if "set1" in roles:
        df = roles["set1"]
        for clutter, stem in ((0.5, "fig6_c50"), (0.15, "fig6_c15")):
            if np.isclose(df["clutter"], clutter).any():
                figs.append(("set1", fig6(df, C.sequence_of(df, clutter), figures, stem)))
        figs += [("set1", f) for f in sample_figures(res, figures)]
    if "set2" in roles:
        df = roles["set2"]
        if C.sins_grid(df):
            for clutter, stem, no in ((0.15, "fig7_set2_c15", 7), (0.5, "fig8_set2_c50", 8)):
                if np.isclose(df["clutter"], clutter).any():
                    figs.append(("set2", fig_set2(df, C.sequence_of(df, clutter), figures, stem, no)))
            figs.append(("set2", fig_library_growth(df, figures, "library_growth")))
    if "set3" in roles and C.sins_grid(roles["set3"]) and np.isclose(roles["set3"]["clutter"], 0.5).any():
        figs.append(("set3", fig9(roles["set3"], figures, "fig9_set3")))
    if "set4" in roles:
        try:
            figs.append(("set4", fig10(roles["set4"], figures, "fig10_set4")))
        except C.NotRun as exc:
            doc.p(f"Figure 10: {exc}.")
    role_exps = {res.experiment_of(r) for r in roles}
    for e in res.present():
        if e not in role_exps:
            df = res.frames[e]
            for seq in sorted(df["sequence"].unique()):
                figs.append((e, fig_cumulative(df, e, seq, figures, f"cumulative_{safe_name(e)}_{safe_name(seq)}")))

    doc.h(2, "Figures")
    titles = {"set1": "Experiment set 1 (Figures 2, 5, 6)", "set2": "Experiment set 2 (Figures 7, 8)",
              "set3": "Experiment set 3 (Figure 9)", "set4": "Experiment set 4 (Figure 10)"}
    shown = None
    for group, f in figs:
        if group != shown:
            doc.h(3, titles.get(group, group))
            shown = group
        doc.figure(f.stem, f.caption)
    if not figs:
        doc.p("No results to plot.")

    doc.h(2, "Final estimators of every experiment")
    for e in res.experiments:
        if e in res.present():
            t = final_estimators(res.frames[e])
            _csv(t, tables / f"final_{safe_name(e)}.csv")
            final_table_section(doc, e, t)
        else:
            doc.h(3, f"{e}: final estimators")
            doc.p("Not run: no results for this experiment.")

    doc.h(2, "Method")
    doc.p("Estimators (section 3.1): percent solved, average steps, distance, actual/optimal distance (averaged "
          f"over {'all worlds, like the distance' if ratio_over() == 'all' else 'the solved worlds only'}; "
          "`estimators.ratio_over`), virtual collisions and wall time per world, each computed per replication over the whole "
          "world sequence; tables show the mean over replications and its 95% CI (Student's t). Curves are "
          "cumulative averages over the world sequence, averaged over replications with a 95% CI band. Time is "
          "the wall time of simulating a world on the machine (and under the load) of the run, so only its ratios "
          "between systems of one run mean anything. Claims: a bootstrap over replications when there are two or "
          "more, else a paired bootstrap over the worlds of the single replication (C6, whose learning curves "
          "cannot be resampled by world, is then inconclusive).")
    tolerances_section(doc)
    calibration_section(doc, res)

    (out / "report.md").write_text(doc.markdown())
    (out / "report.html").write_text(doc.html(figures))
    return out / "report.md"


def calibration_section(doc: Doc, res: Results) -> None:
    """Where the static systems' parameters come from, and the parameters these results used."""
    doc.h(2, "Calibration reference")
    doc.p(f"The static systems' parameters and the world geometry were calibrated (never on SINS): see "
          f"[docs/calibration.md]({CALIBRATION_DOC}); every reading of the paper that the code had to choose is in "
          f"[docs/decisions.md]({DECISIONS_DOC}) (links relative to `reports/<name>/` in the repository).")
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
            rows.append([s, e] + [fmt(float(p.get(k, float("nan"))), decimals=2) for k in PARAM_NAMES])
    if rows:
        doc.p("Static parameters recorded in the manifests' provenance (first experiment using each set):")
        doc.table(["system", "experiment", *PARAM_NAMES], rows, right={2, 3, 4, 5})
