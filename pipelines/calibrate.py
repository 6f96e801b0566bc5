"""Calibration of the world geometry and the three static systems (issue 2).

The paper gives neither the world geometry nor the static parameter values
(static15 and static50 came from Ram et al. 1992, staticH was hand-made). This
stage chooses them by a documented, rerunnable search that looks only at the
static systems, never at SINS:

1. For each candidate geometry (obstacle radius range, safety margin, sphere of
   influence), generate calibration worlds at 15% and 50% clutter from their own
   seed stream (experiment label "calibration", disjoint from every experiment).
2. Evaluate every point of a grid of fixed parameters on those worlds with the
   cost ``mean steps (an unsolved world counts max_steps) + mean virtual collisions``.
3. static15 = the cheapest point at 15%; static50 = the cheapest at 50%;
   staticH, hand-made in the paper, = among the "high obstacle avoidance, low
   goal attraction" points (Figure 2: obstacle gain in the top quarter of its
   range, goal gain in the bottom quarter) the one whose rows land nearest the
   paper's staticH rows (summed relative error of solved, steps, collisions).
4. Score each geometry by how far the three systems' percent solved lands from
   the paper's static rows (Tables 2-3), plus a penalty for each ordering of
   the issue that fails; keep the best geometry.
5. Re-evaluate the winner on fresh worlds (200 per clutter) and write
   ``docs/calibration.md``.

Run: ``sins calibrate`` (``--quick`` for a small search).
"""

from __future__ import annotations

import itertools
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

PAPER = {  # the paper's static rows, Tables 2-3: percent solved, steps, virtual collisions
    (0.15, "static15"): (99.5, 69.1, 0.85), (0.15, "static50"): (100.0, 106.4, 1.53),
    (0.15, "staticH"): (98.5, 108.5, 3.99), (0.5, "static15"): (85.5, 272.7, 24.1),
    (0.5, "static50"): (100.0, 143.6, 14.4), (0.5, "staticH"): (82.0, 315.5, 48.1),
}

GEOMETRIES = [
    {"world.radius_min": rmin, "world.radius_max": rmax, "robot.safety_margin": m, "robot.sphere_of_influence": s}
    for (rmin, rmax), m, s in itertools.product([(1.0, 3.0), (2.0, 6.0), (3.0, 8.0)], [0.3, 0.5], [2.0, 3.0, 4.0])
]
OBSTACLE_GAINS = [0.5, 1.0, 2.0, 3.0, 4.0, 5.0]
GOAL_GAINS = [0.1, 0.3, 0.6, 1.0, 1.5, 2.0]
NOISE_GAINS = [0.0, 0.2, 0.5, 1.0, 1.5, 2.0]
PERSISTENCES = [1, 3, 6, 10, 15]


def _overrides(geometry: dict) -> list[str]:
    return [f"{k}={v}" for k, v in geometry.items()]


def _evaluate(worlds, settings, params_grid, label):
    """Per parameter point: (solved fraction, mean steps, mean collisions)."""
    from sins_cli import systems as S
    from sins_cli.cases import new_library
    from sins_cli.rng import seed_state
    from sins_cli.seeding import system_seed
    from sins_cli.simulate import build_kernel, simulate_world

    kernel = build_kernel(settings)
    lib = new_library(1, 1)
    res = np.zeros((len(params_grid), 3))
    for gi, params in enumerate(params_grid):
        kernel.initial_params[:] = params
        solved = steps = coll = 0.0
        for ws, world in worlds:
            out, _ = simulate_world(world, kernel, seed_state(system_seed(ws, label)), lib)
            solved += out[S.O_SOLVED]
            steps += out[S.O_STEPS]
            coll += out[S.O_COLLISIONS]
        res[gi] = (solved / len(worlds), steps / len(worlds), coll / len(worlds))
    return res


def _worlds(settings, clutter, n, sequence):
    from sins_cli.seeding import world_seed, world_seed_sequence
    from sins_cli.simulate import world_settings
    from sins_cli.world import generate_world

    wcfg = world_settings(settings, clutter)
    out = []
    for i in range(n):
        ws = world_seed(settings["seed"], "calibration", sequence, 0, i)
        out.append((ws, generate_world(world_seed_sequence(ws), wcfg)))
    return out


