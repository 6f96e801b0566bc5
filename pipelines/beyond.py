"""Beyond the paper: the questions a modern reader asks (docs/beyond.md).

1. shortest: the true shortest collision-free path (``sins_cli/shortest.py``) beside the
   paper's Euclidean optimum; the columns ``shortest_distance`` and
   ``actual_shortest_ratio`` of every run (``world.shortest_path``, on by default).
2. static-best: the best fixed parameters per clutter (15%, 50%) by a seeded random
   search with local refinement on *training* worlds (seed stream "beyond-training",
   disjoint from the test worlds), then SINS against it on the test worlds
   (seed stream "beyond-test") with replications.
3. transfer: case libraries learned on training worlds at one clutter (experiment
   ``beyond_learn``, replication r's library for test replication r), used frozen
   (``sins.learning=false``) or as a warm start (learning on) on the test worlds of
   both clutters, against SINS learning from nothing.
4. ablations of choices the paper leaves open or makes (rho's velocity term, no
   explore, no extend, a single case, lambda 0.5).
5. unseen worlds: 30% clutter, a 100 x 100 world, obstacle radii 1-3 (never used by the
   calibration): SINS against the static systems and static-best.

Then ``sins_cli.report.extensions`` writes ``<reports_dir>/beyond/report.md`` and its figures
from the results alone (plus the search's JSON).

Run: ``python -m pipelines.beyond [overrides]`` (for example ``replications=10``,
``worlds=200``, ``executor=serial``, ``results_dir=out/``). The stage's own settings (the
search budget, the bootstrap, the parts) are the config's ``beyond`` section
(``conf/beyond/default.yaml``, checked like every key), e.g. ``beyond.search.points=64``; they
are in no task's config hash. From code: ``run(overrides, quiet=None)``
returns the report's path. Every sub-run is resumable like any stage: finished
tasks with the same config hash are skipped.
"""

from __future__ import annotations

import copy
import hashlib
import json
import sys
import time
import zlib
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from sins_cli.run import stages as stage
from sins_cli.run.stages import StageSummary, run_stage
from sins_cli.run import store
from sins_cli.config import compose_config, conf_dir, config_hash, settings_of
from sins_cli.model.names import PARAM_NAMES
from sins_cli.run.executors import worker_map
from sins_cli.run.tasks import plan_tasks

TRAIN_STREAM = "beyond-training"
TEST_STREAM = "beyond-test"

# the beyond section's defaults as conf/beyond/default.yaml writes them (the run reads the composed config)
DEFAULTS = OmegaConf.to_container(OmegaConf.load(conf_dir() / "beyond" / "default.yaml"))

SEARCH_CLUTTERS = {"c15": 0.15, "c50": 0.5}

# ablations: name -> (overrides, what it is); each runs SINS alone on the test worlds
ABLATIONS = {
    "rho_literal": (["sins.rho_velocity=literal"],
                    "rho's velocity term as printed, beta * v / v_max (default: the text's beta * (1 - v / v_max), D8)"),
    "no_explore": (["sins.explore=false"], "no explore: a bad outcome leaves the case unchanged (sins.explore)"),
    "no_extend": (["sins.extend=false"], "no extend: cases never grow beyond one association (sins.extend); "
                  "the environment history and the matching keep max-size 15"),
    "single_case": (["sins.max_cases=1"], "a single case (max-cases 1): create_case fires only for the first case"),
    "lam05": (["sins.lam=0.5"], "reinforcement rate lambda 0.5 instead of 0.9"),
}

# transfer: name -> (sequence whose library is used, learning on?)
TRANSFER = {
    "frozen_from15": ("c15", False),
    "frozen_from50": ("c50", False),
    "warm_from15": ("c15", True),
    "warm_from50": ("c50", True),
}

# unseen worlds: experiment config name (conf/experiment/) -> its sequences' static-best choice
UNSEEN = ("beyond_unseen_c30", "beyond_unseen_large", "beyond_unseen_small")


def _log(msg: str, quiet: bool) -> None:
    if not quiet:
        print(f"[beyond] {msg}", file=sys.stderr, flush=True)


