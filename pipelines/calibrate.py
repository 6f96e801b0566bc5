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

Run: ``sins calibrate`` (``--quick`` for a small search of seconds).
"""

from __future__ import annotations

import itertools
import json
import math
import time
from pathlib import Path

import numpy as np

from sins_cli.model.files import write_text

SYSTEMS = ("static15", "static50", "staticH")
CLUTTERS = (0.15, 0.5)
CELLS = ("solved", "steps", "distance", "ratio", "collisions")
WEIGHTS = {"solved": 1.0, "steps": 1.0, "distance": 0.5, "ratio": 0.5, "collisions": 1.0}
ORDER_PENALTY = 2.0
TOP_K = 20

# the paper's static rows, Tables 2-3 (shared/paper/tables.csv); the time row is not a target
PAPER = {
    (0.15, "static15"): {"solved": 99.5, "steps": 69.1, "distance": 49.9, "ratio": 1.23, "collisions": 0.85},
    (0.15, "static50"): {"solved": 100.0, "steps": 106.4, "distance": 71.8, "ratio": 1.76, "collisions": 1.53},
    (0.15, "staticH"): {"solved": 98.5, "steps": 108.5, "distance": 49.8, "ratio": 1.22, "collisions": 3.99},
    (0.5, "static15"): {"solved": 85.5, "steps": 272.7, "distance": 127.1, "ratio": 3.12, "collisions": 24.1},
    (0.5, "static50"): {"solved": 100.0, "steps": 143.6, "distance": 103.8, "ratio": 2.55, "collisions": 14.4},
    (0.5, "staticH"): {"solved": 82.0, "steps": 315.5, "distance": 126.2, "ratio": 3.10, "collisions": 48.1},
}

# the search space: a geometry is one choice from each list (collision distance null = the margin;
# values below the margin or beyond margin + sphere are skipped)
GEOMETRY_SPACE = {
    "world.radius": [(1.0, 3.0), (1.5, 4.0), (2.0, 5.0), (2.0, 6.0), (3.0, 6.0), (3.0, 8.0), (4.0, 10.0)],
    "world.size": [45.0, 50.0, 60.0],
    "robot.safety_margin": [0.1, 0.3, 0.5, 1.0],
    "robot.sphere_of_influence": [1.0, 1.5, 2.0, 3.0, 4.0],
    "robot.collision_distance": [None, 0.5, 1.0, 1.5, 2.0, 3.0],
}
# fixed parameter points: uniform in these ranges (persistence an integer)
PARAM_SPACE = {"obstacle_gain": (0.2, 5.0), "goal_gain": (0.1, 3.0), "noise_gain": (0.0, 2.0),
               "noise_persistence": (1, 15)}

# plus a coarse grid that reaches the corners random points rarely hit (no noise, the lowest gains)
PARAM_GRID = {"obstacle_gain": [0.2, 0.5, 1.0, 2.0, 3.5, 5.0], "goal_gain": [0.3, 0.45, 0.6, 0.8, 1.2, 1.8, 2.5],
              "noise_gain": [0.0, 0.2, 0.5, 1.0, 1.5, 2.0], "noise_persistence": [2, 8]}

FULL = {"geometries": 60, "worlds": 30, "points": 200, "grid": True, "stage2_geometries": 4, "stage2_worlds": 200,
        "stage2_seeds": 2, "stage2_local": 60, "stage3_geometries": 3, "stage3_keep": 12, "stage3_worlds": 300,
        "stage3_seeds": 3, "verify_worlds": 300, "verify_seeds": 4}
QUICK = {"geometries": 2, "worlds": 6, "points": 30, "grid": False, "stage2_geometries": 1, "stage2_worlds": 8, "stage2_seeds": 1,
         "stage2_local": 5, "stage3_geometries": 1, "stage3_keep": 3, "stage3_worlds": 8, "stage3_seeds": 1,
         "verify_worlds": 20, "verify_seeds": 1}


# --- score and orderings ---------------------------------------------------------------------------

def cell_error(cell: str, ours: float, paper: float) -> float:
    """The signed, scale-free error of one cell (see the module docstring)."""
    if cell == "solved":
        return math.log((100.0 - ours + 2.0) / (100.0 - paper + 2.0))
    if cell == "collisions":
        return math.log((ours + 0.5) / (paper + 0.5))
    return math.log(max(ours, 1e-9) / paper)


def system_score(stats: dict, name: str) -> float:
    """One system's fit: the weighted |errors| of its cells at both clutters."""
    return sum(WEIGHTS[k] * abs(cell_error(k, stats[(c, name)][k], PAPER[(c, name)][k]))
               for c in CLUTTERS for k in CELLS)


