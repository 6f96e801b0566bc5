"""Is there a reading under which the paper comes back? (``sins reachability``, D149)

The search runs SINS alone, at set 1's own point, under the defaults and under each reading
``analysis.reachability.draws`` picks from the space (every setting at once), on calibration worlds of their
own stream (never the report's), and measures each reading's distance from the paper's SINS cells of Tables
2-3. The winner then runs once on the report's worlds (set 1, the report's replications; the static and
random rows are the report's own, reused), and its claims are tested beside the defaults'. Everything goes
to ``results_dir/reachability/`` (Parquet): ``search``, ``cells`` and ``claims``; the paper report draws its
section from those files. The winner is labelled as fitted to the paper's SINS rows everywhere and never
becomes a default. Each reading is its own experiment (``reach_<draw>``), so an interrupted search resumes.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from sins_cli.analysis import reachability as RA
from sins_cli.config import ConfigError, compose_config

STORE = "reachability"
FITTED_EXPERIMENT = "set1_fitted"


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _own(overrides: list[str]) -> list[str]:
    for o in overrides:
        key = o.split("=", 1)[0].lstrip("+~")
        if key == "experiment" or key.startswith("experiment.") or key in RA.SPACE:
            raise ConfigError(f"{key}: the search sets it itself (D149); give only where the results go and how "
                              "it runs")
    return list(overrides)


def search_overrides(own: list[str], draw: int, reading: dict, worlds: int = RA.WORLDS,
                     replications: int = RA.REPLICATIONS) -> list[str]:
    return [*own, "experiment=set1", f"experiment.name=reach_{draw:03d}", f"experiment.world_stream={RA.STREAM}",
            "experiment.systems=[sins]", f"worlds={worlds}", f"replications={replications}",
            *RA.overrides_of(reading)]


def _run(overrides: list[str], quiet: bool):
    from sins_cli.run.stages import run_planned
    from sins_cli.run.tasks import plan_tasks

    cfg = compose_config(overrides)
    tasks = plan_tasks(cfg, overrides)
    run_planned(cfg, tasks, True)
    return cfg


def _sins_cells(results_dir, experiment: str, settings) -> tuple[dict, pd.DataFrame, dict]:
    from sins_cli.analysis.estimators import per_replication
    from sins_cli.run.store import read_verified

    _m, df = read_verified(results_dir, experiment)
    sins = df[df["point"].astype(str).str.startswith("sins-")]
    clutter_of = sins.groupby("sequence")["clutter"].first().to_dict()
    reps = per_replication(sins, keys=("sequence", "point"), settings=settings)
    return RA.cells_of(reps, clutter_of), reps, clutter_of


def paper_sins_cells() -> dict:
    from sins_cli.analysis.vs_paper import paper_tables

    t = paper_tables()
    return {(float(r.clutter), r.estimator): float(r.sins) for r in t.itertuples() if r.estimator in RA.CELLS}


def run(overrides: list[str], quiet: bool = False, log=_stderr, *, budget: int = RA.BUDGET, worlds: int = RA.WORLDS,
        replications: int = RA.REPLICATIONS) -> str:
    """The search, the winner on the report's worlds, the store. ``budget``, ``worlds`` and ``replications`` are
    D149's; the tests shrink them (the command never does)."""
    from sins_cli.analysis.estimators import EstimatorSettings
    from sins_cli.model.files import write_table
    from sins_cli.run.executors import shared_pool
    from sins_cli.run.lock import results_lock

    import pyarrow as pa

    own = _own(overrides)
    cfg = compose_config(own + ["experiment=set1"])
    settings = EstimatorSettings.of(cfg.estimators)
    paper = paper_sins_cells()
    readings = RA.draws(budget)
    t0 = time.perf_counter()
    if not quiet:
        log(f"[reachability] {len(readings)} readings (the defaults and {len(readings) - 1} drawn from "
            f"{RA.space_size():,}), SINS at set 1's point on {worlds} calibration worlds per clutter x "
            f"{replications} replications, then the winner on the report's worlds")
    rows, cell_rows = [], []
    with results_lock(cfg.results_dir, wait=bool(cfg.wait_for_lock)), shared_pool():
        for draw, reading in enumerate(readings):
            ov = search_overrides(own, draw, reading, worlds, replications)
            _run(ov, True)
            ours, reps, clutter_of = _sins_cells(cfg.results_dir, f"reach_{draw:03d}", settings)
            per = RA.replication_distances(reps, clutter_of, paper)
            d = RA.distance(ours, paper)
            rows.append({"draw": draw, "changes": " ".join(RA.changes(reading)) or "(the defaults)",
                         "n_changes": len(RA.changes(reading)), "distance": d,
                         "spread": float(np.nanmax(per) - np.nanmin(per)) if per else float("nan"),
                         **{k.replace(".", "__"): RA.override(v) for k, v in reading.items()}})
            cell_rows += [{"draw": draw, "clutter": c, "estimator": e, "ours": v, "paper": paper[(c, e)],
                           "ratio": v / paper[(c, e)]} for (c, e), v in ours.items()]
            if not quiet:
                log(f"[reachability] {draw + 1}/{len(readings)}: distance {d:.3f} ({rows[-1]['changes']})")
        search = pd.DataFrame(rows)
        best, back = RA.winner(search)
        fitted = readings[int(best["draw"])]
        claims = fitted_claims(own, cfg, fitted, int(best["draw"]), quiet, log)
    root = Path(cfg.results_dir) / STORE
    search["winner"] = search["draw"] == int(best["draw"])
    search["paper_back"] = back
    for name, df in (("search", search), ("cells", pd.DataFrame(cell_rows)), ("claims", claims)):
        write_table(pa.Table.from_pandas(df, preserve_index=False), root / f"{name}.parquet")
    if not quiet:
        log(f"[reachability] winner: draw {int(best['draw'])}, distance {float(best['distance']):.3f} against the "
            f"defaults' {float(search.loc[search['draw'] == 0, 'distance'].iloc[0]):.3f}; the paper "
            f"{'comes back' if back else 'does not come back'} by D149's rule ({time.perf_counter() - t0:.0f} s)")
    return str(root)


