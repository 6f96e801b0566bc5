"""Why our numbers differ from the paper's: every cell of Tables 2-3 (section 3.2) under every condition of the
robustness grid, and the cause D144's rule names (D143, D144).

``write_attribution`` (called by ``build_robustness``) reads each condition's set 1 (and timing run), computes
every cell per replication as Tables 2-3 do (``per_replication``, each condition's own estimator settings), has
``sins_cli.analysis.attribution`` attribute them, and stores ``results_dir/robustness/attribution.parquet`` (one
row per cell) and ``attribution_conditions.parquet`` (one row per cell and condition). ``attribution_section``
(the paper report's) draws them: ``tables/attribution.csv``, ``tables/attribution_conditions.csv``,
``figures/attribution.png`` (cells x conditions, coloured by log(value / paper)) and the section, whose every
sentence is counted from the table. Without the grid's files it says to run ``sins robustness``; when the
stored baseline is not these results' Tables 2-3, it says the attribution is stale.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from sins_cli.analysis import attribution as A
from sins_cli.analysis.estimators import (DEFAULT_SETTINGS, ESTIMATORS, LABELS, EstimatorSettings,
                                          cpu_time_per_replication, per_replication)
from sins_cli.analysis.worlds import NotRun, sequence_of
from sins_cli.model.files import write_table
from sins_cli.report.document import Document
from sins_cli.report.results import PAPER_SYSTEMS, paper_tables, set1_systems, write_csv
from sins_cli.report.tables import SHORT

HEADING = "Why our numbers differ from the paper's"  # the verdict summary links it (``verdict_summary.WHY_HEADING``)
FILES = ("attribution", "attribution_conditions")
TABLES = ((0.15, 2), (0.5, 3))
RUN_GRID = "run `sins robustness`"


def _store(results_dir, name: str) -> Path:
    from sins_cli.report.robustness import store_path

    return store_path(results_dir, name)


# --- the cells of one condition --------------------------------------------------------------------------

def cell_values(set1: pd.DataFrame, timing: pd.DataFrame | None = None, *,
                settings: EstimatorSettings = DEFAULT_SETTINGS) -> pd.DataFrame:
    """Every cell of Tables 2-3 per replication (table, clutter, estimator, system, replication, value), as
    ``tables.paper_table`` computes them: the time from the timing run's CPU time when there is one."""
    rows = []
    systems = set1_systems(set1)
    for clutter, table in TABLES:
        try:
            seq = sequence_of(set1, clutter)
        except NotRun:
            continue
        reps = per_replication(set1[set1["sequence"] == seq], keys=("point",), settings=settings)
        cpu = None
        if timing is not None and len(timing) and np.isclose(timing["clutter"], clutter).any():
            cpu = cpu_time_per_replication(timing, sequence_of(timing, clutter))
        for est in ESTIMATORS:
            src = cpu if est == A.TIME and cpu is not None else reps
            for name in PAPER_SYSTEMS:
                point = systems.get(name)
                if point is None:
                    continue
                g = src[src["point"] == point]
                rows += [{"table": table, "clutter": clutter, "estimator": est, "system": name,
                          "replication": int(r), "value": float(v)} for r, v in zip(g["replication"], g[est])]
    return pd.DataFrame(rows, columns=["table", "clutter", "estimator", "system", "replication", "value"])


def settings_of(base: EstimatorSettings, overrides) -> EstimatorSettings:
    """The estimator settings under a condition: ``estimators.<field>=<value>`` overrides replace the field."""
    got = {}
    for o in overrides or ():
        key, _, value = str(o).lstrip("+").partition("=")
        if key.startswith("estimators."):
            name = key[len("estimators."):]
            if name in {f.name for f in dataclasses.fields(EstimatorSettings)}:
                got[name] = value
    if "barn_collision_fails" in got:
        got["barn_collision_fails"] = str(got["barn_collision_fails"]).lower() in ("true", "1", "yes")
    return dataclasses.replace(base, **got) if got else base


def condition_values(cfg, conditions, derived) -> tuple[pd.DataFrame, dict, dict]:
    """(every condition's cells per replication, condition -> kind, condition -> overrides), the conditions
    whose claims the grid tests (not the peers')."""
    from sins_cli.report.results import load_results, role_of

    base = EstimatorSettings.of(cfg.estimators)
    frames, kinds, overrides = [], {}, {}
    for cond in [c for c in conditions if c.kind in (A.BASELINE, A.SEED_KIND) + A.READING_KINDS]:
        experiments = [e for _s, e, _t in derived[cond.name] if role_of(e) in ("set1", "timing")]  # all it reads
        data = load_results(cfg.results_dir, experiments).by_role()
        if "set1" not in data:
            continue
        v = cell_values(data["set1"], data.get("timing"), settings=settings_of(base, cond.overrides))
        frames.append(v.assign(condition=cond.name))
        kinds[cond.name], overrides[cond.name] = cond.kind, list(cond.overrides)
    values = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(
        columns=["table", "clutter", "estimator", "system", "replication", "value", "condition"])
    return values, kinds, overrides