def split_overrides(overrides: list[str]) -> tuple[list[str], dict]:
    """(the overrides of the sub-runs, the stage's own settings): the config composed with every
    override, so a bad ``beyond.*`` value fails here with its one-line ConfigError, before anything
    runs; the sub-runs get the overrides but the ``beyond.*`` and ``experiment=`` ones."""
    cfg = compose_config([o for o in overrides if not o.startswith("experiment=")] + ["experiment=beyond_main"])
    hydra = [o for o in overrides if not o.startswith(("beyond.", "experiment="))]
    return hydra, OmegaConf.to_container(cfg.beyond, resolve=True)


def beyond_dir(results_dir) -> Path:
    return Path(results_dir) / "beyond"


# --- 1. shortest paths: cost per world ------------------------------------------------------------

def time_shortest(hydra: list[str], n_worlds: int = 200) -> dict:
    """Wall time of the shortest-path kernel per world, on the test worlds of every condition."""
    from sins_cli.kernels.shortest import shortest_of_world
    from sins_cli.model.simulate import world_at

    out = {}
    for exp in ("beyond_main",) + UNSEEN:
        cfg = compose_config(hydra + [f"experiment={exp}"])
        settings = settings_of(cfg)
        stream = cfg.experiment.world_stream
        for seq, segs in settings["experiment"]["sequences"].items():
            clutter = float(segs[0]["clutter"])
            worlds = [world_at(settings, stream, seq, 0, i, clutter)[1] for i in range(n_worlds)]
            shortest_of_world(worlds[0])  # compiled or loaded before timing
            t0 = time.perf_counter_ns()
            for w in worlds:
                shortest_of_world(w)
            ms = (time.perf_counter_ns() - t0) / 1e6 / len(worlds)
            out[f"{exp}/{seq}"] = {"ms_per_world": ms, "obstacles": float(np.mean([len(w.obs_x) for w in worlds])),
                                   "worlds": len(worlds)}
    return out


# --- 2. static-best: the offline search -----------------------------------------------------------

def _training_worlds(settings: dict, clutter: float, n: int, sequence: str):
    from sins_cli.model.simulate import world_at

    return [world_at(settings, TRAIN_STREAM, sequence, 0, i, clutter) for i in range(n)]


def _evaluate_chunk(args):
    settings, clutter, n, sequence, points = args
    from sins_cli.run.calibration import evaluate_points

    worlds = _training_worlds(settings, clutter, n, sequence)
    res = evaluate_points(worlds, settings, [np.asarray(p, dtype=float) for p in points], ("static-best",))
    return res[:, [0, 1, 4]]  # solved fraction, steps, virtual collisions


def _evaluate(settings, clutter, n, sequence, points, workers):
    """(solved fraction, mean steps, mean collisions) per point; the objective is steps + collisions."""
    points = [list(map(float, p)) for p in points]
    if workers <= 1 or len(points) < 2:
        return _evaluate_chunk((settings, clutter, n, sequence, points))
    chunks = [points[k::workers] for k in range(workers)]
    with worker_map(workers) as pmap:
        parts = pmap(_evaluate_chunk, [(settings, clutter, n, sequence, c) for c in chunks])
    res = np.zeros((len(points), 3))
    for k, part in enumerate(parts):
        res[k::workers] = part
    return res


def _round_point(p, lo, hi):
    p = np.clip(np.asarray(p, dtype=float), lo, hi)
    return [round(float(p[0]), 3), round(float(p[1]), 3), round(float(p[2]), 3), float(int(round(p[3])))]


