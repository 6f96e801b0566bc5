"""The calibration's evaluation: its score, orderings, search space and the one loop that runs fixed
parameter points on calibration worlds.

``pipelines/calibrate.py`` orchestrates the search (stages 1-3 and the verification, its module
docstring says how); this module holds what every stage computes. The score and orderings fit the
static rows of the paper's Tables 2-3 (``PAPER``); ``evaluate_points`` runs a set of fixed parameter
points on a set of worlds and averages what it saw, the calibration's cells and the beyond stage's
static-best objective alike (``pipelines/beyond.py``).
"""

from __future__ import annotations

import itertools
import math
import time

import numpy as np

STREAM = "calibration"  # the calibration worlds' own seed stream, disjoint from every experiment's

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


# --- the search space ------------------------------------------------------------------------------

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


# --- evaluation ------------------------------------------------------------------------------------

def geometry_settings(geometry: dict, base_overrides: list[str]) -> dict:
    """The settings of one geometry (a static system's, so SINS is never built)."""
    from sins_cli.config import compose_config, settings_of

    return settings_of(compose_config(list(base_overrides) + geometry_overrides(geometry) + ["system=static15"]))


def calibration_worlds(settings: dict, clutter: float, n: int, sequence: str, stream: str = STREAM) -> list:
    """(world seed, world) of the first ``n`` worlds of a calibration sequence (replication 0)."""
    from sins_cli.model.simulate import world_at

    return [world_at(settings, stream, sequence, 0, i, clutter) for i in range(n)]


def evaluate_points(worlds, settings: dict, points, labels=("static",)) -> np.ndarray:
    """Per fixed parameter point, what a static robot does on every world under every system seed
    label, averaged: float[P, 5] = (solved fraction, steps, distance, actual/optimal, virtual
    collisions). Averages over all worlds: an unsolved world counts its steps and distance."""
    from sins_cli.kernels.rng import seed_state
    from sins_cli.model.library import new_library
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
    return res


def evaluate(worlds, settings: dict, points, labels=("static",)) -> np.ndarray:
    """The calibration's five cells per point: ``evaluate_points`` with the solved share in percent."""
    res = evaluate_points(worlds, settings, points, labels)
    res[:, 0] *= 100.0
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


def labels_of(n_seeds: int, stage: str) -> list[str]:
    """The system seed labels of a stage: the experiments' own "static", then the stage's own."""
    return ["static"] + [f"static-{stage}-{k}" for k in range(1, n_seeds)]


def search_geometry(args):
    """Evaluate one geometry: its worlds once per clutter, every parameter point on them.
    ``sequence`` names the worlds ("search": the search's own; "select": stage 3's fresh ones);
    ``keep`` = how many of each system's best points (own cells) to return as candidates."""
    geometry, n_worlds, points, base_overrides, n_seeds, sequence, keep = args
    t0 = time.time()
    settings = geometry_settings(geometry, base_overrides)
    res = {}
    for c in CLUTTERS:
        worlds = calibration_worlds(settings, c, n_worlds, f"{sequence}-c{int(c * 100)}")
        res[c] = evaluate(worlds, settings, points, labels_of(n_seeds, sequence))
    idx, stats, score = choose(res, top_k=min(TOP_K, len(points)))
    candidates = {}
    for name in SYSTEMS:
        own = [system_score({(c, name): _row(res[c][i]) for c in CLUTTERS}, name) for i in range(len(points))]
        candidates[name] = [points[i].tolist() for i in np.argsort(own)[:keep]]
    return {"geometry": geometry, "params": {n: points[i].tolist() for n, i in idx.items()},
            "stats": {f"{c}|{n}": v for (c, n), v in stats.items()}, "score": score,
            "failures": [d for d, ok, _ in orderings(stats) if not ok], "candidates": candidates,
            "seconds": time.time() - t0}


def verify(geometry: dict, params: dict, n_worlds: int, n_seeds: int, base_overrides: list[str]) -> dict:
    """Re-evaluate the chosen systems on fresh calibration worlds, several system seeds."""
    settings = geometry_settings(geometry, base_overrides)
    labels = labels_of(n_seeds, "verify")
    stats = {}
    for c in CLUTTERS:
        worlds = calibration_worlds(settings, c, n_worlds, f"verify-c{int(c * 100)}")
        names = list(params)
        res = evaluate(worlds, settings, [np.array(params[n], dtype=float) for n in names], labels)
        for name, r in zip(names, res):
            stats[(c, name)] = _row(r)
    return stats
