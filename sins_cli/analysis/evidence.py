"""Why a claim does not hold: evidence computed from the same results, never typed in (D66).

For every claim whose verdict is not "holds", the report prints (1) how its test did on its
controls (``sins_cli.analysis.controls``), (2) the comparisons that failed or were
inconclusive, and (3) for some claims a measurement: how fast the case library fills and what
learning is worth against the frozen learner (C6), SINS's own level at 50% clutter before any
switch (C9), which time C10 was tested on, which estimators do not count (C12).

Every number here is computed from the result rows, and so is every conclusion: each sentence
that concludes something is printed only when a condition on the numbers holds, and that
condition stands in the code beside the sentence; otherwise the numbers are stated alone. The
line builders (``controls_line``, ``library_lines``, ``frozen_line``, ``switch_lines``,
``c10_lines``) take the numbers, so that each condition can be tested on both of its sides.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from sins_cli.analysis import worlds as W
from sins_cli.analysis.claims_set1 import C12_ESTIMATORS, c12_estimator_verdicts
from sins_cli.analysis.claims_set2 import c6_groups
from sins_cli.analysis.comparisons import compare, describe, replication_compare
from sins_cli.analysis.tolerances import LEARN_EARLY, SOLVED_MARGIN_PP
from sins_cli.analysis.verdicts import FAILS, HOLDS, INCONCLUSIVE

ABLATION_DOC = "../../docs/ablation-defaults.md"


def library_fill(df: pd.DataFrame) -> pd.DataFrame:
    """Per max-cases of an experiment's SINS grid: the mean first world after which the library is
    full, the share of (point, replication) runs whose library fills, and the cases created after
    world 20 per run."""
    grid = W.sins_grid(df)
    out = []
    for mc in sorted({g[0] for g in grid.values()}):
        pts = [p for p, g in grid.items() if g[0] == mc]
        full_at, late = [], []
        for _, g in df[df["point"].isin(pts)].groupby(["sequence", "point", "replication"]):
            g = g.sort_values("world_index")
            full = g.loc[g["n_cases"] >= mc, "world_index"]
            full_at.append(float(full.iloc[0]) if len(full) else np.nan)
            late.append(float(g.loc[g["world_index"] >= LEARN_EARLY, "created"].sum()))
        fa = np.asarray(full_at)
        out.append({"max_cases": mc, "runs": len(fa), "fills": float(np.mean(~np.isnan(fa))),
                    "full_at": float(np.nanmean(fa)) if np.isfinite(fa).any() else np.nan,
                    "full_by": float(np.nanmax(fa)) if np.isfinite(fa).any() else np.nan,
                    "created_after_20": float(np.mean(late))})
    return pd.DataFrame(out)


def library_growth(df: pd.DataFrame) -> pd.DataFrame:
    """Per (sequence, max_cases, world): the library size after the world and the cumulative case
    creations (replacements included), averaged over max_size and replications."""
    grid = W.sins_grid(df)
    rows = df[df["point"].isin(list(grid))].copy()
    rows["max_cases"] = rows["point"].map(lambda p: grid[p][0])
    rows = rows.sort_values(["sequence", "point", "replication", "world_index"])
    rows["created_cum"] = rows.groupby(["sequence", "point", "replication"])["created"].cumsum()
    return (rows.groupby(["sequence", "max_cases", "world_index"], sort=True)[["n_cases", "created_cum"]]
            .mean().reset_index())


# --- the lines, from numbers --------------------------------------------------------------------

def _ci(c) -> str:
    """A comparison's estimate and CI without its label, e.g. '1.400x [1.315, 1.479]'."""
    return describe(c)[len(c.label) + 2:]


def controls_line(passed: int, failed: int, total: int) -> str:
    """How the claim's test did on its controls (``passed`` + ``failed`` <= ``total``; the rest could not run)."""
    text = f"Its test gave the known answer on {passed} of its {total} controls"
    if total > 0 and passed == total:
        return text + ", so the verdict is not an artefact of the test."
    if failed > 0:
        return text + f" and the wrong one on {failed}: the verdict is not trustworthy until the test is redesigned."
    return text + f"; {total - passed} could not run (missing results), so the test is only partly checked."


def fills_early(fill: pd.DataFrame) -> bool:
    """Every run's library is full before world LEARN_EARLY (20), and no case is created after it."""
    return (len(fill) > 0 and bool((fill["fills"] == 1.0).all()) and bool((fill["full_by"] < LEARN_EARLY).all())
            and bool((fill["created_after_20"] == 0).all()))


