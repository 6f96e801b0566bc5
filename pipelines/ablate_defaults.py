"""Choosing the defaults of the project's own constants and readings by ablation.

The paper leaves several constants and readings open (docs/decisions.md). Each one
that moves results is a config key, and its default is chosen here, on calibration
worlds (their own seed stream, ``calibration-ablation``, never the experiments'
worlds), by a rule fixed before the runs. The paper's SINS rows are never
consulted; only SINS's own estimators on these worlds are.

The rule (written before any run, and not changed after):

1. SINS runs at the paper's recommended setting (max-cases 20, max-size 15,
   control-interval 4), ``REPLICATIONS`` replications of ``WORLDS`` worlds at 15%
   and at 50% clutter. All variants of a replication see the same worlds and the
   same random streams, so they are compared in pairs.
2. The factors are decided one at a time, in the order of ``FACTORS``; each is
   decided with the decisions before it applied. A factor starts at its baseline:
   the paper's printed reading where there is one, else the earlier default.
3. For each alternative value, with a bootstrap over replications (2000
   resamples, 95% percentile CIs):

   - ``d_solved``: percent solved, alternative minus baseline, averaged over both
     clutters [points];
   - ``r_steps``: average steps, alternative / baseline, averaged over both
     clutters (the mean of the two per-clutter ratios).

   The alternative is *clearly better* when the CI of ``d_solved`` lies above 0,
   or when the CI of ``d_solved`` lies above -1 point and the CI of ``r_steps``
   lies below 0.95 (at least 5% fewer steps without losing worlds).
4. If no alternative is clearly better, the baseline stays. Otherwise the clearly
   better alternative with the highest ``d_solved`` estimate wins; alternatives
   within 1 point of it are ranked by the lowest ``r_steps`` estimate.

The same run also checks the averaging of actual/optimal (``estimators.ratio_over``):
the paper's tables give average distance / average actual-optimal of 40.6-40.8 in
all ten columns, which holds when both are averaged over the same worlds.

Writes ``docs/ablation-defaults.md``. Run: ``python -m pipelines.ablate_defaults``
(``--quick`` for a small run).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from sins_cli.model.files import write_text

# (config key, baseline, alternatives, why the baseline is the baseline)
FACTORS = (
    ("sins.reinforce_align", "printed", ["next"], "the paper's print (D11)"),
    ("sins.rho_velocity", "text", ["literal"], "the text's reading (D8)"),
    ("sins.reinforce_weights", "printed", ["recency"], "the paper's print (D10)"),
    ("sins.explore_range", "case", ["full"], "the paper prints random(min C_output_k, max C_output_k) (D29)"),
    ("sins.create_min_uses", 1, [2, 3, 5], "the literal formula: one past use (D30)"),
    ("sins.replacement", "none", ["least_used"], "the paper replaces no case (D31)"),
    ("sins.good_motion", 0.2, [0.1, 0.35, 0.5, 0.7], "the earlier default (D13)"),
)
SETTING = ["sins.max_cases=20", "sins.max_size=15", "sins.control_interval=4"]
WORLDS = 200
REPLICATIONS = 10
CLUTTERS = (0.15, 0.5)
RESAMPLES = 2000
SEED = 1993
SOLVED_FLOOR_PP = -1.0
STEPS_GAIN = 0.95
TIE_PP = 1.0
STREAM = "calibration-ablation"


def _ov(key: str, value) -> str:
    return f"{key}={value}"


def _run(args):
    """One SINS variant on one calibration sequence: per-replication estimators and library sizes."""
    label, overrides, clutter, rep, worlds, system = args
    from dataclasses import replace

    from sins_cli.config import compose_config, settings_of
    from sins_cli.analysis.estimators import EstimatorSettings, estimators_of
    from sins_cli.model.simulate import run_sequence

    cfg = compose_config(["experiment=single", f"system={system}", "world.shortest_path=false"] + overrides)
    settings = settings_of(cfg)
    rows, _, _ = run_sequence(settings, STREAM, f"c{clutter}", [{"clutter": clutter, "worlds": worlds}], rep,
                              system)
    df = pd.DataFrame(rows)
    out = {"variant": label, "clutter": clutter, "replication": rep}
    est = EstimatorSettings.of(cfg.estimators)  # the config's; each averaging of actual/optimal beside it
    for ratio_over in ("all", "solved"):
        out[f"ratio_{ratio_over}"] = estimators_of(df, settings=replace(est, ratio_over=ratio_over))[
            "avg_actual_optimal"]
    out.update(estimators_of(df, settings=est))
    full = df.index[df["n_cases"] >= int(settings["sins"]["max_cases"])]
    out["final_cases"] = int(df["n_cases"].iloc[-1])
    out["created"] = int(df["created"].sum())
    out["created_late"] = int(df["created"].iloc[len(df) // 2:].sum())
    out["world_full"] = int(full[0]) if len(full) else -1
    return out


def _per_rep(df: pd.DataFrame, variant: str, column: str) -> np.ndarray:
    """replications x clutters of one estimator."""
    g = df[df["variant"] == variant].pivot_table(index="replication", columns="clutter", values=column)
    return g.sort_index().sort_index(axis=1).to_numpy(float)


def compare(alt: np.ndarray, base: np.ndarray, alt_steps: np.ndarray, base_steps: np.ndarray, key: str) -> dict:
    """d_solved and r_steps with bootstrap CIs over replications (rows); columns are clutters."""
    rng = np.random.default_rng([SEED, sum(key.encode())])
    n = alt.shape[0]
    d = (alt - base).mean(axis=1)
    d_est = float(d.mean())
    r_est = float(np.mean(alt_steps.mean(axis=0) / base_steps.mean(axis=0)))
    if n < 2:
        return {"d_solved": d_est, "d_lo": np.nan, "d_hi": np.nan, "r_steps": r_est, "r_lo": np.nan, "r_hi": np.nan}
    idx = rng.integers(0, n, size=(RESAMPLES, n))
    d_b = d[idx].mean(axis=1)
    r_b = (alt_steps[idx].mean(axis=1) / base_steps[idx].mean(axis=1)).mean(axis=1)
    d_lo, d_hi = np.quantile(d_b, [0.025, 0.975])
    r_lo, r_hi = np.quantile(r_b, [0.025, 0.975])
    return {"d_solved": d_est, "d_lo": float(d_lo), "d_hi": float(d_hi), "r_steps": r_est, "r_lo": float(r_lo),
            "r_hi": float(r_hi)}


def clearly_better(c: dict) -> bool:
    """The rule's test of one alternative against the baseline (module docstring, step 3)."""
    if np.isnan(c["d_lo"]):
        return False
    return c["d_lo"] > 0.0 or (c["d_lo"] > SOLVED_FLOOR_PP and c["r_hi"] < STEPS_GAIN)


