"""Calibration of the world geometry and the three static systems.

The paper gives neither the world geometry nor the static parameter values
(static15 and static50 came from Ram et al. 1992, staticH was hand-made). This
stage chooses them by a documented, rerunnable search that fits the static rows
of the paper's Tables 2-3 and looks only at the static systems, never at SINS or
the random system.

Targets. Every static cell of Tables 2-3 except time: percent solved, average
steps, average distance, average actual/optimal distance and average virtual
collisions, for static15, static50 and staticH at 15% and 50% clutter (30
cells). Steps, distance, actual/optimal and collisions are averaged over ALL
worlds (an unsolved world counts its max_steps steps and the distance it
travelled), as the paper's tables imply (distance / ratio = 40.6-40.8 in every
column).

Score (lower is better; scale-free, zero on a perfect fit):

    score = sum over systems s, clutters c, cells k of w_k * |e_k(ours, paper)|
            + ORDER_PENALTY * (number of failed orderings)

with the cell errors

    solved:      e = log((100 - ours + 2) / (100 - paper + 2))   (so 94% vs 100% counts: 1.39)
    steps:       e = log(ours / paper)
    distance:    e = log(ours / paper)
    ratio:       e = log(ours / paper)                (actual/optimal)
    collisions:  e = log((ours + 0.5) / (paper + 0.5))

and weights w = 1 for solved, steps and collisions and 0.5 each for distance and
actual/optimal (with start and goal 40 apart the two say almost the same thing,
so together they count as one cell). ORDER_PENALTY = 2, and the orderings are the
paper's (``orderings``): staticH the most virtual collisions at both clutters;
static50 >= 97% solved at 50%, static15 and staticH each at least 5 points below
it; static15 the fewest steps at 15%; static50 the fewest steps at 50%; static50
1.3-1.8x static15's steps at 15% (the paper: 1.54x).

Search (``GEOMETRY_SPACE``, ``PARAM_SPACE``):

1. Sample geometries at random from the space (obstacle radius range, world
   size, safety margin, sphere of influence, collision distance); the
   start-goal distance stays 40.
2. For each geometry, generate its calibration worlds once per clutter (seed
   stream "calibration", sequence labels "search-c15" / "search-c50", disjoint
   from every experiment) and evaluate a coarse grid (``PARAM_GRID``) plus a
   random sample of fixed parameter points (obstacle gain, goal gain, noise
   gain, noise persistence) on them.
3. Each system's own score (its 10 cells) ranks the points; among each system's
   TOP_K points, the triple with the lowest total score (cells + ordering
   penalties) is the geometry's result.
4. Stage 2: the best geometries are re-searched on more worlds and system
   seeds, with the random points plus local perturbations of the stage-1 winners.
5. Stage 3 (selection): for the best stage-2 geometries, each system's best
   points are evaluated again on fresh worlds (sequence labels "select-c15" /
   "select-c50"), and the best triple there wins; this guards against the
   winner's curse of picking the luckiest of many noisy estimates.
6. The winner is re-evaluated on FRESH calibration worlds (sequence labels
   "verify-c15" / "verify-c50"), several system seeds, and written to
   ``docs/calibration.md`` and ``docs/calibration.json``.

The score, the orderings, the search space and the evaluation of parameter points are
``sins_cli.run.calibration``'s; the Markdown is ``sins_cli.report.calibration``'s. This module
holds the stage's budgets and runs the stages in order.

Run: ``sins calibrate`` (``--quick`` for a small search of seconds).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from sins_cli.model.files import write_text
from sins_cli.report.calibration import write_report
from sins_cli.run.calibration import (SYSTEMS, grid_params, local_params, orderings, sample_geometries, sample_params,
                                      search_geometry, total_score, verify)
# the score's parts, as tests/test_calibrate.py reads them
from sins_cli.run.calibration import CELLS, CLUTTERS, ORDER_PENALTY, PAPER, cell_error, choose, system_score  # noqa: F401

# the search's budgets: the full calibration (docs/calibration.md) and `sins calibrate --quick`
FULL = {"geometries": 60, "worlds": 30, "points": 200, "grid": True, "stage2_geometries": 4, "stage2_worlds": 200,
        "stage2_seeds": 2, "stage2_local": 60, "stage3_geometries": 3, "stage3_keep": 12, "stage3_worlds": 300,
        "stage3_seeds": 3, "verify_worlds": 300, "verify_seeds": 4}
QUICK = {"geometries": 2, "worlds": 6, "points": 30, "grid": False, "stage2_geometries": 1, "stage2_worlds": 8, "stage2_seeds": 1,
         "stage2_local": 5, "stage3_geometries": 1, "stage3_keep": 3, "stage3_worlds": 8, "stage3_seeds": 1,
         "verify_worlds": 20, "verify_seeds": 1}


def main(quick: bool = False, workers: int = 2, out: str = "docs/calibration.md", overrides: list[str] | None = None,
         budget: dict | None = None):
    """Run the search (stages 1-3, the module docstring), then ``finish``; returns (the winner, its
    verification cells). ``budget`` replaces FULL or QUICK (a test's tiny search)."""
    t0 = time.time()
    base = list(overrides or [])
    b = dict(budget or (QUICK if quick else FULL))
    b["workers"] = workers
    points = sample_params(b["points"])
    if b.get("grid"):
        points = np.vstack([grid_params(), points])
    geometries = sample_geometries(b["geometries"])
    keep = b["stage3_keep"]
    from sins_cli.run.executors import worker_map

    # one worker: everything in this process (no pool to start)
    with worker_map(workers) as pmap:
        stage1 = list(pmap(search_geometry, [(g, b["worlds"], points, base, 1, "search", keep)
                                                 for g in geometries]))
        leaders = sorted(stage1, key=lambda r: r["score"])[: b["stage2_geometries"]]
        jobs = []
        for r in leaders:
            centres = np.array([r["params"][n] for n in SYSTEMS])
            pts2 = np.vstack([points, local_params(centres, b["stage2_local"])])
            jobs.append((r["geometry"], b["stage2_worlds"], pts2, base, b["stage2_seeds"], "search", keep))
        stage2 = list(pmap(search_geometry, jobs))
        # stage 3: each system's best points of the leading geometries, chosen again on fresh worlds
        leaders = sorted(stage2, key=lambda r: r["score"])[: b["stage3_geometries"]]
        jobs = [(r["geometry"], b["stage3_worlds"], np.array([p for n in SYSTEMS for p in r["candidates"][n]]),
                 base, b["stage3_seeds"], "select", keep) for r in leaders]
        stage3 = list(pmap(search_geometry, jobs))
    best = min(stage3, key=lambda r: r["score"])
    return finish(best, stage1, stage2, stage3, b, base, out, t0)


def rounded(params: dict) -> dict:
    """The frozen form of the chosen points: gains to 3 decimals, persistence an integer."""
    return {n: [round(float(v), 3) for v in p[:3]] + [int(round(float(p[3])))] for n, p in params.items()}


def finish(best, stage1, stage2, stage3, b, base, out, t0):
    """Round the winner to its frozen form, verify it on fresh worlds, write the report and the JSON."""
    best = dict(best, params=rounded(best["params"]))
    stats = verify(best["geometry"], best["params"], b["verify_worlds"], b["verify_seeds"], base)
    wall = time.time() - t0
    write_report(Path(out), best, stats, stage1, stage2, stage3, b, wall)
    write_text(Path(out).with_suffix(".json"), json.dumps(
        {"best": best, "verification": {f"{c}|{n}": v for (c, n), v in stats.items()},
         "orderings": [{"ordering": d, "pass": ok, "ours": det} for d, ok, det in orderings(stats)],
         "verification_score": total_score(stats), "budget": b, "wall_seconds": wall,
         "stage3": stage3, "stage2": stage2, "stage1": stage1}, indent=1, default=float))
    return best, stats


if __name__ == "__main__":
    import sys

    main(quick="--quick" in sys.argv)
