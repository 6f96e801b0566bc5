"""The report's claims section: every claim of the paper (sections 3.2-3.4) with its verdict,
the controls of the claim tests, and why the claims that do not hold do not.

The verdicts are computed by ``sins_cli.analysis.claims``; the controls by
``sins_cli.analysis.controls``; the evidence by ``sins_cli.analysis.evidence``.
The forest plot of the comparisons is ``sins_cli.report.forest``.
This module only lays them out and writes ``claims.csv``, ``claim_comparisons.csv`` and
``null_controls.csv``; the simulated controls (D120, ``claim_controls_simulated.csv``) are
``sins_cli.report.simulated_section``'s.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from sins_cli.analysis import claims as C
from sins_cli.analysis import deciding as D
from sins_cli.analysis import controls as K
from sins_cli.analysis import evidence as E
from sins_cli.analysis import tolerances
from sins_cli.analysis.bootstrap import BOOTSTRAP_RESAMPLES, CONFIDENCE, FEW_REPLICATIONS
from sins_cli.analysis.comparisons import describe
from sins_cli.analysis.intervals import AUTO, LABELS, METHODS, RATE_BOUND
from sins_cli.analysis.verdicts import HOLDS, PLURAL, VERDICTS, verdict_counts
from sins_cli.report.document import Document, prose
from sins_cli.report.figures import FigureDir
from sins_cli.report.forest import fig_claims_forest, forest_figure
from sins_cli.report.results import Results, write_csv
from sins_cli.model.files import write_text
from sins_cli.report.findings import findings_markdown
from sins_cli.report.robustness import read_store, robustness_column
from sins_cli.report.simulated_section import simulated_section
from sins_cli.report.statements import short
from sins_cli.report.verdict_summary import cell, grid_rows, vs_paper
from sins_cli.run.phases import phase

# the robustness summary's columns claims.csv carries ("not computed" where the grid has none)
GRID_COLUMNS = ("pooled_verdict", "pooled_models", "heterogeneous", "label", "readings_changing")
# each comparison decided against the paper's printed static and random values (when the claims stage has them)
VS_PAPER_COLUMNS = ("vs_paper_estimate", "vs_paper_lo", "vs_paper_hi", "vs_paper_verdict")
# each comparison's skew-keeping null rates (D119) and whether the deciding method's is above the bound
NULL_COLUMNS = tuple(f"null_rate_{m}" for m in METHODS) + ("null_rate_exceeds_bound",)
COMPARISON_COLUMNS = ["claim", "comparison", "statistic", "estimate", "ci_lo", "ci_hi", "criterion", "unit",
                      "verdict", "method"] + [f"{m}_{end}" for m in METHODS for end in ("lo", "hi")]


def evaluate_decided(data: dict, interval: str = AUTO) -> tuple[list, D.Decision]:
    """The claims with the verdicts of the interval D56's rule picks (or ``interval`` names), and the decision."""
    first = C.evaluate(data)
    decision = D.decide(first, data, interval)
    claims = C.decided(first, decision.method, data)
    with_paper_numbers(claims, data)
    return claims, decision


def with_paper_numbers(claims: list, data: dict) -> None:
    """Each claim's ``verdict_vs_paper`` and each comparison's ``vs_paper_*`` columns: the test with the paper's
    printed static and random values in place of our rows (``sins_cli.analysis.vs_paper``, D124)."""
    from sins_cli.analysis.vs_paper import comparison_columns, verdicts_vs_paper

    got = verdicts_vs_paper(claims, data)
    columns = comparison_columns(claims, data)
    for c in claims:
        if c.id in got:
            c.verdict_vs_paper = got[c.id]
        c.vs_paper_columns = {comp.label: columns[(c.id, comp.label)] for comp in c.comparisons
                              if (c.id, comp.label) in columns}


