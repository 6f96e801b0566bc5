"""The calibration's residuals (D145, D146), from what ``sins calibrate`` stored (``docs/calibration.json``).

A static cell is one system x one clutter x one estimator of Tables 2-3 but time: 30 cells. For each:
the chosen calibration's ratio ours / paper (its verification), whether it lies within 20%
(|log ratio| <= log 1.2), the closest any stored candidate of the search came, and so whether the cell is
within, reachable alone (some candidate has it within 20%, the chosen does not) or cannot be reached (no
candidate has it, within the searched space). A cell reachable alone gets its reaching candidate (the one
that costs the other cells least) and the cells it pulls against there (those moved more than another 20%
factor away from the paper than under the chosen). Pure functions of the stored dict and the paper's
numbers: nothing here reads a file or runs a world.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

SYSTEMS = ("static15", "static50", "staticH")
CLUTTERS = (0.15, 0.5)
CELLS = ("solved", "steps", "distance", "ratio", "collisions")  # the calibration's names of the estimators
ESTIMATOR = {"solved": "percent_solved", "steps": "avg_steps", "distance": "avg_distance",
             "ratio": "avg_actual_optimal", "collisions": "avg_virtual_collisions"}  # paper_tables.csv's names
STAGES = ("stage1", "stage2", "stage3")
BAND = math.log(1.2)  # within 20%: |log(ours / paper)| <= log 1.2 (D145)
FLOOR = 1e-9  # ours floored so that its log is finite (D145)
SHOWN_PULLS = 3  # the cells a sentence names per pulling cell (the table lists them all)
WITHIN, ALONE, UNREACHED = "within 20%", "reachable alone", "cannot be reached"


def cell_keys() -> list[tuple]:
    """The 30 cells as (system, clutter, estimator), in the table's order: system, clutter, estimator."""
    return [(s, c, k) for s in SYSTEMS for c in CLUTTERS for k in CELLS]


def cell_label(cell: tuple) -> str:
    s, c, k = cell
    return f"{s} {int(round(c * 100))}% {k}"


def paper_cells(tables: pd.DataFrame) -> dict:
    """The paper's static cells, (system, clutter, estimator) -> value, from Tables 2-3's long form (one row
    per table, clutter and estimator, one column per system: ``paper_tables.csv``)."""
    out = {}
    for s, c, k in cell_keys():
        rows = tables[(np.isclose(tables["clutter"].astype(float), c)) & (tables["estimator"] == ESTIMATOR[k])]
        if len(rows) != 1 or s not in rows:
            raise ValueError(f"the paper's tables have no single {ESTIMATOR[k]} row of {s} at {c:.0%} clutter")
        out[(s, c, k)] = float(rows.iloc[0][s])
    return out


def _stats_of(stats: dict, where: str) -> dict:
    """A stored ``stats`` ({"<clutter>|<system>": {estimator: value}}) as (system, clutter, estimator) -> value."""
    out = {}
    if not isinstance(stats, dict):
        raise ValueError(f"{where}: no stats")
    for s, c, k in cell_keys():
        row = next((v for key, v in stats.items() if _key_is(key, c, s)), None)
        if not isinstance(row, dict) or k not in row:
            raise ValueError(f"{where}: no {k} of {s} at {c:.0%} clutter")
        out[(s, c, k)] = float(row[k])
    return out


def _key_is(key: str, clutter: float, system: str) -> bool:
    c, _, s = str(key).partition("|")
    try:
        return s == system and math.isclose(float(c), clutter)
    except ValueError:
        return False


def log_ratios(stats: dict, paper: dict, where: str = "stats") -> dict:
    """(system, clutter, estimator) -> log(ours / paper), ours floored at ``FLOOR``."""
    ours = _stats_of(stats, where)
    out = {}
    for cell in cell_keys():
        if not paper.get(cell, 0) > 0:
            raise ValueError(f"the paper's {cell_label(cell)} is not a positive number")
        out[cell] = math.log(max(ours[cell], FLOOR) / paper[cell])
    return out


def candidates(calibration: dict) -> list[tuple[str, dict]]:
    """Every stored candidate as (its name, ``stage1[7]`` style, its entry): stage 1, 2, 3, each in list order."""
    out = []
    for stage in STAGES:
        entries = calibration.get(stage)
        if not isinstance(entries, list):
            raise ValueError(f"the calibration has no list {stage}")
        out += [(f"{stage}[{i}]", e) for i, e in enumerate(entries)]
    if not out:
        raise ValueError("the calibration stores no candidate")
    return out


def chosen_name(calibration: dict) -> str:
    """The stage-3 entry the search chose: the lowest score (the first on a tie, as ``min`` picks)."""
    entries = calibration.get("stage3") or []
    if not entries:
        raise ValueError("the calibration has no stage-3 entry to choose from")
    best = min(range(len(entries)), key=lambda i: float(entries[i]["score"]))
    return f"stage3[{best}]"