def library_lines(fill: pd.DataFrame) -> list[str]:
    """The library's filling per max-cases, and what follows from it when it is full early."""
    if len(fill) == 0:
        return []
    parts = [f"max-cases {int(r.max_cases)}: full after world {r.full_at:.1f} on average, by world {r.full_by:.0f} "
             f"at the latest ({r.fills:.0%} of runs), {r.created_after_20:.1f} cases created after world "
             f"{LEARN_EARLY} per run" if r.fills > 0 else
             f"max-cases {int(r.max_cases)}: never full ({r.runs} runs), {r.created_after_20:.1f} cases created after "
             f"world {LEARN_EARLY} per run" for r in fill.itertuples()]
    lines = ["Case library: " + "; ".join(parts) + "."]
    if fills_early(fill):
        lines.append(f"Every run's library is full before world {LEARN_EARLY} and no case is created after it: case "
                     "creation, the learning strategy that makes a large library differ from a small one, has ended "
                     f"before the first {LEARN_EARLY}-world window closes, so a difference between 10-20 and 30-40 "
                     f"cases after world {LEARN_EARLY} cannot come from creating cases. The ablation on calibration "
                     f"worlds ([docs/ablation-defaults.md]({ABLATION_DOC})) varies `sins.create_min_uses` and tries a "
                     "replacing library (`sins.replacement=least_used`).")
    elif (fill["created_after_20"] > 0).any():
        lines.append(f"Cases are still created after world {LEARN_EARLY} (max-cases "
                     + ", ".join(f"{int(r.max_cases)}" for r in fill.itertuples() if r.created_after_20 > 0) + ").")
    return lines


def frozen_line(seq: str, learners: float, frozen: float, frozen_name: str, ratio, early=None) -> str:
    """The 10-20-case learners against the same robot with learning off: the steps, the ratio frozen /
    learners with its CI (``ratio``, a Comparison) and, ``early`` given, the same ratio in worlds 0-19."""
    text = (f"{seq}: the 10-20-case learners take {learners:.1f} steps per world against {frozen:.1f} for the same "
            f"robot with learning off ({frozen_name}), {_ci(ratio)} (frozen / learners)")
    if ratio.lo > 1:
        text += ": learning pays"
        if early is not None and early.lo > 1:
            text += f", already in worlds 0-{LEARN_EARLY - 1} ({_ci(early)})"
        elif early is not None:
            text += f"; in worlds 0-{LEARN_EARLY - 1} alone the ratio is {_ci(early)}"
    elif ratio.hi < 1:
        text += ": the learners take more steps than the frozen robot"
    else:
        text += ": no clear difference"
    return text + "."


def switch_lines(level: float, static50: float, after: list) -> list[str]:
    """C9: SINS's level at 50% clutter in set 1 (no switch) beside its level after set 4's switch;
    ``after``: (point, percent solved after the switch, Comparison of after - set 1's level)."""
    text = (f"In set 1's worlds of 50% clutter alone, with no switch, SINS solves {level:.1f}% "
            f"(static50 {static50:.1f}%)")
    if not after:
        return [text + "."]
    text += (f"; after set 4's switch to 50% its configurations solve {min(a for _, a, _ in after):.1f}-"
             f"{max(a for _, a, _ in after):.1f}% (after minus set 1's level: "
             + "; ".join(f"{p} {_ci(d)}" for p, _, d in after) + ")")
    m = SOLVED_MARGIN_PP
    if all(d.lo > -m and d.hi < m for _, _, d in after):
        text += (f": every difference is within {m:g} points, so the level after the switch is SINS's level at "
                 "50% clutter in this re-implementation, not a failure to adapt to the switch")
    elif any(d.hi < -m for _, _, d in after):
        text += f": below set 1's level by more than {m:g} points, so the switch itself costs SINS worlds"
    return [text + "."]


def c10_lines(claim) -> list[str]:
    """Which time C10 was tested on: the timing run's CPU time, or set 1's wall time when it is absent."""
    labels = [c.label for c in claim.comparisons]
    if labels and all("wall time" in label for label in labels):
        return ["These are set 1's wall times, measured while other tasks shared the machine, so the machine's "
                "load moves them; the timing run (`sins run experiment=timing`, D65) measures CPU time instead."]
    return []