def write_attribution(cfg, conditions, derived) -> tuple[pd.DataFrame, pd.DataFrame] | None:
    """Attribute every cell (D143, D144) and store the two tables beside the grid's; None (and no file) when no
    condition has a set 1."""
    values, kinds, overrides = condition_values(cfg, conditions, derived)
    for name in FILES:
        _store(cfg.results_dir, name).unlink(missing_ok=True)
    if not len(values) or A.BASELINE not in set(values["condition"]):
        return None
    cells, conds = A.attribute(values, paper_tables(), kinds, overrides)
    store_attribution(cfg.results_dir, cells, conds)
    return cells, conds


def store_attribution(results_dir, cells: pd.DataFrame, conds: pd.DataFrame) -> None:
    """``attribution.parquet`` and ``attribution_conditions.parquet`` beside the grid's other tables."""
    for name, df in zip(FILES, (cells, conds)):
        write_table(pa.Table.from_pandas(df, preserve_index=False), _store(results_dir, name))


def read_attribution(results_dir) -> tuple[pd.DataFrame, pd.DataFrame] | None:
    """(cells, conditions) from the grid's store, None when either is missing."""
    paths = [_store(results_dir, n) for n in FILES]
    if not all(p.is_file() for p in paths):
        return None
    cells, conds = (pq.read_table(p).to_pandas() for p in paths)
    return cells, conds


def stale(cells: pd.DataFrame, set1: pd.DataFrame | None, settings: EstimatorSettings = DEFAULT_SETTINGS) -> bool:
    """The stored baseline is not these results' Tables 2-3 (any attributed cell's ours differs)."""
    if set1 is None:
        return True
    now = cell_values(set1, settings=settings)
    now = now[now["estimator"] != A.TIME].groupby(A.CELL[:1] + A.CELL[2:], sort=False)["value"].mean()
    kept = cells[cells["estimator"] != A.TIME].set_index(["table", "estimator", "system"])["ours"]
    if set(now.index) != set(kept.index):
        return True
    return not np.allclose(kept.loc[now.index].to_numpy(float), now.to_numpy(float), rtol=1e-9, equal_nan=True)


# --- the figure ------------------------------------------------------------------------------------------

def cell_label(r) -> str:
    return f"T{int(r['table'])} c{round(100 * float(r['clutter']))} {SHORT.get(r['estimator'], r['estimator'])}, {r['system']}"


def fig_attribution(cells: pd.DataFrame, conds: pd.DataFrame, figures, stem: str = "attribution") -> str:
    """Cells (rows, the time row left out) x conditions (columns), coloured by log(value / paper); a dot on
    each cell's best condition, the cause beside each row."""
    from matplotlib.colors import TwoSlopeNorm

    from sins_cli.report.figures import plt

    cells = cells[cells["estimator"] != A.TIME].reset_index(drop=True)
    names = list(dict.fromkeys(conds["condition"]))
    r = conds[conds["estimator"] != A.TIME].set_index(A.CELL + ["condition"])["ratio"]
    grid = np.array([[r.get(tuple(c[k] for k in A.CELL) + (n,), np.nan) for n in names]
                     for _i, c in cells.iterrows()], float)
    with np.errstate(divide="ignore", invalid="ignore"):
        logs = np.log(grid)
    lim = max(math.log(A.BAND[1]) * 2, float(np.nanmax(np.abs(logs[np.isfinite(logs)]))) if np.isfinite(logs).any()
              else 1.0)
    fig, ax = plt.subplots(figsize=(3.5 + 0.32 * len(names), 1.0 + 0.19 * len(cells)))
    im = ax.imshow(np.clip(logs, -lim, lim), cmap="RdBu_r", norm=TwoSlopeNorm(0.0, -lim, lim), aspect="auto")
    for i, c in cells.iterrows():
        if c["best_condition"] in names:
            ax.plot(names.index(c["best_condition"]), i, marker="o", ms=3, color="black")
        if c["cause"]:
            ax.text(len(names) - 0.3, i, str(c["cause"]), va="center", fontsize=6)
    ax.set_xticks(range(len(names)), names, rotation=70, ha="right", fontsize=7)
    ax.set_yticks(range(len(cells)), [cell_label(c) + (" *" if c["outside"] else "") for _i, c in cells.iterrows()],
                  fontsize=6)
    fig.colorbar(im, ax=ax, fraction=0.03, pad=0.35).set_label("log(value / paper)", fontsize=7)
    ax.set_title("Tables 2-3 under every condition: log(ours / paper); * outside [0.8, 1.25], dot: best condition",
                 fontsize=8)
    figures.save(fig, stem)
    return stem


# --- the section -----------------------------------------------------------------------------------------

def _num(x: float, digits: int = 3) -> str:
    return "n/a" if x is None or x != x else f"{x:.{digits}g}"


def _effect(r) -> str:
    if r["best_effect"] != r["best_effect"]:
        return ""
    ci = (f" [{_num(r['effect_lo'])}, {_num(r['effect_hi'])}] ({r['best_ci_method']})"
          if np.isfinite(r["effect_lo"]) else " (no interval)")
    return f"{r['best_effect']:+.3g}{ci}"


