"""The paper report's first section: every claim's verdicts in one table, then what C10 measures.

One row per claim: its short statement (``statements``), the verdict pooled over every root seed's
replications and the directional label (the robustness grid's summary, ``results/robustness/summary.parquet``),
the verdict on the report's own seed, the verdict against the paper's own numbers (the claims stage), and a
link to "Why our numbers differ from the paper's" where that section names a cause. A value the results do
not hold yet (no grid, a grid written before a column existed) is "not computed", never a made-up value.
"""

from __future__ import annotations

import math

import pandas as pd

from sins_cli.analysis.verdicts import PLURAL, VERDICTS, verdict_counts
from sins_cli.report.document import Document, slug
from sins_cli.report.statements import short

NOT_COMPUTED = "not computed"
NO_ROW = "n/a (no static or random row)"
WHY_HEADING = "Why our numbers differ from the paper's"
WHY_ANCHOR = "#" + slug(WHY_HEADING)
# the paper's Tables 2-3: SINS's time per world over the static system of the same clutter (Table 2: 513 / 57,
# Table 3: 1375 / 350), the ratios C10 is read against
PAPER_TIME_PAIRS = ((0.15, "static15"), (0.5, "static50"))


def grid_rows(summary: pd.DataFrame | None) -> dict:
    """claim -> its row of the robustness summary (a dict), none without a grid."""
    return {} if summary is None else {r["claim"]: r for r in summary.to_dict("records")}


def cell(row: dict | None, column: str) -> str:
    """A summary column's value, or "not computed" (no grid, or a grid written before the column)."""
    v = None if row is None else row.get(column)
    if v is None or (isinstance(v, float) and math.isnan(v)) or v == "":
        return NOT_COMPUTED
    return str(v)


def vs_paper(claim) -> str:
    """The claim decided against the paper's printed static and random values (the claims stage's)."""
    v = getattr(claim, "verdict_vs_paper", None)
    return NOT_COMPUTED if not v else str(v)


def stale(claim, row: dict | None) -> bool:
    """The grid's baseline says another verdict than this report: its pooled values are of other results."""
    return row is not None and str(row.get("baseline")) != claim.verdict


def summary_rows(claims: list, summary: pd.DataFrame | None, causes: dict | None) -> list[list]:
    """The verdict summary's rows: claim, short statement, pooled, label, report's seed, against the paper's
    numbers, why it differs."""
    rows = grid_rows(summary)
    out = []
    for c in claims:
        r = rows.get(c.id)
        pooled, label = cell(r, "pooled_verdict"), cell(r, "label")
        if stale(c, r):
            pooled = label = "stale grid (run `sins robustness`)"
        cause = (causes or {}).get(c.id)
        out.append([c.id, short(c.id), _bold(pooled), label, f"**{c.verdict}**", _bold(vs_paper(c)),
                    f"[{cause}]({WHY_ANCHOR})" if cause else ""])
    return out


def _bold(v: str) -> str:
    return f"**{v}**" if v in VERDICTS else v


def counts_line(claims: list, summary: pd.DataFrame | None) -> str:
    """How many claims hold, pooled over the seeds and on the report's seed, from the table's own cells."""
    def said(values):
        n = verdict_counts(values)
        return ", ".join(f"{n[v]} {v if n[v] == 1 else PLURAL[v]}" for v in VERDICTS if n[v])

    text = f"On the report's seed: {said(c.verdict for c in claims)}."
    rows = grid_rows(summary)
    pooled = [cell(rows.get(c.id), "pooled_verdict") for c in claims]
    if all(p in VERDICTS for p in pooled):
        text = f"Pooled over every root seed: {said(pooled)}. " + text
    else:
        text += " The verdicts pooled over every root seed are not computed for these results."
    return text