# --- the measurements, from the rows ---------------------------------------------------------------

def _c6(data: dict) -> list[str]:
    df = data.get("set2")
    if df is None or len(df) == 0 or not W.sins_grid(df):
        return []
    fill = library_fill(df)
    lines = library_lines(fill)
    frozen = W.frozen_points(df)
    try:
        fast = list(c6_groups(df)[0])
    except (W.NotRun, ValueError, TypeError, IndexError, KeyError):
        fast = []
    if not frozen or not fast:
        return lines
    for clutter in (0.15, 0.5):
        try:
            seq = W.sequence_of(df, clutter)
            learners = W.world_matrix(df, seq, fast, "steps")
            still = W.world_matrix(df, seq, frozen[0], "steps")
            ratio = compare(f"{seq} evidence, steps, {frozen[0]} / 10-20 cases", still, learners, "ratio", "above",
                            1.0, "ratio")
            first = lambda w: w < LEARN_EARLY  # noqa: E731
            early = compare(f"{seq} evidence, steps of worlds 0-{LEARN_EARLY - 1}, {frozen[0]} / 10-20 cases",
                            W.world_matrix(df, seq, frozen[0], "steps", worlds=first),
                            W.world_matrix(df, seq, fast, "steps", worlds=first), "ratio", "above", 1.0, "ratio")
        except W.NotRun:
            continue
        lines.append(frozen_line(seq, float(learners.to_numpy().mean()), float(still.to_numpy().mean()), frozen[0],
                                 ratio, early))
    return lines


def _c9(data: dict) -> list[str]:
    df = data.get("set1")
    if df is None or len(df) == 0:
        return []
    try:
        seq = W.sequence_of(df, 0.5)
        pts = W.sins_points(df)
        mine = W.world_matrix(df, seq, pts[0], "solved")
        s50 = W.world_matrix(df, seq, "static50", "solved")
    except (W.NotRun, IndexError):
        return []
    level = mine.mean(axis=1)
    after = []
    s4 = data.get("set4")
    if s4 is not None and len(s4):
        try:
            switch = W.switch_index(s4)
            seq4 = sorted(s4["sequence"].unique())[0]
            for p in W.sins_points(s4):
                per = W.world_matrix(s4, seq4, p, "solved", worlds=lambda w: w >= switch).mean(axis=1)
                common = per.index.intersection(level.index)
                if len(common) == 0:
                    continue
                diff = replication_compare(f"evidence, {p} solved after the switch - set 1's sins at 50%",
                                           (per[common] - level[common]).to_numpy(), "difference", "above",
                                           -SOLVED_MARGIN_PP, "pp")
                after.append((p, float(per.mean()), diff))
        except W.NotRun:
            after = []
    return switch_lines(float(mine.to_numpy().mean()), float(s50.to_numpy().mean()), after)


def _c12(claim) -> list[str]:
    comps = claim.comparisons
    if not comps:
        return []
    names = [n for n, _ in C12_ESTIMATORS]
    per = c12_estimator_verdicts([c.verdict for c in comps])
    out = [f"{n}: {v}" for n, v in zip(names, per)]
    return ["Per estimator (it counts when every comparison holds): " + "; ".join(out) + "."]


SPECIFIC = {"C6": lambda claim, data: _c6(data), "C9": lambda claim, data: _c9(data),
            "C10": lambda claim, data: c10_lines(claim), "C12": lambda claim, data: _c12(claim)}


def why(claims: list, controls: list, data: dict) -> list[tuple[str, str, list[str]]]:
    """(claim id, verdict, lines of evidence) for every claim that does not hold or is inconclusive."""
    out = []
    for claim in claims:
        if claim.verdict not in (FAILS, INCONCLUSIVE):
            continue
        lines = []
        mine = [k for k in controls if k.claim == claim.id]
        if mine:
            lines.append(controls_line(sum(1 for k in mine if k.passed == "yes"),
                                       sum(1 for k in mine if k.passed == "no"), len(mine)))
        bad = [c for c in claim.comparisons if c.verdict != HOLDS]
        if bad and claim.id != "C12":  # C12's per-estimator line below says it shorter
            lines.append("Not holding: " + "; ".join(f"{describe(c)} ({c.criterion}: {c.verdict})" for c in bad)
                         + ".")
        fn = SPECIFIC.get(claim.id)
        if fn:
            lines += fn(claim, data)
        out.append((claim.id, claim.verdict, lines))
    return out