def decide(baseline, comparisons: dict):
    """The rule's choice (step 4): comparisons maps alternative -> compare() dict."""
    better = {a: c for a, c in comparisons.items() if clearly_better(c)}
    if not better:
        return baseline
    top = max(c["d_solved"] for c in better.values())
    near = {a: c for a, c in better.items() if c["d_solved"] >= top - TIE_PP}
    return min(near, key=lambda a: near[a]["r_steps"])


def _jobs(labels_overrides: dict, reps: int, worlds: int, system: str = "sins"):
    return [(lab, ov, c, r, worlds, system) for lab, ov in labels_overrides.items() for c in CLUTTERS
            for r in range(reps)]


def main(quick: bool = False, out: str = "docs/ablation-defaults.md", workers: int = 2) -> dict:
    t0 = time.time()
    reps = 3 if quick else REPLICATIONS
    worlds = 40 if quick else WORLDS
    chosen: dict = {}
    frames, decisions = [], []
    from sins_cli.run.executors import worker_map

    with worker_map(workers) as pmap:
        for key, baseline, alts, why in FACTORS:
            fixed = SETTING + [_ov(k, v) for k, v in chosen.items()]
            labels = {f"{key}={v}": fixed + [_ov(key, v)] for v in [baseline] + alts}
            df = pd.DataFrame(pmap(_run, _jobs(labels, reps, worlds)))
            df["factor"] = key
            frames.append(df)
            base_label = f"{key}={baseline}"
            comps = {}
            for v in alts:
                lab = f"{key}={v}"
                comps[v] = compare(_per_rep(df, lab, "percent_solved"), _per_rep(df, base_label, "percent_solved"),
                                   _per_rep(df, lab, "avg_steps"), _per_rep(df, base_label, "avg_steps"), lab)
            pick = decide(baseline, comps)
            chosen[key] = pick
            decisions.append((key, baseline, why, comps, pick))
        statics = {s: [] for s in ("static15", "static50", "staticH", "random")}
        sdf = pd.DataFrame(pmap(_run, [j for s in statics for j in _jobs({s: []}, reps, worlds, s)]))
    all_runs = pd.concat(frames, ignore_index=True)
    write_doc(Path(out), all_runs, decisions, sdf, chosen, reps, worlds, time.time() - t0)
    return chosen


def _paper_check() -> pd.DataFrame:
    from sins_cli.report.paper import paper_tables

    p = paper_tables()
    rows = []
    for clutter, g in p.groupby("clutter"):
        for system in ("static15", "static50", "staticH", "random", "sins"):
            d = float(g[g["estimator"] == "avg_distance"][system].iloc[0])
            r = float(g[g["estimator"] == "avg_actual_optimal"][system].iloc[0])
            s = float(g[g["estimator"] == "percent_solved"][system].iloc[0])
            rows.append({"clutter": clutter, "system": system, "solved": s, "distance": d, "ratio": r,
                         "distance_over_ratio": d / r})
    return pd.DataFrame(rows)


def _ci(lo, hi, fmt="{:+.2f}") -> str:
    return "n/a" if np.isnan(lo) else f"[{fmt.format(lo)}, {fmt.format(hi)}]"