def orderings(stats: dict) -> list[tuple[str, bool, str]]:
    """The paper's orderings of the static rows: (description, passed, our values)."""
    def g(c, n, k):
        return stats[(c, n)][k]

    out = []
    for c in CLUTTERS:
        h, a, b = g(c, "staticH", "collisions"), g(c, "static15", "collisions"), g(c, "static50", "collisions")
        out.append((f"staticH the most virtual collisions at {int(c * 100)}%", h > max(a, b),
                    f"staticH {h:.2f}, static15 {a:.2f}, static50 {b:.2f}"))
    s50 = g(0.5, "static50", "solved")
    out.append(("static50 >= 97% solved at 50%", s50 >= 97.0, f"{s50:.1f}%"))
    for n in ("static15", "staticH"):
        s = g(0.5, n, "solved")
        out.append((f"{n} at least 5 points below static50 solved at 50%", s <= s50 - 5.0,
                    f"{n} {s:.1f}%, static50 {s50:.1f}%"))
    for c, n in ((0.15, "static15"), (0.5, "static50")):
        mine = g(c, n, "steps")
        others = [g(c, m, "steps") for m in SYSTEMS if m != n]
        out.append((f"{n} the fewest steps at {int(c * 100)}%", mine < min(others),
                    ", ".join(f"{m} {g(c, m, 'steps'):.1f}" for m in SYSTEMS)))
    r = g(0.15, "static50", "steps") / max(g(0.15, "static15", "steps"), 1e-9)
    out.append(("static50 1.3-1.8x static15's steps at 15% (paper 1.54x)", 1.3 <= r <= 1.8, f"{r:.2f}x"))
    return out


def total_score(stats: dict) -> float:
    fails = sum(1 for _, ok, _ in orderings(stats) if not ok)
    return sum(system_score(stats, n) for n in SYSTEMS) + ORDER_PENALTY * fails


# --- simulation ------------------------------------------------------------------------------------

def geometry_overrides(geometry: dict) -> list[str]:
    """Config overrides of one geometry (see GEOMETRY_SPACE)."""
    (rmin, rmax), size = geometry["world.radius"], geometry["world.size"]
    cd = geometry["robot.collision_distance"]
    return [f"world.radius_min={rmin}", f"world.radius_max={rmax}", f"world.width={size}",
            f"world.height={size}", f"robot.safety_margin={geometry['robot.safety_margin']}",
            f"robot.sphere_of_influence={geometry['robot.sphere_of_influence']}",
            "robot.collision_distance=" + ("null" if cd is None else str(cd))]


def sample_geometries(n: int, seed: int = 0) -> list[dict]:
    keys = list(GEOMETRY_SPACE)
    allg = []
    for combo in itertools.product(*(GEOMETRY_SPACE[k] for k in keys)):
        g = dict(zip(keys, combo))
        cd, m, s = g["robot.collision_distance"], g["robot.safety_margin"], g["robot.sphere_of_influence"]
        if cd is not None and not (m < cd <= m + s):
            continue
        allg.append(g)
    rng = np.random.default_rng(seed)
    idx = rng.choice(len(allg), size=min(n, len(allg)), replace=False)
    return [allg[i] for i in sorted(idx)]


