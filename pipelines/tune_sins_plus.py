"""SINS+, the paper's future work built (section 4), designed and tuned on calibration worlds only.

SINS+ is SINS with goal-directed selection (``sins.selection=goal``: among the cases that match well
enough, the one whose next association heads for the desired configuration, D90) and the indexed case
memory (``sins.memory=indexed``: exact, the flat scan's case, D91) with a library larger than the
paper's bound. This pipeline chooses its one open constant, the library's size, and writes
``docs/sins-plus.md``. Its worlds are calibration worlds on their own seed stream
(``calibration-sins-plus``), never the peers' world sets nor the experiments'; the paper's SINS rows are
never read.

The protocol (written and committed before any result of SINS+ existed, and not changed after):

1. The baseline is SINS at its defaults (the paper's similar-case selection, the flat memory,
   max-cases 20, max-size 15, control-interval 4). Each candidate is SINS+ at one max-cases,
   ``CANDIDATES``; the goal-directed selection's target stays at its default reading (D90), untuned.
   Two more variants are run for the record and decide nothing: the goal-directed selection alone
   (flat memory, 20 cases) and the larger library alone (similar selection, indexed memory, 300 cases).
2. Every variant runs ``REPLICATIONS`` replications of ``WORLDS`` worlds at 15% and at 50% clutter;
   all variants of a replication see the same worlds and random streams (paired).
3. For each candidate, against the baseline, with the ablation's statistics
   (``pipelines.ablate_defaults.compare``: a bootstrap over replications, 2000 resamples, 95% CIs):
   ``d_solved`` (percent solved, candidate minus baseline, mean of both clutters) and ``r_steps``
   (average steps, candidate / baseline, mean of the two per-clutter ratios). A candidate is clearly
   better when the CI of ``d_solved`` lies above 0, or above -1 point with the CI of ``r_steps`` below
   0.95 (``ablate_defaults.clearly_better``).
4. SINS+'s max-cases is the clearly better candidate with the highest ``d_solved``, candidates within
   1 point of it ranked by the lowest ``r_steps`` (``ablate_defaults.decide``). If no candidate is
   clearly better, SINS+ is still defined (what is measured is the design, not a winner): the
   candidate with the highest ``d_solved``, then within 1 point the lowest ``r_steps``, and the
   document says that none was clearly better than SINS on these worlds.
5. The chosen max-cases is written into ``systems.sins_plus`` (conf/config.yaml) by hand, in a commit
   of its own; only then is SINS+ run, once, on the peers' world sets (``sins run experiment=peers``),
   and reports/peers compares it with SINS, Learning Momentum and the bandit with the same paired
   tests and controls as every other peer. The README says what SINS+ gains and where it loses,
   whatever the result.

Run: ``python -m pipelines.tune_sins_plus`` (``--quick`` for a small run that decides nothing).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pandas as pd

from pipelines import ablate_defaults as ab
from sins_cli.model.files import write_text

CANDIDATES = (100, 300, 1000)
PLUS = ["sins.selection=goal", "sins.memory=indexed"]
RECORD_ONLY = {"goal selection alone (flat, 20 cases)": ["sins.selection=goal", "sins.max_cases=20"],
               "larger library alone (similar, indexed, 300 cases)": ["sins.memory=indexed", "sins.max_cases=300"]}
WORLDS = 200
REPLICATIONS = 5
STREAM = "calibration-sins-plus"
BASELINE = "SINS (defaults)"


def _label(m: int) -> str:
    return f"SINS+ max-cases {m}"


def variants() -> dict:
    """label -> overrides of every variant run (the baseline first, then the candidates, then the record)."""
    out = {BASELINE: list(ab.SETTING)}
    out.update({_label(m): ab.SETTING + PLUS + [f"sins.max_cases={m}"] for m in CANDIDATES})
    out.update({k: ab.SETTING + v for k, v in RECORD_ONLY.items()})
    return out


def choose(comparisons: dict) -> tuple[int, bool]:
    """(max-cases, whether it was clearly better): the protocol's steps 3-4."""
    picked = ab.decide(None, comparisons)
    if picked is not None:
        return picked, True
    top = max(c["d_solved"] for c in comparisons.values())
    near = {m: c for m, c in comparisons.items() if c["d_solved"] >= top - ab.TIE_PP}
    return min(near, key=lambda m: near[m]["r_steps"]), False