def claims_section(doc: Document, res: Results, tables: Path, figures: FigureDir | None = None,
                   interval: str = AUTO, later=None) -> list:
    """The claims at a glance (a forest plot in ``figures``, one line per claim), then the claims table
    (one row per claim), its comparisons, the controls and the verdict summary. The forest plot is drawn
    here, or by ``later(fig_claims_forest, claims, figures)`` (the report's figure workers) when given."""
    claims, decision = evaluate_decided(res.by_role(), interval)
    doc.h(2, "Claims")
    if figures is not None:
        if later is None:
            f = fig_claims_forest(claims, figures)
        else:
            later(fig_claims_forest, claims, figures)
            f = forest_figure(claims)
        doc.figure(f"figures/{f.stem}.png", f.caption, svg=figures.svg_link(f.stem))
    doc.p(verdict_summary(claims, res))
    robust = robustness_column(res.results_dir, claims)
    grid = read_store(res.results_dir)
    write_text(tables.parent / "findings.md", findings_markdown(claims, None if grid is None else grid["summary"],
                                                                     decision))
    doc.ul(verdict_lines(claims))
    doc.p(prose("paper_claims", resamples=BOOTSTRAP_RESAMPLES, confidence=f"{CONFIDENCE:.0%}"))
    rows = [[c.id, c.text, c.experiment, c.quantity, c.test, c.ours or c.note, f"**{c.verdict}**"]
            for c in claims]
    doc.table(["claim", "statement", "experiment", "quantity", "test", "ours: estimate [95% CI]", "verdict"], rows)
    doc.h(3, "Claim comparisons")
    detail = []
    for c in claims:
        if not c.comparisons:
            detail.append([c.id, c.note, "", "", "", "", c.verdict])
        for comp in c.comparisons:
            detail.append([c.id, comp.label, comp.statistic, describe(comp).split(": ", 1)[1], comp.criterion,
                           comp.unit, comp.verdict])
    doc.table(["claim", "comparison", "statistic", "estimate [95% CI]", "criterion", "bootstrap over", "verdict"],
              detail)
    notes = [f"{c.id}: {c.note}" for c in claims if c.note and c.comparisons]
    if notes:
        doc.ul(notes)
    intervals_section(doc, decision, tables)
    with phase("report.controls"):
        found = controls_section(doc, res, tables, decision.method, claims)
    with phase("report.controls_simulated"):
        simulated_section(doc, claims, decision.method, tables)
    why_section(doc, claims, found, res)
    rows = grid_rows(None if grid is None else grid["summary"])
    write_csv(pd.DataFrame([{"claim": c.id, "experiment": c.experiment, "statement": c.text, "short": short(c.id),
                             "quantity": c.quantity, "test": c.test, "ours": c.ours, "verdict": c.verdict,
                             "note": c.note, "robustness": robust[c.id],
                             **{k: cell(rows.get(c.id), k) for k in GRID_COLUMNS},
                             "verdict_vs_paper": vs_paper(c)} for c in claims]),
              tables / "claims.csv")
    write_csv(pd.DataFrame([{"claim": c.id, "comparison": comp.label, "statistic": comp.statistic,
                             "estimate": comp.estimate, "ci_lo": comp.lo, "ci_hi": comp.hi,
                             "criterion": comp.criterion, "unit": comp.unit, "verdict": comp.verdict,
                             "method": comp.method if comp.intervals else "percentile (worlds)",
                             **{f"{m}_{end}": comp.interval(m)[i] if comp.intervals else float("nan")
                                for m in METHODS for i, end in enumerate(("lo", "hi"))},
                             **{k: (getattr(c, "vs_paper_columns", {}).get(comp.label) or {}).get(k)
                                for k in VS_PAPER_COLUMNS},
                             **decision.null_columns(comp.label)}
                            for c in claims for comp in c.comparisons],
                           columns=COMPARISON_COLUMNS + list(VS_PAPER_COLUMNS) + list(NULL_COLUMNS)),
              tables / "claim_comparisons.csv")
    return claims


def intervals_section(doc: Document, decision: D.Decision, tables: Path) -> None:
    """Each interval method's measured false-difference rates, and which decides (D119)."""
    doc.h(3, "Which interval decides")
    rates, skew = decision.rates, decision.skew
    per = rates["nulls"] // rates["comparisons"] if rates.get("comparisons") else 0
    skew_per = skew["nulls"] // skew["comparisons"] if skew.get("comparisons") else 0
    doc.p(prose("paper_intervals", comparisons=rates.get("comparisons", 0), per_comparison=per,
                skew_comparisons=skew.get("comparisons", 0), skew_per=skew_per, skew_nulls=skew.get("nulls", 0),
                bound=f"{RATE_BOUND:.1%}", twin_n=0 if decision.twin is None else len(decision.twin)))
    t = decision.rows()
    rows = [[r.label, pct(r.skew_null_rate), pct(r.skew_worst_rate), f"{r.skew_over_bound} of {r.skew_comparisons}",
             pct(r.null_rate), f"{r.twin_differences} of {r.twin_comparisons}" if r.twin_comparisons else "not run",
             "**yes**" if r.decides else ""] for r in t.itertuples()]
    doc.table(["interval", "skew-keeping nulls: pooled rate", "worst comparison", "comparisons above the bound",
               "swap nulls (reported)", "twin: comparisons with a difference", "decides"], rows,
              right={1, 2, 3, 4, 5})
    doc.p(f"**Decided by {LABELS[decision.method]}**: {decision.why}." + over_bound_sentence(decision))
    write_csv(t, tables / "interval_rates.csv")
    if decision.twin is not None:
        write_csv(decision.twin, tables / "twin_comparisons.csv")