def _grid():
    return [np.array([o, g, n, p], dtype=float) for o, g, n, p in
            itertools.product(OBSTACLE_GAINS, GOAL_GAINS, NOISE_GAINS, PERSISTENCES)]


def _choose(grid, res15, res50, max_steps, lo, hi):
    cost15 = res15[:, 1] + res15[:, 2]
    cost50 = res50[:, 1] + res50[:, 2]
    i15 = int(np.argmin(cost15))
    i50 = int(np.argmin(cost50))
    high_avoid = np.array([p[0] >= lo[0] + 0.75 * (hi[0] - lo[0]) and p[1] <= lo[1] + 0.25 * (hi[1] - lo[1])
                           for p in grid])
    # staticH was hand-made, not optimised: among the high-avoidance, low-goal points take the
    # one whose row lands nearest the paper's staticH rows (relative error of solved, steps, collisions)
    near = np.zeros(len(grid))
    for res, c in ((res15, 0.15), (res50, 0.5)):
        ps, pst, pco = PAPER[(c, "staticH")]
        near += abs(100 * res[:, 0] - ps) / ps + abs(res[:, 1] - pst) / pst + abs(res[:, 2] - pco) / pco
    costH = np.where(high_avoid, near, np.inf)
    iH = int(np.argmin(costH))
    return {"static15": i15, "static50": i50, "staticH": iH}


def _ordering_failures(stats):
    """The issue's aims, as a list of the ones that fail. stats[(clutter, name)] = (solved%, steps, coll)."""
    fails = []
    if stats[(0.15, "static15")][0] < 97 or stats[(0.15, "static50")][0] < 97:
        fails.append("static15 and static50 >= 97% at 15%")
    if stats[(0.5, "static50")][0] < 97:
        fails.append("static50 >= 97% at 50%")
    if not (stats[(0.5, "static15")][0] < stats[(0.5, "static50")][0] - 5
            and stats[(0.5, "staticH")][0] < stats[(0.5, "static50")][0] - 5):
        fails.append("static15 and staticH clearly below static50 at 50%")
    if not stats[(0.15, "static50")][1] > stats[(0.15, "static15")][1]:
        fails.append("static50 more steps than static15 at 15%")
    if not stats[(0.5, "static50")][1] < stats[(0.5, "static15")][1]:
        fails.append("static50 fewer steps than static15 at 50%")
    for c in (0.15, 0.5):
        if not stats[(c, "staticH")][2] >= max(stats[(c, "static15")][2], stats[(c, "static50")][2]):
            fails.append(f"staticH most virtual collisions at {int(c * 100)}%")
    return fails


def _score(stats):
    gap = sum(abs(stats[k][0] - PAPER[k][0]) for k in PAPER)
    return gap + 50.0 * len(_ordering_failures(stats))


def search_geometry(args):
    geometry, n_worlds, base_overrides = args
    from sins_cli.config import compose_config, settings_of

    settings = settings_of(compose_config(base_overrides + _overrides(geometry) + ["system=static15"]))
    grid = _grid()
    w15 = _worlds(settings, 0.15, n_worlds, "search-c15")
    w50 = _worlds(settings, 0.5, n_worlds, "search-c50")
    res15 = _evaluate(w15, settings, grid, "static")
    res50 = _evaluate(w50, settings, grid, "static")
    lo = [settings["params"][n][0] for n in ("obstacle_gain", "goal_gain", "noise_gain", "noise_persistence")]
    hi = [settings["params"][n][1] for n in ("obstacle_gain", "goal_gain", "noise_gain", "noise_persistence")]
    chosen = _choose(grid, res15, res50, settings["max_steps"], lo, hi)
    stats = {}
    for name, gi in chosen.items():
        stats[(0.15, name)] = (100 * res15[gi, 0], res15[gi, 1], res15[gi, 2])
        stats[(0.5, name)] = (100 * res50[gi, 0], res50[gi, 1], res50[gi, 2])
    return {"geometry": geometry, "params": {k: grid[v].tolist() for k, v in chosen.items()},
            "stats": {f"{c}|{n}": v for (c, n), v in stats.items()}, "score": _score(stats),
            "failures": _ordering_failures(stats)}