def main(quick: bool = False, out: str = "docs/sins-plus.md", workers: int = 2) -> dict:
    from sins_cli.run.executors import worker_map

    t0 = time.time()
    reps = 2 if quick else REPLICATIONS
    worlds = 30 if quick else WORLDS
    ab_stream = ab.STREAM
    ab.STREAM = STREAM  # ablate_defaults' runner, on this pipeline's own calibration stream
    try:
        with worker_map(workers) as pmap:
            df = pd.DataFrame(pmap(ab._run, ab._jobs(variants(), reps, worlds)))
    finally:
        ab.STREAM = ab_stream
    comps = {m: ab.compare(ab._per_rep(df, _label(m), "percent_solved"), ab._per_rep(df, BASELINE, "percent_solved"),
                           ab._per_rep(df, _label(m), "avg_steps"), ab._per_rep(df, BASELINE, "avg_steps"), _label(m))
             for m in CANDIDATES}
    record = {k: ab.compare(ab._per_rep(df, k, "percent_solved"), ab._per_rep(df, BASELINE, "percent_solved"),
                            ab._per_rep(df, k, "avg_steps"), ab._per_rep(df, BASELINE, "avg_steps"), k)
              for k in RECORD_ONLY}
    chosen, better = choose(comps)
    write_doc(Path(out), df, comps, record, chosen, better, reps, worlds, time.time() - t0, quick)
    return {"max_cases": chosen, "clearly_better": better}


def write_doc(path: Path, runs: pd.DataFrame, comps: dict, record: dict, chosen: int, better: bool, reps: int,
              worlds: int, wall: float, quick: bool) -> None:
    lines = ["# SINS+: the paper's future work, tuned on calibration worlds", "",
             "Generated by `python -m pipelines.tune_sins_plus` (`pipelines/tune_sins_plus.py`; its docstring holds "
             "the protocol, committed before any result of SINS+ existed). SINS+ = goal-directed selection "
             "(`sins.selection=goal`, D90) + the exact indexed memory (`sins.memory=indexed`, D91) + a larger "
             f"library. Calibration worlds on their own seed stream (`{STREAM}`), {worlds} worlds x {reps} "
             "replications per clutter (15% and 50%); the paper's SINS rows and the peers' world sets are never "
             "used.", ""]
    if quick:
        lines += ["**A quick run: it decides nothing.**", ""]
    lines += [f"Wall time {wall:.0f} s.", "", "## The decision", "",
              "| variant | d_solved [95% CI] | r_steps [95% CI] | clearly better |", "|---|---|---|---|"]
    for m, c in comps.items():
        lines.append(f"| {_label(m)} | {c['d_solved']:+.2f} {ab._ci(c['d_lo'], c['d_hi'])} | {c['r_steps']:.3f} "
                     f"{ab._ci(c['r_lo'], c['r_hi'], '{:.3f}')} | {'yes' if ab.clearly_better(c) else 'no'} |")
    lines += ["", f"**Chosen: max-cases {chosen}** ("
              + ("clearly better than SINS on these worlds)." if better else
                 "no candidate was clearly better than SINS on these worlds: by the protocol's step 4, the highest "
                 "d_solved, then the fewest steps).") + "", "",
              "For the record (they decide nothing):", "",
              "| variant | d_solved [95% CI] | r_steps [95% CI] | clearly better |", "|---|---|---|---|"]
    for k, c in record.items():
        lines.append(f"| {k} | {c['d_solved']:+.2f} {ab._ci(c['d_lo'], c['d_hi'])} | {c['r_steps']:.3f} "
                     f"{ab._ci(c['r_lo'], c['r_hi'], '{:.3f}')} | {'yes' if ab.clearly_better(c) else 'no'} |")
    lines += ["", "## Every variant", "", "Means over replications; `cases` = library size after the last world.", "",
              "| variant | clutter | solved % | steps | collisions | cases | created late |", "|---|---|---|---|---|---|---|"]
    for (var, clutter), g in runs.groupby(["variant", "clutter"], sort=False):
        lines.append(f"| {var} | {int(clutter * 100)}% | {g['percent_solved'].mean():.1f} | {g['avg_steps'].mean():.1f} "
                     f"| {g['avg_virtual_collisions'].mean():.2f} | {g['final_cases'].mean():.1f} | "
                     f"{g['created_late'].mean():.1f} |")
    write_text(path, "\n".join(lines) + "\n")


if __name__ == "__main__":
    print(main(quick="--quick" in sys.argv))