def fitted_claims(own: list[str], cfg, reading: dict, draw: int, quiet: bool, log) -> pd.DataFrame:
    """The winner's SINS on the report's worlds (set 1's own stream and replications), its claims beside the
    defaults': one row per claim of set 1 (claim, default verdict, fitted verdict, their estimates)."""
    from sins_cli.analysis import claims as C
    from sins_cli.report.results import load_results

    ov = [*own, "experiment=set1", f"experiment.name={FITTED_EXPERIMENT}", "experiment.world_stream=set1",
          "experiment.systems=[sins]", *RA.overrides_of(reading)]
    _run(ov, True)
    from sins_cli.run.stages import run_stage

    run_stage("set1", own, quiet=True)  # the report's own set 1 (its static and random rows): done already after `sins run`
    base = load_results(cfg.results_dir, ["set1"]).by_role()
    mine = load_results(cfg.results_dir, [FITTED_EXPERIMENT]).frames[FITTED_EXPERIMENT]
    theirs = base["set1"]
    sins_points = set(mine["point"].astype(str))
    combined = pd.concat([theirs[~theirs["point"].astype(str).isin(sins_points)], mine.assign(
        experiment=theirs["experiment"].iloc[0])], ignore_index=True)
    from sins_cli.analysis.deciding import decide

    before = C.evaluate({"set1": theirs})
    method = decide(before, {"set1": theirs}, str(cfg.claims.interval)).method  # the defaults' rule decides both
    default = {c.id: c for c in C.decided(before, method, {"set1": theirs})}
    out = []
    for c in C.decided(C.evaluate({"set1": combined}), method, {"set1": combined}):
        d = default.get(c.id)
        if c.experiment != "set1" or not c.comparisons:
            continue
        out.append({"claim": c.id, "default_verdict": d.verdict if d else "", "fitted_verdict": c.verdict,
                    "default_ours": (d.ours or d.note) if d else "", "fitted_ours": c.ours or c.note,
                    "draw": draw, "method": method, "label": RA.FITTED})
    if not quiet:
        log(f"[reachability] the winner on the report's worlds: {len(mine):,} SINS worlds")
    return pd.DataFrame(out)