def over_bound_sentence(decision: D.Decision) -> str:
    """How many comparisons the deciding method's skew-keeping null rate puts above the bound, its worst, and how
    many a method of exactly 5% would put there by the nulls' sampling alone (the binomial)."""
    skew = decision.skew
    n = skew.get("comparisons", 0)
    if not n:
        return ""
    from scipy.stats import binom

    nulls = skew["nulls"] // n
    chance = n * float(binom.sf(int(RATE_BOUND * nulls), nulls, 0.05))
    label, worst = decision.worst()
    return (f" With it, {decision.exceeding()} of the {n} comparisons have a rate above {RATE_BOUND:.1%} (marked in "
            f"`claim_comparisons.csv`; the worst, {label}, {pct(worst)}); a method of exactly 5% would have about "
            f"{chance:.1f} there from {nulls} nulls each by chance alone. A marked comparison keeps its verdict: its "
            "interval is less reliable than nominal.")


def controls_section(doc: Document, res: Results, tables: Path, method: str = "percentile",
                     claims: list | None = None) -> list:
    """The claim tests on controls whose verdict is known by construction (D41, D63, D64), their verdicts
    from ``method``'s intervals (pass the one that decides the claims, D56, and the claims it decided:
    the shifted controls then do not test them again)."""
    evaluated = {c.id: c for c in claims or [] if c.comparisons and all(x.method == method for x in c.comparisons)}
    found = K.run_controls(res.by_role(), method=method, evaluated=evaluated)
    doc.h(3, "Controls of the claim tests")
    doc.p(prose("paper_controls", summary=K.summary(found)))
    t = K.table(found)
    fmt = lambda x, f: "" if x != x else f.format(x)  # noqa: E731
    doc.table(["claim", "control", "expected", "verdict", "passed", "shift (SE)", "detection rate"],
              [[r.claim, r.control, r.expected, r.verdict, r.passed, fmt(r.shift_se, "{:+g}"),
                fmt(r.detection_rate, "{:.1%}")] for r in t.itertuples()], right={5, 6})
    write_csv(t, tables / "null_controls.csv")
    return found


def why_section(doc: Document, claims: list, found: list, res: Results) -> None:
    """For each claim that does not hold or is inconclusive: why, from the results."""
    items = E.why(claims, found, res.by_role())
    if not items:
        return
    doc.h(3, "Why the claims that do not hold do not")
    doc.p(prose("paper_why"))
    doc.ul([f"**{cid}** ({verdict}): " + " ".join(lines) for cid, verdict, lines in items])


def pct(x: float) -> str:
    return "n/a" if x != x else f"{x:.1%}"


def verdict_summary(claims: list, res: Results) -> str:
    """The verdict counts, from the claims table."""
    counts = verdict_counts(c.verdict for c in claims)
    ids = {v: [c.id for c in claims if c.verdict == v] for v in VERDICTS}
    parts = [f"{counts[v]} {v if counts[v] == 1 else PLURAL[v]}"
             + (f" ({', '.join(ids[v])})" if ids[v] else "") for v in VERDICTS]
    text = (f"**Verdict summary.** Of the {len(claims)} claims, {parts[0]}, {parts[1]}, {parts[2]} and "
            f"{parts[3]}.")
    reps = [int(df["replication"].nunique()) for df in res.by_role().values()]
    if reps and min(reps) < FEW_REPLICATIONS:
        text += " " + prose("few_replications", replications=min(reps), few=FEW_REPLICATIONS)
    return text


def verdict_lines(claims: list) -> list:
    """One line per claim: its verdict and its statement, then how many of its comparisons hold."""
    lines = []
    for c in claims:
        held = sum(1 for comp in c.comparisons if comp.verdict == HOLDS)
        if c.comparisons:
            tail = f" ({held} of {len(c.comparisons)} comparisons hold)"
        else:
            tail = f" ({c.note})" if c.note else ""
        lines.append(f"**{c.id}** **{c.verdict}**: {c.text}{tail}")
    return lines


def tolerances_section(doc: Document) -> None:
    """Every tolerance of the claim tests, its value and its reason."""
    doc.h(3, "Tolerances")
    doc.table(["constant", "value", "reason"],
              [[f"`{k}`", f"{tolerances.value(k):g}", v] for k, v in tolerances.REASONS.items()], right={1})