def sample_params(n: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    cols = []
    for name, (lo, hi) in PARAM_SPACE.items():
        if name == "noise_persistence":
            cols.append(rng.integers(lo, hi + 1, size=n).astype(float))
        else:
            cols.append(rng.uniform(lo, hi, size=n))
    return np.column_stack(cols)


def grid_params() -> np.ndarray:
    return np.array(list(itertools.product(*PARAM_GRID.values())), dtype=float)


def local_params(centres: np.ndarray, n_each: int, seed: int = 2) -> np.ndarray:
    """Perturbations of the given points (about 15% of each range), clipped to PARAM_SPACE."""
    rng = np.random.default_rng(seed)
    lo = np.array([v[0] for v in PARAM_SPACE.values()], dtype=float)
    hi = np.array([v[1] for v in PARAM_SPACE.values()], dtype=float)
    pts = []
    for c in centres:
        p = c + rng.normal(0.0, 0.15, size=(n_each, 4)) * (hi - lo)
        p = np.clip(p, lo, hi)
        p[:, 3] = np.round(p[:, 3])
        pts.append(p)
    return np.vstack(pts) if pts else np.zeros((0, 4))


def _settings(geometry: dict, base_overrides: list[str]):
    from sins_cli.config import compose_config, settings_of

    return settings_of(compose_config(list(base_overrides) + geometry_overrides(geometry) + ["system=static15"]))


def _worlds(settings, clutter, n, sequence):
    from sins_cli.model.simulate import world_at

    return [world_at(settings, "calibration", sequence, 0, i, clutter) for i in range(n)]


def evaluate(worlds, settings, points, labels=("static",)) -> np.ndarray:
    """Per parameter point, the five cells averaged over all worlds (and system seed labels):
    float[P, 5] = (percent solved, steps, distance, actual/optimal, virtual collisions)."""
    from sins_cli.model.library import new_library
    from sins_cli.kernels.rng import seed_state
    from sins_cli.model.seeding import system_seed
    from sins_cli.model.simulate import build_kernel, simulate_world

    kernel = build_kernel(settings)
    lib = new_library(1, 1)
    seeds = [[system_seed(ws, lab) for ws, _ in worlds] for lab in labels]
    res = np.zeros((len(points), 5))
    n = len(worlds) * len(labels)
    for gi, params in enumerate(points):
        kernel[0].initial_params[:] = params
        acc = np.zeros(5)
        for seed_row in seeds:
            for (ws, world), ss in zip(worlds, seed_row):
                out, _ = simulate_world(world, kernel, seed_state(ss), lib)
                d = out.distance
                acc += (out.solved, out.steps, d, d / world.optimal_distance, out.collisions)
        res[gi] = acc / n
        res[gi, 0] *= 100.0
    return res


def _evaluate(worlds, settings, params_grid, label):
    """Per parameter point: (solved fraction, mean steps, mean collisions) over the worlds, one
    system seed label (the earlier calibration's cost; pipelines/beyond.py's static-best uses it)."""
    from sins_cli.model.library import new_library
    from sins_cli.kernels.rng import seed_state
    from sins_cli.model.seeding import system_seed
    from sins_cli.model.simulate import build_kernel, simulate_world

    kernel = build_kernel(settings)
    lib = new_library(1, 1)
    res = np.zeros((len(params_grid), 3))
    for gi, params in enumerate(params_grid):
        kernel[0].initial_params[:] = params
        solved = steps = coll = 0.0
        for ws, world in worlds:
            out, _ = simulate_world(world, kernel, seed_state(system_seed(ws, label)), lib)
            solved += out.solved
            steps += out.steps
            coll += out.collisions
        res[gi] = (solved / len(worlds), steps / len(worlds), coll / len(worlds))
    return res


def _row(r) -> dict:
    return dict(zip(CELLS, (float(v) for v in r)))


def choose(res: dict, top_k: int = TOP_K):
    """res[clutter] = float[P, 5] over the same points. Returns ({system: point index}, stats, score)."""
    P = len(res[CLUTTERS[0]])
    own = {}
    for name in SYSTEMS:
        own[name] = np.array([system_score({(c, name): _row(res[c][i]) for c in CLUTTERS}, name)
                              for i in range(P)])
    tops = {n: np.argsort(own[n])[:top_k] for n in SYSTEMS}
    best = (math.inf, None, None)
    for i15, i50, iH in itertools.product(tops["static15"], tops["static50"], tops["staticH"]):
        base = own["static15"][i15] + own["static50"][i50] + own["staticH"][iH]
        if base >= best[0]:
            continue
        idx = {"static15": i15, "static50": i50, "staticH": iH}
        stats = {(c, n): _row(res[c][i]) for n, i in idx.items() for c in CLUTTERS}
        score = base + ORDER_PENALTY * sum(1 for _, ok, _ in orderings(stats) if not ok)
        if score < best[0]:
            best = (score, idx, stats)
    score, idx, stats = best
    return {n: int(i) for n, i in idx.items()}, stats, score


def _labels(n_seeds: int, stage: str) -> list[str]:
    return ["static"] + [f"static-{stage}-{k}" for k in range(1, n_seeds)]


def search_geometry(args):
    """Evaluate one geometry: its worlds once per clutter, every parameter point on them.
    ``sequence`` names the worlds ("search": the search's own; "select": stage 3's fresh ones);
    ``keep`` = how many of each system's best points (own cells) to return as candidates."""
    geometry, n_worlds, points, base_overrides, n_seeds, sequence, keep = args
    t0 = time.time()
    settings = _settings(geometry, base_overrides)
    res = {}
    for c in CLUTTERS:
        worlds = _worlds(settings, c, n_worlds, f"{sequence}-c{int(c * 100)}")
        res[c] = evaluate(worlds, settings, points, _labels(n_seeds, sequence))
    idx, stats, score = choose(res, top_k=min(TOP_K, len(points)))
    candidates = {}
    for name in SYSTEMS:
        own = [system_score({(c, name): _row(res[c][i]) for c in CLUTTERS}, name) for i in range(len(points))]
        candidates[name] = [points[i].tolist() for i in np.argsort(own)[:keep]]
    return {"geometry": geometry, "params": {n: points[i].tolist() for n, i in idx.items()},
            "stats": {f"{c}|{n}": v for (c, n), v in stats.items()}, "score": score,
            "failures": [d for d, ok, _ in orderings(stats) if not ok], "candidates": candidates,
            "seconds": time.time() - t0}


def _stats_of(result: dict) -> dict:
    out = {}
    for key, v in result["stats"].items():
        c, n = key.split("|")
        out[(float(c), n)] = v
    return out


def verify(geometry: dict, params: dict, n_worlds: int, n_seeds: int, base_overrides: list[str]) -> dict:
    """Re-evaluate the chosen systems on fresh calibration worlds, several system seeds."""
    settings = _settings(geometry, base_overrides)
    labels = _labels(n_seeds, "verify")
    stats = {}
    for c in CLUTTERS:
        worlds = _worlds(settings, c, n_worlds, f"verify-c{int(c * 100)}")
        names = list(params)
        res = evaluate(worlds, settings, [np.array(params[n], dtype=float) for n in names], labels)
        for name, r in zip(names, res):
            stats[(c, name)] = _row(r)
    return stats


# --- report ----------------------------------------------------------------------------------------

def _geom_text(g: dict) -> str:
    (rmin, rmax) = g["world.radius"]
    cd = g["robot.collision_distance"]
    return (f"radius {rmin}-{rmax}, size {g['world.size']}, margin {g['robot.safety_margin']}, "
            f"sphere {g['robot.sphere_of_influence']}, collision distance {'= margin' if cd is None else cd}")


def _fmt(k, v):
    return f"{v:.1f}" if k in ("solved", "steps", "distance") else f"{v:.2f}"


def write_report(path: Path, best: dict, stats: dict, stage1: list, stage2: list, stage3: list, budget: dict,
                 wall: float):
    g = best["geometry"]
    (rmin, rmax) = g["world.radius"]
    lines = ["# Calibration of the world geometry and the static systems", "",
             "Generated by `sins calibrate` (`pipelines/calibrate.py`); rerun it to reproduce. It fits only the",
             "static rows of Tables 2-3 (every cell but time), on calibration worlds from their own seed stream,",
             "and never simulates SINS or the random system.", "",
             f"Wall time {wall:.0f} s on {budget['workers']} worker processes.", "",
             "## Chosen geometry", "",
             f"- `world.radius_min` = {rmin}, `world.radius_max` = {rmax}",
             f"- `world.width` = `world.height` = {g['world.size']} (start and goal 40 apart)",
             f"- `robot.safety_margin` = {g['robot.safety_margin']}",
             f"- `robot.sphere_of_influence` = {g['robot.sphere_of_influence']}",
             f"- `robot.collision_distance` = "
             f"{'null (= the safety margin)' if g['robot.collision_distance'] is None else g['robot.collision_distance']}",
             "", "## Chosen static parameters", "",
             "| system | obstacle gain | goal gain | noise gain | noise persistence |", "|---|---|---|---|---|"]
    for n in SYSTEMS:
        o, gg, ng, p = best["params"][n]
        lines.append(f"| {n} | {o:.3f} | {gg:.3f} | {ng:.3f} | {int(round(p))} |")
    lines += ["", f"## Verification beside the paper (Tables 2-3): {budget['verify_worlds']} fresh worlds per "
              f"clutter x {budget['verify_seeds']} system seeds", "",
              "Averages over all worlds (an unsolved world counts 1000 steps and the distance it travelled); "
              "each cell is ours / paper.", "",
              "| clutter | system | solved % | steps | distance | actual/optimal | virtual collisions | fit |",
              "|---|---|---|---|---|---|---|---|"]
    for c in CLUTTERS:
        for n in SYSTEMS:
            cells = " | ".join(f"{_fmt(k, stats[(c, n)][k])} / {PAPER[(c, n)][k]}" for k in CELLS)
            fit = sum(WEIGHTS[k] * abs(cell_error(k, stats[(c, n)][k], PAPER[(c, n)][k])) for k in CELLS)
            lines.append(f"| {int(c * 100)}% | {n} | {cells} | {fit:.2f} |")
    lines += ["", "## The paper's orderings on the verification worlds", "", "| ordering | ours | pass |",
              "|---|---|---|"]
    for d, ok, detail in orderings(stats):
        lines.append(f"| {d} | {detail} | {'pass' if ok else 'FAIL'} |")
    off = [(c, n, k) for c in CLUTTERS for n in SYSTEMS for k in CELLS
           if abs(cell_error(k, stats[(c, n)][k], PAPER[(c, n)][k])) > math.log(1.3)]
    lines += ["", "## Cells still more than 30% off (|e| > log 1.3)", ""]
    lines += [f"- {int(c * 100)}% {n} {k}: ours {_fmt(k, stats[(c, n)][k])}, paper {PAPER[(c, n)][k]}"
              for c, n, k in off] or ["- none"]
    lines += ["", f"Score on the verification worlds: {total_score(stats):.2f} "
              f"(stage-3 selection worlds, before rounding the gains to 3 decimals: {best['score']:.2f}).", "",
              "## Score", "",
              "Lower is better, zero on a perfect fit: the sum over the 3 systems x 2 clutters x 5 cells of "
              "w x |e|, plus " f"{ORDER_PENALTY:g} per failed ordering, with",
              "",
              "- solved: e = log((100 - ours + 2) / (100 - paper + 2)), so 94% against 100% costs 1.39;",
              "- steps, distance, actual/optimal: e = log(ours / paper);",
              "- virtual collisions: e = log((ours + 0.5) / (paper + 0.5));",
              "- w = 1 for solved, steps and collisions, 0.5 each for distance and actual/optimal (with start and "
              "goal 40 apart they say nearly the same thing, so together they count as one cell).",
              "", "The `fit` column above is one row's share of the score (without ordering penalties).", "",
              "## Search space and budget", "",
              f"- Stage 1: {budget['geometries']} geometries drawn at random from: obstacle radius range "
              f"{GEOMETRY_SPACE['world.radius']}; world size {GEOMETRY_SPACE['world.size']} (square); safety margin "
              f"{GEOMETRY_SPACE['robot.safety_margin']}; sphere of influence "
              f"{GEOMETRY_SPACE['robot.sphere_of_influence']}; collision distance "
              f"{['= margin' if v is None else v for v in GEOMETRY_SPACE['robot.collision_distance']]} (kept "
              "within margin .. margin + sphere). Each geometry: "
              f"{budget['worlds']} worlds per clutter, generated once, and "
              + (f"the {len(grid_params())} points of the grid {PARAM_GRID} plus " if budget.get("grid") else "")
              + f"{budget['points']} random parameter points, obstacle gain {PARAM_SPACE['obstacle_gain']}, goal gain {PARAM_SPACE['goal_gain']}, noise "
              f"gain {PARAM_SPACE['noise_gain']}, persistence {PARAM_SPACE['noise_persistence']} (integer), shared "
              "by all geometries.",
              f"- Each system's own 10 cells rank the points; among each system's {TOP_K} best, the triple with the "
              "lowest total score (orderings included) is the geometry's result.",
              f"- Stage 2: the {budget['stage2_geometries']} best geometries again on {budget['stage2_worlds']} "
              f"worlds per clutter, with the same points plus {budget['stage2_local']} local perturbations of "
              f"each stage-1 winner (about 15% of each range), x {budget['stage2_seeds']} system seeds.",
              f"- Stage 3 (selection, against the winner's curse of picking among noisy estimates): for the "
              f"{budget['stage3_geometries']} best stage-2 geometries, each system's {budget['stage3_keep']} best "
              f"points (own cells) again on {budget['stage3_worlds']} FRESH worlds per clutter x "
              f"{budget['stage3_seeds']} system seeds; the best triple there (orderings included) wins.",
              "- Worlds: seed stream \"calibration\", sequences \"search-c15\" / \"search-c50\" (stages 1-2), "
              "\"select-c15\" / \"select-c50\" (stage 3) and \"verify-c15\" / \"verify-c50\" (verification), "
              "disjoint from each other and from every experiment.",
              "", "## Stage 3", "", "| geometry | score | failed orderings |", "|---|---|---|"]
    for r in sorted(stage3, key=lambda r: r["score"]):
        lines.append(f"| {_geom_text(r['geometry'])} | {r['score']:.2f} | {'; '.join(r['failures']) or 'none'} |")
    lines += ["", "## Stage 2", "", "| geometry | score | failed orderings |", "|---|---|---|"]
    for r in sorted(stage2, key=lambda r: r["score"]):
        lines.append(f"| {_geom_text(r['geometry'])} | {r['score']:.2f} | {'; '.join(r['failures']) or 'none'} |")
    lines += ["", "## Stage 1 (every geometry searched)", "", "| geometry | score | failed orderings |",
              "|---|---|---|"]
    for r in sorted(stage1, key=lambda r: r["score"]):
        lines.append(f"| {_geom_text(r['geometry'])} | {r['score']:.2f} | {len(r['failures'])} |")
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text(path, "\n".join(lines) + "\n")


def main(quick: bool = False, workers: int = 2, out: str = "docs/calibration.md", overrides: list[str] | None = None,
         budget: dict | None = None):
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
