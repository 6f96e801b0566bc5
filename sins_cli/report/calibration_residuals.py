"""The paper report's calibration residuals (D145-D147): from the calibration's stored output alone.

``residuals_section`` reads ``docs/calibration.json`` (``sins calibrate``'s, relative to the working directory,
D147), has ``sins_cli.analysis.calibration_residuals`` place every static cell (within 20% under the chosen
calibration, reachable alone by some searched candidate, or not reachable within the searched space) and
writes ``tables/calibration_residuals.csv`` (one row per cell), ``figures/calibration_tradeoff.png`` (cells x
candidates, coloured by log(ours / paper)) and sentences counted from that table. Without the file the
section says so and writes neither.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from sins_cli.analysis import calibration_residuals as CR
from sins_cli.report.document import Document
from sins_cli.report.results import paper_tables, write_csv

CALIBRATION_JSON = Path("docs") / "calibration.json"  # where `sins calibrate` writes it by default (D147)
STEM = "calibration_tradeoff"
TABLE = "calibration_residuals.csv"


def read_calibration(path: Path = CALIBRATION_JSON) -> dict | None:
    """The calibration's stored output, None when there is no such file."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        got = json.loads(path.read_text(encoding="utf-8"))
    except ValueError as exc:
        raise ValueError(f"{path}: not the calibration's JSON ({exc})") from None
    if not isinstance(got, dict):
        raise ValueError(f"{path}: not the calibration's JSON (not an object)")
    return got


def fig_tradeoff(calibration: dict, paper: dict, figures, stem: str = STEM) -> str:
    """The cells (rows) at the chosen calibration's verification (first column) and at every stored candidate
    (columns, lowest score first), coloured by log(ours / paper); a dot where the cell is within 20%, the
    chosen's own stage-3 entry marked."""
    from matplotlib.colors import TwoSlopeNorm

    from sins_cli.report.figures import plt

    rows, columns, values, chosen = CR.tradeoff_matrix(calibration, paper)
    lim = max(2 * CR.BAND, min(math.log(10.0), float(np.max(np.abs(values)))))
    fig, ax = plt.subplots(figsize=(3.0 + 0.13 * len(columns), 1.2 + 0.17 * len(rows)))
    im = ax.imshow(np.clip(values, -lim, lim), cmap="RdBu_r", norm=TwoSlopeNorm(0.0, -lim, lim), aspect="auto",
                   interpolation="nearest")
    ii, jj = np.nonzero(np.abs(values) <= CR.BAND)
    ax.plot(jj, ii, ls="none", marker="o", ms=2.2, color="black")
    ax.axvline(0.5, color="black", lw=1.2)
    per_system = len(rows) // len(CR.SYSTEMS)
    for k in range(1, len(CR.SYSTEMS)):  # a line between the systems' rows
        ax.axhline(k * per_system - 0.5, color="black", lw=0.6)
    at = columns.index(chosen)
    ax.add_patch(plt.Rectangle((at - 0.5, -0.5), 1.0, len(rows), fill=False, lw=1.2, ec="black"))
    ax.set_xticks(range(len(columns)), [("chosen: verification" if c == "verification" else
                                         f"{c} (chosen)" if c == chosen else c) for c in columns],
                  rotation=90, fontsize=5)
    ax.set_yticks(range(len(rows)), rows, fontsize=6)
    fig.colorbar(im, ax=ax, fraction=0.025, pad=0.01).set_label("log(ours / paper)", fontsize=7)
    ax.set_title("The static cells at every searched candidate (by score, lowest left): log(ours / paper); "
                 "dot: within 20%", fontsize=8)
    figures.save(fig, stem)
    return stem


def _cells(df: pd.DataFrame, status: str) -> list[str]:
    return list(df.loc[df["status"] == status, "cell"])


def _listed(cells: list[str]) -> str:
    return ", ".join(cells) if cells else "none"


def stage_worlds(calibration: dict, name: str) -> int | None:
    """The worlds per clutter a candidate's cells were measured on (its stage's budget), None when not stored."""
    budget = calibration.get("budget") or {}
    key = {"stage1": "worlds", "stage2": "stage2_worlds", "stage3": "stage3_worlds"}[name.split("[")[0]]
    return budget.get(key)


def _about(calibration: dict, name: str) -> str:
    """A candidate's stage worlds and the paper's orderings it fails, as stored."""
    entries = dict(CR.candidates(calibration))
    worlds = stage_worlds(calibration, name)
    fails = list(entries[name].get("failures") or [])
    return (f"{name}: {'' if worlds is None else f'{worlds} worlds per clutter, '}"
            + (f"failing the paper's ordering{'s' if len(fails) > 1 else ''} {'; '.join(fails)}" if fails
               else "no ordering failed"))


