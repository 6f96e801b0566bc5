"""Why our numbers differ from the paper's: every cell of Tables 2-3 (section 3.2) attributed (D143, D144).

A cell is one (table, clutter, estimator, system). ``attribute(values, paper, kinds, overrides)`` takes each
condition's per-replication values of every cell (the robustness grid's conditions: the baseline, the other
root seeds, the readings) and returns two frames: ``conditions`` (one row per cell and condition: its value,
its ratio to the paper, how far it moves the cell toward the paper, its effect against the baseline with a 95%
interval) and ``cells`` (one row per cell: ours, the paper's, the ratio, whether it is outside [0.8, 1.25], the
condition that moves it most toward the paper and what it leaves, and the cause D144's rule names). Pure
functions of frames: no file is read here.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import stats

BAND = (0.8, 1.25)  # D143: a cell's ratio ours / paper inside this is not attributed
TIME = "avg_time_ms"  # another machine's (D21): never attributed
STATICS = ("static15", "static50", "staticH")
CLUTTER_STATIC = {0.15: "static15", 0.5: "static50"}  # D144: the static system the paper sets SINS beside
READING_KINDS = ("reading", "check")  # a check: a reading that reruns no task (it may read an estimator anew)
SEED_KIND = "seed"
BASELINE = "baseline"
WORLD_KEYS = ("world.", "robot.")  # D144: a reading of these alone is the world reconstruction

NA = "n/a"
NONE = "none"
CALIBRATION = "the calibration"
UNEXPLAINED = "unexplained"
PAIRED, WELCH = "paired t", "Welch t"

CELL = ["table", "clutter", "estimator", "system"]
CONDITION_COLUMNS = CELL + ["condition", "kind", "replications", "value", "ratio", "toward", "effect",
                            "effect_lo", "effect_hi", "ci_method"]
CELL_COLUMNS = CELL + ["replications", "ours", "paper", "ratio", "outside", "best_condition", "best_value",
                       "best_effect", "effect_lo", "effect_hi", "best_ci_method", "left", "cause", "cause_kind",
                       "cause_condition", "cause_effect", "cause_left"]


def inside(ratio: float, band: tuple = BAND) -> bool:
    """Whether a ratio lies in the band (its ends included); NaN is not inside."""
    return bool(np.isfinite(ratio) and band[0] <= ratio <= band[1])


def distance(ratio: float) -> float:
    """|log(ratio)|: how far a value is from the paper's, either way (inf at 0, NaN when unknown)."""
    if ratio != ratio:
        return float("nan")
    if ratio <= 0:
        return float("inf")
    return abs(math.log(ratio))


def paired_t(base: pd.Series, cond: pd.Series) -> tuple[float, float, float]:
    """(mean of cond - base, 95% CI) over the replication indices both have, Student's t on the differences
    (D143: a reading runs the baseline's worlds, replication by replication)."""
    d = (cond - base).dropna()
    if len(d) == 0:
        return float("nan"), float("nan"), float("nan")
    m = float(d.mean())
    if len(d) < 2:
        return m, float("nan"), float("nan")
    half = float(stats.t.ppf(0.975, len(d) - 1)) * float(d.std(ddof=1)) / math.sqrt(len(d))
    return m, m - half, m + half


def welch_t(base: pd.Series, cond: pd.Series) -> tuple[float, float, float]:
    """(mean(cond) - mean(base), 95% CI) by Welch's t (D143: another root seed runs other worlds)."""
    a, b = base.dropna().to_numpy(float), cond.dropna().to_numpy(float)
    if not len(a) or not len(b):
        return float("nan"), float("nan"), float("nan")
    m = float(b.mean() - a.mean())
    if len(a) < 2 or len(b) < 2:
        return m, float("nan"), float("nan")
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    se = math.sqrt(va + vb)
    if se == 0:
        return m, m, m
    df = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
    half = float(stats.t.ppf(0.975, df)) * se
    return m, m - half, m + half


def paper_value(paper: pd.DataFrame, table: int, estimator: str, system: str) -> float:
    """The paper's printed value of one cell (``paper_tables.csv``'s wide form), NaN when it has none."""
    row = paper[(paper["table"] == table) & (paper["estimator"] == estimator)]
    if not len(row) or system not in row.columns:
        return float("nan")
    return float(row[system].iloc[0])