def _cause(r) -> str:
    if not r["cause"]:
        return ""
    eff = f", x{_num(r['cause_effect'])}" if r["cause_effect"] == r["cause_effect"] else ""
    left = f", {_num(r['cause_left'])} left" if r["cause_left"] == r["cause_left"] else ""
    return f"{r['cause']}{eff}{left}"


def summary_sentences(cells: pd.DataFrame) -> list[str]:
    """What the table says, counted from it: how many cells lie outside, and how many each kind of cause
    explains; for each SINS or random cell explained by the calibration, its factor and the static one."""
    att = cells[cells["estimator"] != A.TIME]
    out = att[att["outside"]]
    n_time = int((cells["estimator"] == A.TIME).sum())
    text = [f"{len(out)} of the {len(att)} cells of Tables 2-3 lie outside [{A.BAND[0]}, {A.BAND[1]}] of the "
            f"paper's value" + (f"; the {n_time} time cells are another machine's (n/a)." if n_time else ".")]
    if len(out):
        kinds = sorted(out["cause"].value_counts().items(), key=lambda kv: (-kv[1], kv[0]))
        parts = [f"{cause} {n}" for cause, n in kinds]
        text.append("Their causes by D144's rule: " + ", ".join(parts) + ".")
    for _i, r in out[(out["cause_kind"] == "calibration") & ~out["system"].isin(A.STATICS)].iterrows():
        text.append(f"{r['system']}'s {LABELS[r['estimator']]} at {r['clutter']:.0%} is {r['ratio']:.2f}x the "
                    f"paper's, {r['cause_condition']}'s {r['cause_effect']:.2f}x on the same worlds: "
                    f"{r['cause_left']:.2f}x is left to {r['system']}.")
    moved = out[out["best_condition"] != A.NONE]
    if len(out):
        text.append(f"{len(moved)} of the {len(out)} outside cells move toward the paper under some condition; "
                    f"{int(sum(A.inside(x) for x in moved['left']))} of them into the band.")
    return text


def partial_sentence(conds: pd.DataFrame, configured: dict | None) -> list[str]:
    """A sentence when the conditions are a subset of the configured grid (the grid store's ``configured``:
    its number of root seeds, the baseline's included, and of readings)."""
    if not configured:
        return []
    kinds = conds.drop_duplicates("condition")["kind"]
    seeds = int(kinds.isin([A.BASELINE, A.SEED_KIND]).sum())
    readings = int((kinds == "reading").sum())
    if seeds >= int(configured["seeds"]) and readings >= int(configured["readings"]):
        return []
    return [f"A partial grid: {seeds} of {configured['seeds']} root seeds and {readings} of "
            f"{configured['readings']} readings ({RUN_GRID} for the rest)."]


def attribution_section(doc: Document, res, tables: Path, figures, claims: list | None = None, *,
                        settings: EstimatorSettings = DEFAULT_SETTINGS) -> dict:
    """The section "Why our numbers differ from the paper's"; returns claim id -> the causes of the cells its
    comparisons read (for the verdict summary), empty without a current attribution."""
    doc.h(2, HEADING)
    got = read_attribution(res.results_dir)
    for name in FILES:  # nothing of an earlier build stays beside a section that does not show it
        (tables / f"{name}.csv").unlink(missing_ok=True)
    for ext in ("png", "svg"):
        (figures.path / f"attribution.{ext}").unlink(missing_ok=True)
    if got is None:
        doc.p(f"No attribution in these results: {RUN_GRID} to compute every cell of Tables 2-3 under every "
              "condition of the robustness grid.")
        return {}
    cells, conds = got
    if stale(cells, res.by_role().get("set1"), settings):
        doc.p(f"The stored attribution is of other results than these Tables 2-3 (stale): {RUN_GRID}.")
        return {}
    from sins_cli.report.robustness import read_store

    configured = (read_store(res.results_dir) or {}).get("configured")
    for line in summary_sentences(cells) + partial_sentence(conds, configured):
        doc.p(line)
    stem = fig_attribution(cells, conds, figures)
    doc.figure(f"figures/{stem}.png", f"{int((cells['estimator'] != A.TIME).sum())} cells of Tables 2-3 (rows) "
               f"under {conds['condition'].nunique()} conditions (columns).", svg=figures.svg_link(stem))
    att = cells[cells["estimator"] != A.TIME]
    doc.table(["table", "estimator", "system", "ours", "paper", "ours / paper", "best condition",
               "its effect [95% CI]", "left", "cause"],
              [[int(r["table"]), SHORT[r["estimator"]], r["system"], _num(r["ours"], 4), _num(r["paper"], 4),
                f"**{r['ratio']:.2f}**" if r["outside"] else _num(r["ratio"]), r["best_condition"], _effect(r),
                _num(r["left"]), _cause(r)] for _i, r in att.iterrows()], right={3, 4, 5, 8})
    doc.p("Every condition's value of every cell: `tables/attribution_conditions.csv`; the rule: D143, D144.")
    write_csv(cells, tables / "attribution.csv")
    write_csv(conds, tables / "attribution_conditions.csv")
    return A.claim_causes(cells, A.claim_reads(claims or []))