def search_static_best(settings: dict, spec: dict, quiet: bool = True) -> dict:
    """Random search + local refinement, per clutter, on training worlds; returns the winners."""
    lo = np.array([settings["params"][n][0] for n in PARAM_NAMES], dtype=float)
    hi = np.array([settings["params"][n][1] for n in PARAM_NAMES], dtype=float)
    workers = int(spec["workers"])
    out = {}
    for seq, clutter in SEARCH_CLUTTERS.items():
        t0 = time.perf_counter()
        rng = np.random.default_rng([int(spec["seed"]), zlib.crc32(f"static-best-{seq}".encode())])
        calibrated = [[float(settings["systems"][s][n]) for n in PARAM_NAMES] for s in ("static15", "static50")]
        pts = [_round_point(p, lo, hi) for p in calibrated]
        pts += [_round_point(lo + rng.random(4) * (hi - lo), lo, hi) for _ in range(int(spec["points"]))]
        res = _evaluate(settings, clutter, int(spec["worlds"]), f"search-{seq}", pts, workers)
        cost = list(res[:, 1] + res[:, 2])
        history = [{"round": 0, "evaluated": len(pts), "best": float(min(cost))}]
        for rnd in range(int(spec["refine_rounds"])):
            best = np.asarray(pts[int(np.argmin(cost))])
            new = [_round_point(best + rng.normal(0.0, float(spec["refine_sd"]), 4) * (hi - lo), lo, hi)
                   for _ in range(int(spec["refine_points"]))]
            r = _evaluate(settings, clutter, int(spec["worlds"]), f"search-{seq}", new, workers)
            pts += new
            res = np.vstack([res, r])
            cost += list(r[:, 1] + r[:, 2])
            history.append({"round": rnd + 1, "evaluated": len(pts), "best": float(min(cost))})
        order = np.argsort(np.asarray(cost), kind="stable")
        finalists = []
        for i in order:
            if pts[i] not in finalists:
                finalists.append(pts[i])
            if len(finalists) == int(spec["finalists"]):
                break
        sel = _evaluate(settings, clutter, int(spec["select_worlds"]), f"select-{seq}", finalists + calibrated,
                        workers)
        sel_cost = sel[:, 1] + sel[:, 2]
        # the winner: the lowest selection objective among the finalists and the calibrated points
        # (so static-best is never worse than the calibration on the selection worlds)
        candidates = finalists + calibrated
        k = int(np.argmin(sel_cost))
        out[seq] = {
            "clutter": clutter,
            "params": dict(zip(PARAM_NAMES, candidates[k])),
            "winner": (f"finalist {k + 1}" if k < len(finalists) else
                       f"calibrated {('static15', 'static50')[k - len(finalists)]}"),
            "search_objective": float(cost[pts.index(_round_point(candidates[k], lo, hi))]),
            "select": {"objective": float(sel_cost[k]), "solved": float(sel[k, 0]), "steps": float(sel[k, 1]),
                       "collisions": float(sel[k, 2])},
            "calibrated_select": {name: {"objective": float(sel_cost[len(finalists) + j]),
                                         "solved": float(sel[len(finalists) + j, 0]),
                                         "steps": float(sel[len(finalists) + j, 1]),
                                         "collisions": float(sel[len(finalists) + j, 2])}
                                  for j, name in enumerate(("static15", "static50"))},
            "finalists": [{"params": dict(zip(PARAM_NAMES, f)), "select_objective": float(sel_cost[j])}
                          for j, f in enumerate(finalists)],
            "history": history,
            "evaluations": len(pts),
            "wall_s": time.perf_counter() - t0,
        }
        _log(f"static-best {seq}: {candidates[k]} objective {sel_cost[k]:.1f} on the selection worlds "
             f"({len(pts)} points, {time.perf_counter() - t0:.0f} s)", quiet)
    return out


def static_best(hydra: list[str], spec: dict, results_dir, quiet: bool) -> dict:
    """The search's result, cached in <results_dir>/beyond/static_best.json under a hash of its inputs."""
    settings = settings_of(compose_config(hydra + ["experiment=beyond_main", "system=static15"]))
    relevant = {k: settings[k] for k in ("seed", "world", "robot", "params", "max_steps")}
    relevant["systems"] = {s: settings["systems"][s] for s in ("static15", "static50")}
    key = config_hash({"spec": {k: v for k, v in spec.items() if k != "workers"}, "settings": relevant,
                       "version": 2})
    path = beyond_dir(results_dir) / "static_best.json"
    if path.is_file():
        cached = json.loads(path.read_text())
        if cached.get("key") == key:
            _log("static-best: cached search reused", quiet)
            return cached
    result = {"key": key, "spec": spec, "stream": TRAIN_STREAM, "per_clutter": search_static_best(settings, spec, quiet)}
    store.write_json(result, path)
    return result


def best_overrides(best: dict) -> list[str]:
    """systems.static15 <- static-best for 15%, systems.static50 <- static-best for 50%."""
    out = []
    for system, seq in (("static15", "c15"), ("static50", "c50")):
        for name, value in best["per_clutter"][seq]["params"].items():
            out.append(f"systems.{system}.{name}={value!r}")
    return out


# --- 3. transfer: runs with one saved library per replication -------------------------------------