def is_world_reading(overrides) -> bool:
    """Every override of the reading is a world or robot key (D144: the world reconstruction)."""
    keys = [str(o).split("=", 1)[0].lstrip("+~") for o in overrides or ()]
    return bool(keys) and all(k.startswith(WORLD_KEYS) for k in keys)


def condition_rows(values: pd.DataFrame, paper: pd.DataFrame, kinds: dict) -> pd.DataFrame:
    """One row per cell and condition (D143). ``values``: columns table, clutter, estimator, system,
    condition, replication, value (the baseline's among them); ``kinds``: condition -> its kind."""
    rows = []
    for key, cell in values.groupby(CELL, sort=False):
        table, _clutter, est, system = key
        p = paper_value(paper, int(table), est, system)
        by_cond = {c: g.set_index("replication")["value"].astype(float).sort_index()
                   for c, g in cell.groupby("condition", sort=False)}
        base = by_cond.get(BASELINE)
        if base is None:
            continue
        ours = float(base.mean())
        for cond, v in by_cond.items():
            kind = kinds.get(cond, BASELINE if cond == BASELINE else "")
            value = float(v.mean()) if len(v.dropna()) else float("nan")
            row = dict(zip(CELL, key), condition=cond, kind=kind, replications=int(len(v.dropna())), value=value,
                       ratio=float("nan"), toward=float("nan"), effect=float("nan"), effect_lo=float("nan"),
                       effect_hi=float("nan"), ci_method="")
            if est != TIME:
                row["ratio"] = _ratio(value, p)
                row["toward"] = distance(_ratio(ours, p)) - distance(row["ratio"])
                if cond != BASELINE:
                    method = WELCH if kind == SEED_KIND else PAIRED
                    e, lo, hi = (welch_t if method == WELCH else paired_t)(base, v)
                    row.update(effect=e, effect_lo=lo, effect_hi=hi, ci_method=method)
            rows.append(row)
    return pd.DataFrame(rows, columns=CONDITION_COLUMNS)


def _ratio(value: float, paper: float) -> float:
    if value != value or paper != paper or paper == 0:
        return float("nan")
    return float(value / paper)


def _toward_paper(effect: float, lo: float, hi: float, ours: float, paper: float) -> bool:
    """The effect's interval excludes zero on the side of the paper's value."""
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return False
    return (lo > 0 and paper > ours) or (hi < 0 and paper < ours)


def cause_of(cell: dict, conds: pd.DataFrame, static_ratio: float, overrides: dict,
             band: tuple = BAND) -> dict:
    """D144's cause of one cell: cause, cause_kind, cause_condition, cause_effect, cause_left.
    ``conds``: the cell's condition rows; ``static_ratio``: the ratio of the static system of its clutter on the
    same estimator (for a SINS or random cell)."""
    nan = float("nan")
    if cell["estimator"] == TIME:
        return dict(cause=NA, cause_kind=NA, cause_condition="", cause_effect=nan, cause_left=nan)
    r = cell["ratio"]
    if inside(r, band) or r != r:
        return dict(cause="", cause_kind="", cause_condition="", cause_effect=nan, cause_left=nan)
    ok = conds[conds["kind"].isin(READING_KINDS)]
    ok = ok[[inside(x, band) and _toward_paper(e, lo, hi, cell["ours"], cell["paper"])
             for x, e, lo, hi in zip(ok["ratio"], ok["effect"], ok["effect_lo"], ok["effect_hi"])]]
    if len(ok):
        best = ok.iloc[int(np.argmin([distance(x) for x in ok["ratio"]]))]
        name = str(best["condition"])
        world = is_world_reading(overrides.get(name))
        return dict(cause=f"the world reconstruction ({name})" if world else f"reading {name}",
                    cause_kind="world" if world else "reading", cause_condition=name,
                    cause_effect=_ratio(best["value"], cell["ours"]), cause_left=float(best["ratio"]))
    if cell["system"] in STATICS:
        return dict(cause=CALIBRATION, cause_kind="calibration", cause_condition=cell["system"], cause_effect=r,
                    cause_left=nan)
    static = CLUTTER_STATIC.get(round(float(cell["clutter"]), 2))
    rs = static_ratio
    if (static and np.isfinite(rs) and rs > 0 and r > 0 and np.sign(math.log(rs)) == np.sign(math.log(r))
            and distance(rs) >= distance(r) / 2 and inside(r / rs, band)):
        return dict(cause=f"{CALIBRATION} ({static})", cause_kind="calibration", cause_condition=static,
                    cause_effect=rs, cause_left=r / rs)
    return dict(cause=UNEXPLAINED, cause_kind=UNEXPLAINED, cause_condition="", cause_effect=nan, cause_left=r)


