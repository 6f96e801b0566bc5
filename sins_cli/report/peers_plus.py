"""SINS+ in the peers report: SINS+ (the paper's future work, ``docs/sins-plus.md``) against SINS, Learning
Momentum and the bandit, with the same paired comparisons and known-answer controls as SINS against its
peers (``sins_cli.analysis.peers``), SINS+ in SINS's place and its twin (``sins_plus_twin``: SINS+ again on
its own random stream) as the null control. Every sentence is drawn from the comparison table."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from sins_cli.analysis import formatting
from sins_cli.analysis.peers import (NAMES, SELF, comparisons, control_summary, controls, interval_of,
                                     twin_differences, verdict_counts)
from sins_cli.analysis.verdicts import BETTER, WORSE
from sins_cli.report.document import Document
from sins_cli.report.results import write_csv
from sins_cli.report.tables import SHORT

PLUS = "sins_plus"
RIVALS = ("sins", "lm", "bandit")
SHOWN = ("percent_solved", "avg_steps", "avg_virtual_collisions", "barn_score")


def plus_tables(sets: list, method: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(comparisons, controls) of SINS+ on every world set where it ran; both empty where it did not.
    ``sets``: the peers report's (world set, experiment, sequence, rows, replication table, estimators)."""
    with_plus = [s for s in sets if PLUS in set(s[4]["system"])]
    if not with_plus:
        return pd.DataFrame(), pd.DataFrame()
    comp = pd.concat([comparisons(r, ws, seq, est, base=PLUS, method=method) for ws, _, seq, _, r, est in with_plus],
                     ignore_index=True)
    comp = comp[comp["peer"].isin(RIVALS)].reset_index(drop=True)
    ctrl = pd.concat([controls(r, ws, seq, est, base=PLUS, method=method) for ws, _, seq, _, r, est in with_plus],
                     ignore_index=True)
    ctrl = ctrl[ctrl["control"] != SELF].reset_index(drop=True)  # a system against itself: already in SINS's
    return comp, ctrl


def plus_section(doc: Document, comp: pd.DataFrame, ctrl: pd.DataFrame, world_sets: list, method: str,
                 tables: Path) -> None:
    if comp.empty:
        return
    write_csv(comp, tables / "comparisons_sins_plus.csv")
    write_csv(ctrl, tables / "controls_sins_plus.csv")
    doc.h(2, "SINS+ against SINS, Learning Momentum and the bandit")
    s = control_summary(ctrl)
    doc.p("SINS+ is SINS with the paper's future work built: goal-directed selection among the cases that match "
          "(`sins.selection=goal`), the exact indexed case memory (`sins.memory=indexed`) and a larger library, "
          "its size chosen on calibration worlds by a protocol committed before any result of it existed "
          "(`docs/sins-plus.md`). The same paired comparisons as SINS's, SINS+ in SINS's place. "
          + controls_sentence(ctrl))
    counts = verdict_counts(comp)
    rows = []
    for rival in [r for r in RIVALS if r in set(counts["peer"])]:
        row = [f"`{rival}`"]
        for ws in world_sets:
            c = counts[(counts["peer"] == rival) & (counts["world_set"] == ws)]
            row.append("" if c.empty else f"{int(c['better'].iloc[0])} / {int(c['worse'].iloc[0])}")
        rows.append(row)
    doc.p("Estimators where SINS+ is better / worse than each system (the whole 95% CI on one side of 0):")
    doc.table(["SINS+ against", *world_sets], rows, right=set(range(1, len(world_sets) + 1)))
    lines = []
    for rival in [r for r in RIVALS if r in set(comp["peer"])]:
        g = comp[comp["peer"] == rival]
        lines.append(f"against `{rival}`: SINS+ is better in {int((g['verdict'] == BETTER).sum())} and worse in "
                     f"{int((g['verdict'] == WORSE).sum())} of {len(g)} comparisons")
    doc.ul(lines)
    own_twin_reading(doc, comp, s, method)
    shown = [e for e in SHOWN if e in set(comp["estimator"])]
    doc.p(f"SINS+ minus each system, per world set, paired by replication (95% CI of {NAMES[method]}):")
    table = []
    for ws in world_sets:
        for rival in RIVALS:
            cells = []
            for e in shown:
                r = comp[(comp["world_set"] == ws) & (comp["peer"] == rival) & (comp["estimator"] == e)]
                if r.empty:
                    cells.append("")
                    continue
                r = r.iloc[0]
                d = formatting.DECIMALS.get(e, 3)
                lo, hi = interval_of(r, method)
                mark = f" **{r['verdict']}**" if r["verdict"] in (BETTER, WORSE) else ""
                cells.append(f"{formatting.number(r['estimate'], d)} [{formatting.number(lo, d)}, "
                             f"{formatting.number(hi, d)}]{mark}")
            if any(cells):
                table.append([ws, f"`{rival}`", *cells])
    doc.table(["world set", "SINS+ minus", *[SHORT.get(e, "BARN score") for e in shown]], table,
              right=set(range(2, len(shown) + 2)))


def controls_sentence(ctrl: pd.DataFrame) -> str:
    """SINS+'s controls in words, every count from ``controls_sins_plus.csv``'s rows (``ctrl``): the hand-made
    shifts apart from the twin, which should show no clear difference and is counted where it does."""
    twin = ctrl["control"] == "twin"
    passed = ctrl["passed"].astype(bool)
    shifts, shifts_ok = int((~twin).sum()), int((~twin & passed).sum())
    n_twin, twin_off = int(twin.sum()), int((twin & ~passed).sum())
    text = f"Its direction controls (the hand-made shifts of SINS+'s own values): {shifts_ok} of {shifts} give the known answer"
    if not n_twin:
        return text + "."
    return (text + f"; its twin (SINS+ again on another random stream, expected to show no clear difference) shows "
            f"a difference in {twin_off} of {n_twin} comparisons ({shifts_ok + n_twin - twin_off} of {shifts + n_twin} "
            "controls in all give the known answer).")


def own_twin_reading(doc: Document, comp: pd.DataFrame, summary: dict, method: str) -> None:
    """SINS+'s own twin as a calibration: how many of its comparisons show a difference with the interval that
    decides (D121: the claims' rule on the skew-keeping nulls of SINS's and SINS+'s comparisons, not the twin)."""
    n = summary["twin_total"]
    if not n:
        return
    d = twin_differences(summary, method)
    doc.p(f"SINS+'s twin differs from SINS+ in {d} of {n} comparisons ({d / n:.1%}; nominally 5%) with "
          f"{NAMES[method]}, the interval that decides the comparisons above (the claims' rule on the skew-keeping "
          "nulls of SINS's and SINS+'s comparisons, D121). The twin is a calibration and decides nothing.")