def verify(geometry: dict, params: dict, n_worlds: int, base_overrides: list[str]):
    """Re-evaluate chosen systems on fresh calibration worlds."""
    from sins_cli.config import compose_config, settings_of

    settings = settings_of(compose_config(base_overrides + _overrides(geometry) + ["system=static15"]))
    stats = {}
    for clutter in (0.15, 0.5):
        worlds = _worlds(settings, clutter, n_worlds, f"verify-c{clutter}")
        names = list(params)
        res = _evaluate(worlds, settings, [np.array(params[n]) for n in names], "static")
        for name, r in zip(names, res):
            stats[(clutter, name)] = (100 * r[0], r[1], r[2])
    return stats


def write_report(path: Path, best: dict, stats: dict, all_results: list, n_search: int, n_verify: int, wall: float):
    lines = ["# Calibration of the world geometry and the static systems", "",
             "Generated by `sins calibrate` (`pipelines/calibrate.py`); rerun it to reproduce. It looks only at",
             "the static systems, on calibration worlds from their own seed stream, never at SINS.", "",
             f"Search: {len(all_results)} geometries x {len(_grid())} fixed parameter points, {n_search} worlds per "
             f"clutter; verification: {n_verify} fresh worlds per clutter. Wall time {wall:.0f} s.", "",
             "## Chosen geometry", ""]
    for k, v in best["geometry"].items():
        lines.append(f"- `{k}` = {v}")
    lines += ["", "## Chosen static parameters (obstacle gain, goal gain, noise gain, noise persistence)", ""]
    for k, v in best["params"].items():
        lines.append(f"- {k}: {v}")
    lines += ["", "## Verification beside the paper's static rows (Tables 2-3)", "",
              "| clutter | system | solved % (ours / paper) | steps (ours / paper) | virtual collisions (ours / paper) |",
              "|---|---|---|---|---|"]
    for (c, n), (s, st, co) in sorted(stats.items()):
        ps, pst, pco = PAPER[(c, n)]
        lines.append(f"| {int(c * 100)}% | {n} | {s:.1f} / {ps} | {st:.1f} / {pst} | {co:.2f} / {pco} |")
    fails = _ordering_failures(stats)
    lines += ["", "Aims of issue 2 that fail on the verification worlds: " + ("none" if not fails else "; ".join(fails)),
              "", "## Every geometry searched (score: summed |solved% - paper|, +50 per failed aim)", "",
              "| radius | margin | sphere | score | failed aims |", "|---|---|---|---|---|"]
    for r in sorted(all_results, key=lambda r: r["score"]):
        g = r["geometry"]
        lines.append(f"| {g['world.radius_min']}-{g['world.radius_max']} | {g['robot.safety_margin']} | "
                     f"{g['robot.sphere_of_influence']} | {r['score']:.1f} | {len(r['failures'])} |")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def main(quick: bool = False, workers: int = 2, out: str = "docs/calibration.md", overrides: list[str] | None = None):
    t0 = time.time()
    base = list(overrides or [])
    n_search = 30 if quick else 80
    n_verify = 50 if quick else 200
    geometries = GEOMETRIES[:2] if quick else GEOMETRIES
    with ProcessPoolExecutor(max_workers=workers) as pool:
        results = list(pool.map(search_geometry, [(g, n_search, base) for g in geometries]))
    best = min(results, key=lambda r: r["score"])
    stats = verify(best["geometry"], best["params"], n_verify, base)
    write_report(Path(out), best, stats, results, n_search, n_verify, time.time() - t0)
    Path(out).with_suffix(".json").write_text(json.dumps({"best": best, "all": results}, indent=1, default=float))
    return best, stats


if __name__ == "__main__":
    import sys

    main(quick="--quick" in sys.argv)
