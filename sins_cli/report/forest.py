"""The claims at a glance (sections 3.2-3.4): a forest plot of every claim comparison.

One row per comparison of ``tables/claim_comparisons.csv``, grouped by claim: its estimate
and 95% CI against its margin (the criterion's threshold, ``analysis.verdicts.margin_of``),
coloured by its verdict. The comparisons differ in unit (pp, ratios, steps, collisions,
milliseconds), so each row has its own scale: the margin at the centre, the farthest of the
CI's ends and the estimate at the edge, and the side on which the comparison holds on the
right. The row's numbers are printed beside it.
"""

from __future__ import annotations

import math

import matplotlib.pyplot as plt

from sins_cli.analysis import formatting
from sins_cli.analysis.verdicts import FAILS, HOLDS, INCONCLUSIVE, NOT_RUN, margin_of
from sins_cli.report.curves import Figure
from sins_cli.report.figures import FigureDir

# one colour per verdict (the report's HTML uses the same ones: ``document.STYLE``)
COLOURS = {HOLDS: "#1a7f37", FAILS: "#c62828", INCONCLUSIVE: "#d48a00", NOT_RUN: "#888888"}
ROW = 0.15  # [in] per row


def oriented(estimate: float, lo: float, hi: float, margin: float, side: str) -> tuple[float, float, float]:
    """(estimate, lo, hi) on the row's scale: the margin at 0, the side where the comparison holds
    positive, the farthest of the three at +-1 (all 0 when they all equal the margin)."""
    sign = 1.0 if side == "above" else -1.0
    e, a, b = (sign * (v - margin) for v in (estimate, lo, hi))
    a, b = min(a, b), max(a, b)
    scale = max((abs(v) for v in (e, a, b) if not math.isnan(v)), default=math.nan)
    if scale == 0.0:
        return 0.0, 0.0, 0.0
    if math.isnan(scale):  # nothing to draw (a comparison that could not be computed)
        return math.nan, math.nan, math.nan
    return e / scale, a / scale, b / scale


def rows_of(claims: list) -> list:
    """The plot's rows top to bottom: ("claim", claim) headers and ("comparison", comparison) rows."""
    rows = []
    for c in claims:
        rows.append(("claim", c))
        rows += [("comparison", comp) for comp in c.comparisons]
    return rows


def fig_claims_forest(claims: list, figures: FigureDir, stem: str = "claims_forest") -> Figure:
    """Draw figures/<stem>.png (and .svg when asked): the forest plot of every claim comparison."""
    rows = rows_of(claims)
    n = len(rows)
    fig, ax = plt.subplots(figsize=(10.5, 0.6 + ROW * n))
    fig.subplots_adjust(left=0.40, right=0.68, top=1 - 0.35 / (0.6 + ROW * n), bottom=0.25 / (0.6 + ROW * n))
    ax.axvline(0.0, color="0.3", lw=0.8, ls="--")
    group = -1
    for i, (kind, item) in enumerate(rows):
        y = n - 1 - i
        if kind == "claim":
            group += 1
            colour = COLOURS.get(item.verdict, "black")
            ax.text(-1.22, y, f"{item.id}: {item.verdict}", ha="right", va="center", fontsize=7.5, weight="bold",
                    color=colour, transform=ax.transData, clip_on=False)
            span = len(item.comparisons) + 1
            if group % 2 == 0:
                ax.axhspan(y - span + 0.5, y + 0.5, color="0.95", lw=0, zorder=0)
            continue
        margin, side = margin_of(item.criterion)
        e, a, b = oriented(item.estimate, item.lo, item.hi, margin, side)
        colour = COLOURS.get(item.verdict, "black")
        if not (math.isnan(a) or math.isnan(b)):
            ax.plot([a, b], [y, y], color=colour, lw=1.6, solid_capstyle="butt")
        if not math.isnan(e):
            ax.plot([e], [y], "o", color=colour, ms=3.2)
        ax.text(-1.22, y, item.label, ha="right", va="center", fontsize=6.2, clip_on=False)
        u = formatting.UNITS.get(item.kind, "")
        numbers = (f"{formatting.of_kind(item.estimate, item.kind)}{u} [{formatting.of_kind(item.lo, item.kind)}, "
                   f"{formatting.of_kind(item.hi, item.kind)}]; {item.criterion}: {item.verdict}")
        ax.text(1.22, y, numbers, ha="left", va="center", fontsize=6.2, color=colour, clip_on=False)
    ax.set_xlim(-1.2, 1.2)
    ax.set_ylim(-0.6, n - 0.4)
    ax.set_yticks([])
    ax.set_xticks([-1, 0, 1])
    ax.set_xticklabels(["fails side", "margin", "holds side"], fontsize=7)
    ax.tick_params(axis="x", length=0)
    for spine in ("left", "right", "top"):
        ax.spines[spine].set_visible(False)
    handles = [plt.Line2D([], [], color=COLOURS[v], marker="o", ms=3.2, lw=1.6, label=v)
               for v in (HOLDS, FAILS, INCONCLUSIVE)]
    ax.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3, fontsize=7, frameon=False)
    figures.save(fig, stem)
    return forest_figure(claims, stem)


def forest_figure(claims: list, stem: str = "claims_forest") -> Figure:
    """The forest plot's Figure (its stem and caption), which drawing it returns; known before it is drawn."""
    rows = rows_of(claims)
    counts = {v: sum(1 for kind, item in rows if kind == "comparison" and item.verdict == v) for v in COLOURS}
    total = sum(counts.values())
    return Figure(stem, f"Every claim at a glance: the {total} comparisons of the claim tests "
                        f"(`tables/claim_comparisons.csv`), grouped by claim with its verdict, each an estimate (dot) "
                        f"and its 95% CI (bar) against its margin (dashed line). The units differ, so each row has "
                        f"its own scale: the margin at the centre, the side where the comparison holds to the right, "
                        f"the farthest end at the edge; the numbers are at the right. {counts[HOLDS]} comparisons "
                        f"hold, {counts[FAILS]} do not and {counts[INCONCLUSIVE]} are inconclusive.")

