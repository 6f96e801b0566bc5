"""The robustness report: the claims C1-C12 under every root seed and every open reading.

``build_robustness`` tests the claims under each condition (from that condition's Parquet results
alone, with the interval the baseline's D56 rule chose), writes the verdicts, the comparisons and the
per-claim summary to ``results_dir/robustness/*.parquet``, then draws ``reports/robustness/`` from those
files: ``report.md`` and ``report.html``, the grid figure (claims x conditions, coloured by verdict) and
``tables/*.csv``. ``robustness_column`` gives the paper report its robustness column from the summary.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from sins_cli.analysis import claims as C
from sins_cli.analysis import robustness as A
from sins_cli.analysis.comparisons import decided_by  # noqa: F401  (the claims' intervals, as decided)
from sins_cli.analysis.deciding import decide
from sins_cli.analysis.intervals import LABELS
from sins_cli.analysis.verdicts import FAILS, HOLDS, INCONCLUSIVE, NOT_RUN
from sins_cli.model.files import write_table
from sins_cli.report.document import Document, prose
from sins_cli.report.figures import FigureDir, plt
from sins_cli.report.results import load_results, write_csv
from sins_cli.report.statements import row_label, short

NOT_COMPUTED = "not computed"  # a summary column the grid's analysis has not written (never a made-up value)

STORE = "robustness"  # results_dir/robustness/
FILES = ("verdicts", "comparisons", "summary")
COLOURS = {HOLDS: "#4c9a4c", FAILS: "#c8504b", INCONCLUSIVE: "#d9c36a", NOT_RUN: "#ffffff"}
SHORT = {HOLDS: "H", FAILS: "N", INCONCLUSIVE: "?", NOT_RUN: "-"}


def store_path(results_dir, name: str) -> Path:
    return Path(results_dir) / STORE / f"{name}.parquet"


def evaluate_conditions(cfg, conditions, derived) -> tuple[pd.DataFrame, pd.DataFrame, str]:
    """Every condition's verdicts and comparisons, and the deciding method (the baseline's, D56). The claims
    read per-world columns, not the estimator settings: a reading of ``estimators.*`` changes no verdict."""
    verdicts, comps = [], []
    method = None
    for cond in [c for c in conditions if c.kind in ("baseline", "seed", "reading", "check")]:  # not the peers' (D93)
        experiments = [e for _s, e, _t in derived[cond.name]]
        data = load_results(cfg.results_dir, experiments).by_role()
        claims = C.evaluate(data)
        if method is None:  # the baseline comes first: its rule decides for every condition
            method = decide(claims, data, str(cfg.claims.interval)).method
        claims = C.decided(claims, method, data)
        verdicts += A.verdict_rows(cond.name, cond.kind, claims)
        comps += A.comparison_rows(cond.name, cond.kind, claims)
    return (pd.DataFrame(verdicts, columns=A.VERDICT_COLUMNS), pd.DataFrame(comps, columns=A.COMPARISON_COLUMNS),
            method or "percentile")


def write_store(results_dir, verdicts: pd.DataFrame, comps: pd.DataFrame, summary: pd.DataFrame, method: str,
                configured: dict | None = None) -> None:
    """The grid's three tables; their metadata say the interval method and, in ``configured``, how many
    seeds (the baseline's included) and readings the configured grid has, so a subset run is read as one."""
    import json

    meta = {b"sins": json.dumps({"kind": "robustness", "method": method, "configured": configured}).encode()}
    for name, df in zip(FILES, (verdicts, comps, summary)):
        table = pa.Table.from_pandas(df, preserve_index=False)
        write_table(table.replace_schema_metadata({**(table.schema.metadata or {}), **meta}),
                    store_path(results_dir, name))


def read_store(results_dir) -> dict | None:
    """The robustness files (name -> frame, 'method' -> str), or None when any is missing."""
    if not all(store_path(results_dir, n).is_file() for n in FILES):
        return None
    out = {n: pq.read_table(store_path(results_dir, n)).to_pandas() for n in FILES}
    import json

    md = pq.read_schema(store_path(results_dir, "verdicts")).metadata or {}
    info = json.loads(md.get(b"sins", b"{}"))
    out["method"] = info.get("method", "percentile")
    out["configured"] = info.get("configured")
    return out


def robustness_column(results_dir, claims: list) -> dict:
    """claim id -> the paper report's robustness column: the label from the robustness results, or why none."""
    got = read_store(results_dir)
    if got is None:
        return {c.id: A.NO_GRID + " (run `sins robustness`)" for c in claims}
    s = got["summary"].set_index("claim")
    out = {}
    for c in claims:
        if c.id not in s.index:
            out[c.id] = A.NO_GRID
        elif s.loc[c.id, "baseline"] != c.verdict:
            out[c.id] = f"stale: the robustness baseline says {s.loc[c.id, 'baseline']} (run `sins robustness`)"
        else:
            out[c.id] = str(s.loc[c.id, "column"]) + _partial(s.loc[c.id], got.get("configured"))
    return out


def _partial(row, configured: dict | None) -> str:
    """A label from a subset of the configured grid says so (``robustness.conditions=[...]``)."""
    if not configured:
        return ""
    seeds, readings = int(row["seeds"]), int(row["readings"])
    if seeds >= int(configured["seeds"]) and readings >= int(configured["readings"]):
        return ""
    return (f" (a partial grid: {seeds} of {configured['seeds']} seeds, {readings} of {configured['readings']} "
            "readings; run `sins robustness`)")


def build_robustness(cfg, overrides, conditions, derived) -> Path:
    """Test the claims under every condition, store the grid as Parquet, then draw the report from it."""
    from sins_cli.analysis.pooling import pooled as pool_seeds
    from sins_cli.run.robustness import CHECK, mark_checks

    conditions = mark_checks(conditions, derived)
    verdicts, comps, method = evaluate_conditions(cfg, conditions, derived)
    pooled = pool_seeds(comps)
    summary = A.summary(verdicts, pooled)
    rob = cfg.robustness
    checks = sum(c.kind == CHECK for c in conditions)
    configured = {"seeds": 1 + len({int(x) for x in rob.seeds} - {int(cfg.seed)}),
                  "readings": len(rob.readings) - checks}
    write_store(cfg.results_dir, verdicts, comps, summary, method, configured)
    write_table(pa.Table.from_pandas(pooled, preserve_index=False), store_path(cfg.results_dir, "pooled"))
    from sins_cli.report.attribution import write_attribution

    write_attribution(cfg, conditions, derived)  # every cell of Tables 2-3 under every condition (D143, D144)
    from sins_cli.report import robustness_peers as P

    peers = P.evaluate_peers(cfg, conditions, derived)
    if peers is None:
        P.clear_peers(cfg.results_dir)
    else:
        P.write_peers(cfg.results_dir, *peers)
    meta = {c.name: (c.kind, " ".join(c.overrides)) for c in conditions}
    return draw_report(cfg.results_dir, Path(cfg.reports_dir) / "robustness", meta, tuple(cfg.report.formats))


def fig_grid(verdicts: pd.DataFrame, figures: FigureDir, stem: str = "verdict_grid") -> str:
    conds = list(dict.fromkeys(verdicts["condition"]))
    claims = list(dict.fromkeys(verdicts["claim"]))
    v = verdicts.set_index(["claim", "condition"])["verdict"]
    grid = [[v.get((c, k), NOT_RUN) for k in conds] for c in claims]
    fig, ax = plt.subplots(figsize=(1.2 + 0.42 * len(conds), 1.0 + 0.36 * len(claims)))
    order = [HOLDS, INCONCLUSIVE, FAILS, NOT_RUN]
    codes = np.array([[order.index(x) for x in row] for row in grid])
    from matplotlib.colors import ListedColormap

    ax.imshow(codes, cmap=ListedColormap([COLOURS[o] for o in order]), vmin=-0.5, vmax=3.5, aspect="auto")
    for i, row in enumerate(grid):
        for j, x in enumerate(row):
            ax.text(j, i, SHORT[x], ha="center", va="center", fontsize=8)
    ax.set_xticks(range(len(conds)), conds, rotation=70, ha="right", fontsize=8)
    ax.set_yticks(range(len(claims)), [row_label(c) for c in claims], fontsize=8)  # each row: id and short statement
    ax.set_xticks(np.arange(-0.5, len(conds)), minor=True)
    ax.set_yticks(np.arange(-0.5, len(claims)), minor=True)
    ax.grid(which="minor", color="white", linewidth=1.5)
    ax.tick_params(which="minor", length=0)
    ax.set_title("Verdicts: H holds, ? inconclusive, N does not hold", fontsize=9)
    figures.save(fig, stem)
    return stem


def summary_cell(row: dict, column: str, *, bold: bool = False, fallback: str | None = None) -> str:
    """A summary column's value for the report; ``fallback`` (or "not computed") when the grid has none."""
    v = row.get(column)
    if v is None or (isinstance(v, float) and v != v) or v == "":
        return NOT_COMPUTED if fallback is None else str(fallback)
    return f"**{v}**" if bold else str(v)


def _fmt(x: float) -> str:
    return "nan" if x != x else f"{x:.4g}"


def draw_report(results_dir, out: Path, meta: dict, formats=("png",)) -> Path:
    """reports/robustness/ from the robustness Parquet files alone."""
    got = read_store(results_dir)
    verdicts, comps, summary, method = got["verdicts"], got["comparisons"], got["summary"], got["method"]
    figures, tables = FigureDir(out / "figures", formats), out / "tables"
    figures.path.mkdir(parents=True, exist_ok=True)
    tables.mkdir(parents=True, exist_ok=True)
    doc = Document("SINS re-implementation: how robust are the verdicts")
    seeds = [c for c, (k, _o) in meta.items() if k in ("baseline", "seed")]
    readings = [c for c, (k, _o) in meta.items() if k == "reading"]
    checks = [c for c, (k, _o) in meta.items() if k == "check"]
    doc.p(prose("robustness_intro", seeds=len(seeds), readings=len(readings), method=LABELS.get(method, method)))
    if checks:
        doc.p(f"{len(checks)} condition{'s' if len(checks) > 1 else ''} ({', '.join(checks)}) changed no task of "
              "the baseline (every config hash the same): a check that the claims do not read it, not a reading, "
              "and not counted among the readings.")
    stem = fig_grid(verdicts, figures)
    doc.figure(f"figures/{stem}.png", "The claims (rows) under every condition (columns): the baseline (the "
               "report's own results), each other root seed, each reading alone.", svg=figures.svg_link(stem))
    doc.h(2, "Per claim")
    doc.table(["claim", "short statement", "report's seed", "pooled over the seeds", "label", "holds on seeds",
               "holds in readings", "readings that change it"],
              [[r["claim"], short(r["claim"]), r["baseline"], summary_cell(r, "pooled_verdict", bold=True),
                summary_cell(r, "label"), f"{r['seeds_holds']} of {r['seeds']}",
                f"{r['readings_holds']} of {r['readings']}",
                summary_cell(r, "readings_changing", fallback=r.get("reading_flips") or "none")]
               for r in summary.to_dict("records")])
    fl = A.flips(verdicts, comps)
    doc.h(2, "What moved")
    doc.p(prose("robustness_flips"))
    if len(fl):
        doc.table(["claim", "condition", "verdict: baseline -> here", "comparison", "baseline [CI]", "here [CI]"],
                  [[r.claim, r.condition, f"{r.baseline_verdict} -> {r.verdict}", r.comparison,
                    f"{_fmt(r.baseline_estimate)} [{_fmt(r.baseline_lo)}, {_fmt(r.baseline_hi)}]",
                    f"{_fmt(r.estimate)} [{_fmt(r.lo)}, {_fmt(r.hi)}]"] for r in fl.itertuples()])
    else:
        doc.p("No condition changes any claim's verdict.")
    from sins_cli.report.robustness_peers import peers_section

    peers_section(doc, results_dir, tables)
    doc.h(2, "The conditions")
    doc.table(["condition", "kind", "overrides"], [[c, k, f"`{o}`" if o else "(the report's own run)"]
                                                  for c, (k, o) in meta.items()])
    doc.p(prose("robustness_method"))
    write_csv(verdicts, tables / "verdicts.csv")
    write_csv(summary, tables / "summary.csv")
    write_csv(fl, tables / "flips.csv")
    write_csv(comps, tables / "comparisons.csv")
    if store_path(results_dir, "pooled").is_file():  # per comparison, pooled over the root seeds (D117)
        write_csv(pq.read_table(store_path(results_dir, "pooled")).to_pandas(), tables / "pooled.csv")
    return doc.write(out)