def _file_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def learned_libraries(results_dir, sequence: str) -> dict[int, Path]:
    """replication -> the case library beyond_learn saved for ``sequence``."""
    manifest = store.load_manifest(results_dir, "beyond_learn")
    out = {}
    for task_id, entry in manifest["tasks"].items():
        if entry.get("sequence") == sequence:
            out[int(entry["replication"])] = Path(results_dir) / "cases" / "experiment=beyond_learn" / f"{task_id}.parquet"
    return out


def run_planned(cfg, tasks, quiet: bool) -> StageSummary:
    """``sins_cli.run.stages.run_planned``, with the summary line logged."""
    summary = stage.run_planned(cfg, tasks, quiet)
    _log(summary.line(), quiet)
    return summary


def run_transfer(name: str, hydra: list[str], libraries: dict[int, Path], learning: bool, quiet: bool):
    overrides = hydra + ["experiment=beyond_main", f"experiment.name={name}", "experiment.systems=[sins]",
                         f"sins.learning={'true' if learning else 'false'}"]
    cfg = compose_config(overrides)
    tasks = plan_tasks(cfg, overrides)
    for t in tasks:
        if t.replication not in libraries:
            raise RuntimeError(f"{name}: no learned library for replication {t.replication} (run beyond_learn)")
        lib = libraries[t.replication]
        t.settings = copy.deepcopy(t.settings)
        t.settings["sins"]["initial_cases"] = lib.as_posix()
        t.config_hash = config_hash({"task": t.config_hash, "library": _file_hash(lib)})
    return run_planned(cfg, tasks, quiet)


# --- the stage -----------------------------------------------------------------------------------

def _stage(experiment: str, overrides: list[str], quiet: bool) -> StageSummary:
    summary = run_stage(experiment, overrides, quiet=True)
    _log(summary.line(), quiet)
    return summary


def run(overrides: list[str], quiet: bool | None = None) -> Path:
    """Run (or resume) every part beyond the paper and write <reports_dir>/beyond/report.md; returns its path."""
    from sins_cli.report.extensions import build_report

    t0 = time.perf_counter()
    hydra, own = split_overrides(list(overrides))
    cfg = compose_config(hydra + ["experiment=beyond_main"])
    quiet = bool(cfg.quiet) if quiet is None else quiet
    results_dir, reports_dir = str(cfg.results_dir), str(cfg.reports_dir)
    parts = set(own["parts"])
    meta = {"ablations": {k: {"overrides": v[0], "what": v[1]} for k, v in ABLATIONS.items()},
            "transfer": {k: {"library": v[0], "learning": v[1]} for k, v in TRANSFER.items()},
            "bootstrap": own["bootstrap"], "replications": int(cfg.replications), "worlds": int(cfg.worlds)}

    _stage("beyond_main", hydra, quiet)
    if "shortest" in parts:
        meta["shortest_timing"] = time_shortest(hydra)
    best = None
    if "static_best" in parts or "unseen" in parts:
        best = static_best(hydra, own["search"], results_dir, quiet)
        meta["static_best"] = best
    if "static_best" in parts:
        _stage("beyond_main", hydra + ["experiment.name=beyond_best", "experiment.systems=[static15,static50]"]
               + best_overrides(best), quiet)
    if "transfer" in parts:
        _stage("beyond_learn", hydra, quiet)
        for name, (source, learning) in TRANSFER.items():
            run_transfer(f"beyond_{name}", hydra, learned_libraries(results_dir, source), learning, quiet)
    if "ablations" in parts:
        for name, (extra, _) in ABLATIONS.items():
            _stage("beyond_main", hydra + [f"experiment.name=beyond_ablate_{name}", "experiment.systems=[sins]"]
                   + extra, quiet)
    if "unseen" in parts:
        for exp in UNSEEN:
            _stage(exp, hydra, quiet)
            _stage(exp, hydra + [f"experiment.name={exp}_best", "experiment.systems=[static15,static50]"]
                   + best_overrides(best), quiet)
    meta["wall_s"] = time.perf_counter() - t0
    store.write_json(meta, beyond_dir(results_dir) / "meta.json")
    path = build_report(results_dir, reports_dir, meta)
    _log(f"report: {path} ({time.perf_counter() - t0:.0f} s)", quiet)
    return path


if __name__ == "__main__":
    from sins_cli.config import ConfigError

    try:
        run(sys.argv[1:])
    except ConfigError as exc:  # the CLI's one line and exit code, without the CLI
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