def write_doc(path: Path, runs: pd.DataFrame, decisions, statics: pd.DataFrame, chosen: dict, reps: int,
              worlds: int, wall: float) -> None:
    lines = ["# Defaults of the project's own constants, by ablation on calibration worlds", "",
             "Generated by `python -m pipelines.ablate_defaults` (`pipelines/ablate_defaults.py`; its docstring",
             "holds the decision rule, written before the runs). SINS at max-cases 20, max-size 15,",
             f"control-interval 4 on calibration worlds (their own seed stream), {worlds} worlds x {reps} replications",
             "per clutter; the factors are decided one at a time in the order below, each with the earlier",
             "decisions applied. The paper's SINS rows are never consulted.", "",
             "**The rule.** `d_solved` = percent solved, alternative minus baseline, mean of both clutters;",
             "`r_steps` = average steps, alternative / baseline, mean of the two per-clutter ratios; 95% bootstrap",
             f"CIs over replications. An alternative is clearly better when the `d_solved` CI is above 0, or above "
             f"{SOLVED_FLOOR_PP:g}",
             f"point with the `r_steps` CI below {STEPS_GAIN:g}. No clearly better alternative: the baseline stays.",
             f"Among clearly better ones: the highest `d_solved`, then (within {TIE_PP:g} point) the lowest `r_steps`.",
             "", f"Wall time {wall:.0f} s.", "", "## Decisions", "",
             "| factor | baseline (why) | alternative | d_solved [95% CI] | r_steps [95% CI] | clearly better | chosen |",
             "|---|---|---|---|---|---|---|"]
    for key, baseline, why, comps, pick in decisions:
        for v, c in comps.items():
            lines.append(f"| `{key}` | {baseline} ({why}) | {v} | {c['d_solved']:+.2f} {_ci(c['d_lo'], c['d_hi'])} | "
                         f"{c['r_steps']:.3f} {_ci(c['r_lo'], c['r_hi'], '{:.3f}')} | "
                         f"{'yes' if clearly_better(c) else 'no'} | **{pick}** |")
    lines += ["", "Chosen defaults: " + ", ".join(f"`{k}={v}`" for k, v in chosen.items()) + ".", "",
              "## Every variant", "",
              "Means over replications. `cases` = library size after the last world; `full at` = the first world "
              "after which the library is full (mean over the replications where it fills; - if never); "
              "`created late` = cases created in the second half of the worlds (replacements included).", "",
              "| variant | clutter | solved % | steps | distance | actual/optimal | collisions | cases | full at | "
              "created | created late |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for (var, clutter), g in runs.groupby(["variant", "clutter"], sort=False):
        full = g.loc[g["world_full"] >= 0, "world_full"]
        lines.append(f"| {var} | {int(clutter * 100)}% | {g['percent_solved'].mean():.1f} | {g['avg_steps'].mean():.1f} "
                     f"| {g['avg_distance'].mean():.1f} | {g['avg_actual_optimal'].mean():.2f} | "
                     f"{g['avg_virtual_collisions'].mean():.2f} | {g['final_cases'].mean():.1f} | "
                     f"{full.mean():.1f} | {g['created'].mean():.1f} | {g['created_late'].mean():.1f} |"
                     .replace("| nan |", "| - |"))
    lines += ["", "## The averaging of actual/optimal (`estimators.ratio_over`)", "",
              "The paper's Tables 2-3: average distance / average actual-optimal in every column. With the start-goal",
              "distance about 40, the quotient is the mean optimal distance only if both averages run over the same",
              "worlds; it stays at 40.6-40.8 even where only 82% of the worlds are solved.", "",
              "| clutter | system | solved % | distance | actual/optimal | distance / ratio |", "|---|---|---|---|---|---|"]
    for _, r in _paper_check().iterrows():
        lines.append(f"| {int(r['clutter'] * 100)}% | {r['system']} | {r['solved']:.1f} | {r['distance']:.1f} | "
                     f"{r['ratio']:.2f} | {r['distance_over_ratio']:.1f} |")
    lines += ["", "Ours, the fixed systems on the same calibration worlds (start-goal distance 40), both readings:", "",
              "| clutter | system | solved % | distance | ratio over all | distance / it | ratio over solved | "
              "distance / it |", "|---|---|---|---|---|---|---|---|"]
    for (var, clutter), g in statics.groupby(["variant", "clutter"], sort=False):
        d, ra, rs = g["avg_distance"].mean(), g["ratio_all"].mean(), g["ratio_solved"].mean()
        lines.append(f"| {int(clutter * 100)}% | {var} | {g['percent_solved'].mean():.1f} | {d:.1f} | {ra:.2f} | "
                     f"{d / ra:.1f} | {rs:.2f} | {d / rs:.1f} |")
    lines += ["", "Only averaging over all worlds keeps the quotient at the mean optimal distance wherever worlds go "
              "unsolved, as the paper's columns do: `estimators.ratio_over=all` is the default."]
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text(path, "\n".join(lines) + "\n")


if __name__ == "__main__":
    print(main(quick="--quick" in sys.argv))