def logs(calibration: dict, paper: dict) -> tuple[dict, dict]:
    """(the chosen calibration's log ratios, from its verification; candidate name -> its log ratios)."""
    if "verification" not in calibration:
        raise ValueError("the calibration has no verification")
    chosen = log_ratios(calibration["verification"], paper, "verification")
    return chosen, {name: log_ratios(e.get("stats"), paper, name) for name, e in candidates(calibration)}


def _worsening(cand: dict, chosen: dict, cell: tuple) -> dict:
    """Every other cell -> how much farther from the paper (in |log|) it lies at the candidate than chosen."""
    return {b: abs(cand[b]) - abs(chosen[b]) for b in cell_keys() if b != cell}


def reaching(cell: tuple, chosen: dict, cands: dict) -> tuple[str, dict] | None:
    """D146's reaching candidate of a cell: among the candidates with it within 20%, the least total worsening
    of the other cells (ties: the closer on the cell, then the earlier); (its name, other cell -> worsening)
    or None when no candidate reaches it."""
    best = None
    for order, (name, lr) in enumerate(cands.items()):
        if abs(lr[cell]) > BAND:
            continue
        w = _worsening(lr, chosen, cell)
        key = (sum(max(0.0, v) for v in w.values()), abs(lr[cell]), order)
        if best is None or key < best[0]:
            best = (key, name, w)
    return None if best is None else (best[1], best[2])


def pulled(worsening: dict) -> list[tuple[tuple, float]]:
    """The cells a cell pulls against at its reaching candidate: worsened by more than log 1.2, largest first
    (ties in the table's order)."""
    keys = cell_keys()
    got = [(b, w) for b, w in worsening.items() if w > BAND]
    return sorted(got, key=lambda bw: (-bw[1], keys.index(bw[0])))


def residuals(calibration: dict, paper: dict) -> pd.DataFrame:
    """One row per static cell: its paper value and the chosen's ratio, whether within 20%, the closest
    candidate and its ratio, the cell's status (within 20%, reachable alone, cannot be reached) and, when
    reachable alone, its reaching candidate, that candidate's ratio on it, the total worsening there and the
    cells it pulls against (``label (+worsening in log)``, "; "-joined)."""
    chosen, cands = logs(calibration, paper)
    names = list(cands)
    rows = []
    for cell in cell_keys():
        s, c, k = cell
        closest = min(names, key=lambda n: (abs(cands[n][cell]), names.index(n)))
        within = abs(chosen[cell]) <= BAND
        reach = None if within else reaching(cell, chosen, cands)
        status = WITHIN if within else (ALONE if reach is not None else UNREACHED)
        pulls = pulled(reach[1]) if reach else []
        rows.append({
            "system": s, "clutter": c, "estimator": ESTIMATOR[k], "cell": cell_label(cell), "paper": paper[cell],
            "ours": paper[cell] * math.exp(chosen[cell]), "ratio": math.exp(chosen[cell]), "within": within,
            "closest_candidate": closest, "closest_ratio": math.exp(cands[closest][cell]),
            "reachable_alone": any(abs(lr[cell]) <= BAND for lr in cands.values()), "status": status,
            "reaching_candidate": reach[0] if reach else "",
            "reaching_ratio": math.exp(cands[reach[0]][cell]) if reach else float("nan"),
            "reaching_cost": sum(max(0.0, v) for v in reach[1].values()) if reach else float("nan"),
            "pulls_against": "; ".join(f"{cell_label(b)} (+{w:.2f})" for b, w in pulls),
        })
    return pd.DataFrame(rows)


def most_together(calibration: dict, paper: dict) -> tuple[int, list[str]]:
    """The most cells one candidate has within 20% together, and the candidates that have that many."""
    _, cands = logs(calibration, paper)
    counts = {n: sum(abs(v) <= BAND for v in lr.values()) for n, lr in cands.items()}
    top = max(counts.values())
    return top, [n for n, v in counts.items() if v == top]


def tradeoff_matrix(calibration: dict, paper: dict) -> tuple[list[str], list[str], np.ndarray, str]:
    """The figure's data: the cells' labels (rows), the columns' names (the chosen's verification first, then
    every candidate by score, lowest first, ties in stored order), log(ours / paper) as rows x columns, and
    the name of the chosen's own stage-3 entry among the columns."""
    chosen, cands = logs(calibration, paper)
    score = {name: float(e.get("score", float("inf"))) for name, e in candidates(calibration)}
    order = sorted(cands, key=lambda n: (score[n], list(cands).index(n)))
    columns = ["verification", *order]
    values = np.array([[chosen[cell], *[cands[n][cell] for n in order]] for cell in cell_keys()])
    return [cell_label(cell) for cell in cell_keys()], columns, values, chosen_name(calibration)