def attribute(values: pd.DataFrame, paper: pd.DataFrame, kinds: dict, overrides: dict | None = None,
              band: tuple = BAND) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(cells, conditions): every cell of Tables 2-3 attributed (D143, D144). ``overrides``: a reading's name ->
    its overrides (whether it is a reading of the world)."""
    overrides = overrides or {}
    conds = condition_rows(values, paper, kinds)
    base = conds[conds["condition"] == BASELINE].set_index(CELL)
    cells = []
    for key, b in base.iterrows():
        table, clutter, est, system = key
        mine = conds[(conds["table"] == table) & (conds["estimator"] == est) & (conds["system"] == system)]
        others = mine[mine["condition"] != BASELINE]
        p = paper_value(paper, int(table), est, system)
        row = dict(zip(CELL, key), replications=int(b["replications"]), ours=float(b["value"]), paper=p,
                   ratio=float("nan") if est == TIME else float(b["ratio"]))
        row["outside"] = bool(est != TIME and np.isfinite(row["ratio"]) and not inside(row["ratio"], band))
        moves = others[[est != TIME and np.isfinite(t) and t > 0 for t in others["toward"]]]
        if len(moves):
            best = moves.iloc[int(np.argmax(moves["toward"].to_numpy()))]
            row.update(best_condition=str(best["condition"]), best_value=float(best["value"]),
                       best_effect=float(best["effect"]), effect_lo=float(best["effect_lo"]),
                       effect_hi=float(best["effect_hi"]), best_ci_method=str(best["ci_method"]),
                       left=float(best["ratio"]))
        else:
            row.update(best_condition=NA if est == TIME else NONE, best_value=float("nan"),
                       best_effect=float("nan"), effect_lo=float("nan"), effect_hi=float("nan"), best_ci_method="",
                       left=row["ratio"])
        static = CLUTTER_STATIC.get(round(float(clutter), 2))
        rs = (float(base.loc[(table, clutter, est, static), "ratio"])
              if static and (table, clutter, est, static) in base.index else float("nan"))
        row.update(cause_of(row, others, rs, overrides, band))
        cells.append(row)
    return pd.DataFrame(cells, columns=CELL_COLUMNS), conds


def claim_causes(cells: pd.DataFrame, reads: dict) -> dict:
    """claim id -> the distinct causes of the outside cells it reads ("; "-joined), none when all are inside.
    ``reads``: claim id -> its cells as (clutter, estimator, system) triples."""
    out = {}
    out_cells = cells[cells["outside"]]
    index = {(round(float(c), 2), e, s): cause for c, e, s, cause in
             zip(out_cells["clutter"], out_cells["estimator"], out_cells["system"], out_cells["cause"])}
    for claim, triples in reads.items():
        got = [index[(round(float(c), 2), e, s)] for c, e, s in triples if (round(float(c), 2), e, s) in index]
        got = list(dict.fromkeys(g for g in got if g))
        if got:
            out[claim] = "; ".join(got)
    return out


def claim_reads(claims: list) -> dict:
    """claim id -> the cells (clutter, estimator, system) its comparisons read, from their labels ("c15 steps,
    sins / static15", ``claims_set1``); a claim with none (sets 2-4, the time) is left out."""
    import re

    from sins_cli.analysis.vs_paper import ESTIMATOR, LABEL

    systems = STATICS + ("random", "sins")
    out = {}
    for c in claims:
        got = []
        for comp in getattr(c, "comparisons", ()):
            m = LABEL.match(str(comp.label))
            est = ESTIMATOR.get(m["est"]) if m else None
            if est is None:
                continue
            for clutter in (int(x) / 100.0 for x in re.findall(r"c(\d+)", m["seqs"])):
                got += [(clutter, est, s) for s in (m["a"], m["b"]) if s in systems]
        if got:
            out[c.id] = list(dict.fromkeys(got))
    return out
