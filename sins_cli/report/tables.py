"""The report's tables: provenance, the paper's Tables 2-3 beside ours, every experiment's final estimators.

Each cell of Tables 2-3 (section 3.2) is the mean over replications of an estimator of
section 3.1 computed per replication over the whole world sequence, with the half-width
of its 95% Student-t CI (``sins_cli.analysis.estimators.mean_ci``), beside the paper's value.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from sins_cli.analysis import formatting

from sins_cli.analysis.estimators import (DEFAULT_SETTINGS, ESTIMATORS, LABELS, EstimatorSettings,
                                          cpu_time_per_replication, mean_ci, per_replication)
from sins_cli.analysis.worlds import sequence_of
from sins_cli.report.document import Document, prose
from sins_cli.report.results import (PAPER_SYSTEMS, Results, paper_tables, point_key, safe_name, set1_systems,
                                     write_csv)

SHORT = {"percent_solved": "solved %", "avg_steps": "steps", "avg_distance": "distance",
         "avg_actual_optimal": "actual/optimal", "avg_virtual_collisions": "virtual collisions",
         "avg_time_ms": "time, ms"}


def fmt_ci(mean: float, half: float, estimator: str) -> str:
    """An estimator's mean ± CI half-width with the decimals of Tables 2-3."""
    return formatting.mean_ci(mean, half, formatting.DECIMALS.get(estimator, 2))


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


def provenance_section(doc: Document, res: Results) -> None:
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
    doc.p(prose("paper_provenance", experiments=", ".join(res.experiments), date=report_date(res)))
    doc.table(["experiment", "tasks", "config hash (all tasks)", "git commit", "root seed", "replications",
               "worlds per sequence", "created"], rows, right={1, 4, 5})
    for pk, exps in sorted(packages.items()):
        versions = ", ".join(f"{k} {v}" for k, v in sorted(json.loads(pk).items()))
        doc.p(f"Package versions ({', '.join(exps)}): {versions}.")
    doc.p(prose("paper_provenance_hash"))


def write_task_tables(res: Results, tables: Path) -> None:
    for e in res.present():
        rows = [{"task": k, **{f: v.get(f) for f in ("system", "point", "sequence", "replication", "rows",
                                                     "config_hash")}}
                for k, v in sorted(res.manifests[e].get("tasks", {}).items())]
        write_csv(pd.DataFrame(rows), tables / f"tasks_{safe_name(e)}.csv")


# --- Tables 2 and 3 ----------------------------------------------------------------------------------

def paper_table(df: pd.DataFrame, clutter: float, table_no: int, *,
                settings: EstimatorSettings = DEFAULT_SETTINGS, timing: pd.DataFrame | None = None) -> pd.DataFrame:
    """Table 2 (15%) or Table 3 (50%): each estimator x system, our mean and 95% CI over replications
    (``mean_ci`` of ``per_replication``) beside the paper's value. The time per world is the CPU time of the
    timing run (``timing``'s rows, ``estimators.cpu_times``: its replications, each world's fastest repeat)
    when given, else set 1's wall time; the column ``time_source`` says which."""
    paper = paper_tables()
    paper = paper[paper["table"] == table_no].set_index("estimator")
    seq = sequence_of(df, clutter)
    systems = set1_systems(df)
    reps = per_replication(df[df["sequence"] == seq], keys=("point",), settings=settings)
    cpu = None
    if timing is not None and len(timing) and np.isclose(timing["clutter"], clutter).any():
        cpu = cpu_time_per_replication(timing, sequence_of(timing, clutter))
    rows = []
    for est in ESTIMATORS:
        for name in PAPER_SYSTEMS:
            point = systems.get(name)
            table = cpu if est == "avg_time_ms" and cpu is not None else reps
            g = table[table["point"] == point] if point is not None else table.iloc[0:0]
            m, h = mean_ci(g[est]) if len(g) else (float("nan"), float("nan"))
            rows.append({"table": table_no, "clutter": clutter, "sequence": seq, "estimator": est, "system": name,
                         "point": point or "", "replications": int(len(g)), "mean": m, "ci95": h,
                         "paper": float(paper.loc[est, name]) if est in paper.index else float("nan"),
                         "time_source": ("" if est != "avg_time_ms" else
                                         TIMING_SOURCE if cpu is not None else WALL_SOURCE)})
    return pd.DataFrame(rows)


TIMING_SOURCE = "cpu (timing run)"  # the time column's source in table2.csv / table3.csv
WALL_SOURCE = "wall (set 1)"


def paper_table_section(doc: Document, table: pd.DataFrame, table_no: int, clutter: float) -> None:
    """Table 2 or 3 in the report: each estimator, ours (mean ± CI) beside the paper's, per system."""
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
    others = table[table["estimator"] != "avg_time_ms"]
    n = int(others["replications"].max())
    sins_point = table[table["system"] == "sins"]["point"].iloc[0] or "missing"
    time = table[table["estimator"] == "avg_time_ms"]
    if "time_source" in table.columns and (time["time_source"] == TIMING_SOURCE).any():
        times = (f"Times are the CPU time per world of the world's control loop, read inside the compiled code, "
                 f"from the timing run ({int(time['replications'].max())} replications, every system in one "
                 "process, each world's fastest repeat, D65): only their ratios mean anything, and they are not "
                 "comparable with the paper's.")
    else:
        times = ("Times are set 1's wall time per world (no timing run in these results), moved by whatever else "
                 "the machine did, and not comparable with the paper's.")
    doc.h(3, f"Table {table_no}: final performance at {clutter:.0%} clutter")
    doc.table(header, rows, right=set(range(1, len(header))))
    doc.p(prose("paper_table_note", replications=n, sins_point=sins_point, times=times))


# --- final tables of every experiment ---------------------------------------------------------------

def final_estimators(df: pd.DataFrame, *, settings: EstimatorSettings = DEFAULT_SETTINGS) -> pd.DataFrame:
    """Per (sequence, point): each estimator's mean and 95% CI over replications."""
    reps = per_replication(df, keys=("sequence", "point"), settings=settings)
    rows = []
    for (seq, point), g in reps.groupby(["sequence", "point"], sort=True):
        row = {"sequence": seq, "point": point, "replications": int(len(g))}
        for e in ESTIMATORS:
            row[e], row[e + "_ci95"] = mean_ci(g[e])
        rows.append(row)
    out = pd.DataFrame(rows)
    out["_k"] = out["point"].map(point_key)
    return out.sort_values(["sequence", "_k"]).drop(columns="_k").reset_index(drop=True)


def final_table_section(doc: Document, experiment: str, table: pd.DataFrame) -> None:
    """One experiment's final estimators (mean ± CI over replications), one row per sequence and point."""
    header = ["sequence", "point", "reps"] + [SHORT[e] for e in ESTIMATORS]
    rows = [[r["sequence"], r["point"], r["replications"]] + [fmt_ci(r[e], r[e + "_ci95"], e) for e in ESTIMATORS]
            for _, r in table.iterrows()]
    doc.h(3, f"{experiment}: final estimators")
    doc.table(header, rows, right=set(range(2, len(header))))