def c10_text(claims: list, data: dict) -> str | None:
    """C10 said for what it is: a SINS step does a static step's work plus a retrieval, so SINS costs more time
    per world unless it needs far fewer steps; our ratios beside the paper's (Tables 2-3)."""
    from sins_cli.analysis.claims_set1 import TIMING_ROLE
    from sins_cli.report.results import paper_tables

    c10 = next((c for c in claims if c.id == "C10"), None)
    if c10 is None or not c10.comparisons:
        return None
    paper = paper_tables().set_index(["clutter", "estimator"])
    timed = data.get(TIMING_ROLE)
    timed = None if timed is None or not len(timed) else timed
    parts = []
    for clutter, other in PAPER_TIME_PAIRS:
        p_world = float(paper.loc[(clutter, "avg_time_ms"), "sins"]) / float(paper.loc[(clutter, "avg_time_ms"), other])
        p_step = p_world * float(paper.loc[(clutter, "avg_steps"), other]) / float(paper.loc[(clutter, "avg_steps"), "sins"])
        comp = next((x for x in c10.comparisons if x.label.startswith(f"c{round(clutter * 100)} ")
                     and x.label.endswith(f"sins / {other}")), None)
        if comp is None:
            continue
        ours = f"{comp.estimate:.2f}x [{comp.lo:.2f}, {comp.hi:.2f}]"
        step = _per_step(timed, clutter, other) if timed is not None else None
        step_text = f", {step:.2f}x per step" if step is not None else ""
        parts.append(f"at {clutter:.0%} clutter SINS / {other} is {ours} per world{step_text} (the paper: "
                     f"{p_world:.1f}x per world, {p_step:.1f}x per step)")
    if not parts:
        return None
    what = "CPU time of the timing run" if timed is not None else "wall time of set 1 (no timing run)"
    return ("**C10 follows from the cost of a step.** A SINS step does a static system's work (perceive, move) "
            "plus a retrieval of the best case and the adaptation of its schemas, so a SINS world costs more "
            "than a static one unless SINS needs a small fraction of the steps; C10 holding says that the "
            f"retrieval costs something, not that SINS is slow. Ours ({what}): " + "; ".join(parts) + ".")


def _per_step(timed: pd.DataFrame, clutter: float, other: str) -> float | None:
    """SINS's CPU time per step over ``other``'s at one clutter, from the timing run: each world's fastest
    repeat (as C10 takes it) and its steps (the same in every repeat)."""
    import numpy as np

    from sins_cli.analysis.worlds import sins_points

    d = timed[np.isclose(timed["clutter"], clutter)]
    pts = sins_points(d)
    if not pts or other not in set(d["point"]):
        return None
    keys = ["point", "replication", "world_index"]
    per = {}
    for name in (pts[0], other):
        w = d[d["point"] == name].groupby(keys, sort=True, observed=True).agg(cpu=("cpu_ms", "min"),
                                                                             steps=("steps", "first"))
        per[name] = w
    s, o = per[pts[0]], per[other]
    if s["steps"].sum() <= 0 or o["steps"].sum() <= 0:
        return None
    return float((s["cpu"].sum() / s["steps"].sum()) / (o["cpu"].sum() / o["steps"].sum()))


def verdict_summary_section(doc: Document, claims: list, summary: pd.DataFrame | None, data: dict,
                            causes: dict | None, attribution: bool) -> None:
    """The report's first section (the verdicts); ``attribution``: whether the report has the section on why
    our numbers differ from the paper's (then linked here)."""
    doc.h(2, "Verdicts")
    doc.p(counts_line(claims, summary))
    doc.table(["claim", "short statement", "verdict on all seeds (pooled)", "label", "report's seed",
               "against the paper's numbers", "why it differs"], summary_rows(claims, summary, causes))
    doc.p("*Pooled*: every root seed's replications of the robustness grid in one estimate per comparison "
          "(`reports/robustness/`); *label*: the claim's verdict across every root seed and every reading; "
          "*against the paper's numbers*: our SINS with its replications against the paper's printed static and "
          "random values, so a verdict that changes there follows our calibration, not SINS. The full statements, "
          "tests and comparisons are in the Claims section below; the provenance (hashes, commits, versions) is "
          "at the end.")
    if attribution:
        doc.p(f"[{WHY_HEADING}]({WHY_ANCHOR}): every cell of Tables 2-3, ours against the paper's, with the "
              "condition that moves it most.")
    c10 = c10_text(claims, data)
    if c10:
        doc.p(c10)