def sentences(df: pd.DataFrame, together: tuple[int, list[str]], n_candidates: int,
              about=lambda name: name) -> list[str]:
    """The section's sentences, every number counted from the residuals' table (and the most cells one
    candidate has within 20% together; ``about`` words a candidate)."""
    n = len(df)
    within = int(df["within"].sum())
    alone, unreached = df[df["status"] == CR.ALONE], _cells(df, CR.UNREACHED)
    top, who = together
    out = [f"Under the chosen calibration (its verification on fresh worlds), {within} of the {n} static cells lie "
           f"within 20% of the paper (1/1.2 <= ours / paper <= 1.2, D145); the issue's target, every cell within "
           f"20%, is {'met' if within == n else 'not met'}.",
           f"{len(alone)} more can each be reached alone, not together: some one of the {n_candidates} candidates "
           f"the search stored has the cell within 20%, the chosen does not: {_listed(list(alone['cell']))}.",
           (f"{len(unreached)} cannot be reached within the searched space (no stored candidate has them within "
            f"20%): {_listed(unreached)}." if unreached else
            "Every cell is within 20% at some stored candidate: none is out of reach within the searched space."),
           f"No candidate has more than {top} of the {n} cells within 20% together ({', '.join(who)}); the "
           f"chosen has {within}. Each candidate's cells are of its own stage's worlds, fewer than the verification's, "
           f"and its score also counts the paper's orderings ({'; '.join(about(w) for w in who)})."]
    for r in alone.itertuples():
        pulls = [p for p in str(r.pulls_against).split("; ") if p]
        shown = "; ".join(pulls[:CR.SHOWN_PULLS]) + ("; ..." if len(pulls) > CR.SHOWN_PULLS else "")
        out.append(f"{r.cell} (ratio {r.ratio:.3f}) is reached at {r.reaching_candidate} (ratio "
                   f"{r.reaching_ratio:.3f}), where it pulls against "
                   + (f"{len(pulls)} cell{'s' if len(pulls) > 1 else ''}: {shown} (each one's rise in "
                      "|log(ours / paper)| over the chosen)." if pulls
                      else "no cell by more than another 20% factor (D146)."))
    return out


def residuals_section(doc: Document, tables: Path, figures, path: Path | None = None,
                      paper: dict | None = None) -> bool:
    """The calibration's residuals (a part of the calibration section), read from ``path`` (None:
    ``CALIBRATION_JSON``) against ``paper`` (None: Tables 2-3's static cells); True when the calibration was
    there."""
    doc.h(3, "The calibration's residuals")
    path = CALIBRATION_JSON if path is None else Path(path)
    got = read_calibration(path)
    if got is None:
        (Path(tables) / TABLE).unlink(missing_ok=True)
        doc.p(f"Not shown: no calibration output at `{Path(path).as_posix()}` (`sins calibrate` writes it).")
        return False
    paper = CR.paper_cells(paper_tables()) if paper is None else paper
    df = CR.residuals(got, paper)
    write_csv(df, Path(tables) / TABLE)
    n_candidates = len(CR.candidates(got))
    doc.p("Each static cell of Tables 2-3 (every estimator but time) as ours / paper under the chosen calibration "
          f"(`docs/calibration.json`'s verification), and the closest any of the {n_candidates} candidates the "
          "search stored came (D145; one row per cell in `tables/calibration_residuals.csv`). A cell reached "
          "alone but not by the chosen pulls against the cells that its reaching candidate, the one costing "
          "the others least, moves more than another 20% factor away from the paper (D146).")
    for s in sentences(df, CR.most_together(got, paper), n_candidates, lambda name: _about(got, name)):
        doc.p(s)
    doc.table(["cell", "paper", "ours", "ratio", "status", "closest candidate", "its ratio"],
              [[r.cell, f"{r.paper:g}", f"{r.ours:.3g}", f"{r.ratio:.3f}", r.status, r.closest_candidate,
                f"{r.closest_ratio:.3f}"] for r in df.itertuples()], right={1, 2, 3, 6})
    fig_tradeoff(got, paper, figures)
    doc.figure(f"figures/{STEM}.png", "The static cells (rows) under the chosen calibration's verification (left of "
               "the line) and at every candidate the search stored (by score, lowest left; the chosen's own "
               "stage-3 entry boxed): red above the paper, blue below, a dot within 20%.",
               svg=figures.svg_link(STEM))
    return True
