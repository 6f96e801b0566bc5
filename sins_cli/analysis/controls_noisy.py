"""Shifted controls of the two-system comparisons: the real rows, with their noise, moved by a known amount.

A noise-free control (a system against itself) tests a comparison only at a difference of exactly
0. Here each two-system comparison of a claim is moved to a known distance from its margin, sized
by its own noise (decision D63): the standard error over replications of the real paired
statistic (a difference: the per-replication differences; a ratio of means: the delta method,
the values (a_i - R b_i) / mean(b)). The other system's rows get a constant added (a difference)
or a factor (a ratio) so that the comparison's estimate lies ``k`` standard errors beyond the
margin on the claim's side: k = 3 must hold, k = 0 (at the margin) must not hold, k = -3 must say
"does not hold". Every comparison of a claim is shifted at once (their rows are disjoint), so the
claim's own test and combining rule decide; each comparison's verdict at 3 and 0 SE is a row too.

Then (D64), for k = 4, 3 and 0, each comparison's **detection rate**: its replications are redrawn
with replacement (``DRAWS`` draws, seeded by its label) and re-tested with the deciding interval
(the percentile bootstrap with the comparison's own resampling indices, or Student's t); the rate
is the share of draws whose test says holds. Pooled over every comparison's draws, 4 SE must be
detected in at least 90% and a zero shift in at most 7.5% (D56's bound); 3 SE's pooled rate and
every comparison's rates are reported (one comparison's rate over 200 draws fails such bounds by
chance, and no calibrated test detects 3 SE in 90% with 10 replications: D64).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from sins_cli.analysis import claims as C
from sins_cli.analysis import worlds as W
from sins_cli.analysis.claims_set1 import TIMING_ROLE, c10_rows, fastest_repeat
from sins_cli.analysis.bootstrap import CONFIDENCE, FEW_REPLICATIONS, resample, statistic
from sins_cli.analysis.controls import FAILS, HOLDS, NOT_HOLDS, NOT_RUN, Control
from sins_cli.analysis.verdicts import all_of, any_of, margin_of, verdict

DRAWS = 200
# k standard errors beyond the margin, on the claim's side -> the expected verdict
LEVELS = ((3.0, HOLDS), (0.0, NOT_HOLDS), (-3.0, FAILS))


def levels(n: int, comparisons: int) -> tuple:
    """LEVELS, the failing one moved beyond the Holm-adjusted t quantile of the claim's comparisons (D118: a
    claim of K comparisons fails only when one's failing p-value is below 0.025 / K at the least), plus 1 SE."""
    from scipy.special import stdtrit

    from sins_cli.analysis.familywise import LEVEL

    if n < 2:
        return LEVELS
    k = float(stdtrit(n - 1, 1.0 - LEVEL / max(comparisons, 1))) + 1.0
    return tuple((-max(3.0, round(k, 1)) if x < 0 else x, e) for x, e in LEVELS)
RATED = (4.0, 3.0, 0.0)  # the levels whose detection rates are measured, per comparison (reported)
POOLED = "pooled"        # the claim id of the rates pooled over every comparison's draws
GATED = (4.0, 0.0)       # the pooled rates that must meet their bounds (D64); 3 SE's is reported


@dataclass(frozen=True)
class Spec:
    """One two-system comparison of a claim: its label, and the rows it reads (a - b on one column)."""

    label: str
    role: str
    a: tuple
    b: tuple
    sequences: tuple
    column: str
    fastest: bool = False  # the timing run's rows: a world's time is its fastest repeat (C10)


# --- the comparisons of each claim ------------------------------------------------------------------

def _set1(fn):
    def specs(data):
        df, sins = W.set1(data)
        seqs = {c: W.sequence_of(df, c) for c in (0.15, 0.5)}
        return fn(df, sins, seqs.__getitem__)
    return specs


def _vs(seq, name, column, a, b, stat="-"):
    return Spec(f"{seq} {name}, {a} {stat} {b}", "set1", (a,), (b,), (seq,), column)


def _c1(df, s, q):
    return [Spec(f"{q(0.15)} solved, sins - static15", "set1", (s,), ("static15",), (q(0.15),), "solved"),
            Spec(f"{q(0.15)} steps, sins / static15", "set1", (s,), ("static15",), (q(0.15),), "steps")]


def _c2(df, s, q):
    return [Spec(f"{q(0.5)} solved, sins - static50", "set1", (s,), ("static50",), (q(0.5),), "solved"),
            Spec(f"{q(0.5)} virtual collisions, sins - static50", "set1", (s,), ("static50",), (q(0.5),),
                 "virtual_collisions")]


def _c3(df, s, q):
    return [Spec(f"{q(c)} virtual collisions, sins - {b}", "set1", (s,), (b,), (q(c),), "virtual_collisions")
            for c in (0.15, 0.5) for b in W.BASELINES]


def _c4(df, s, q):
    seqs = (q(0.15), q(0.5))
    both = "+".join(seqs)
    return [Spec(f"{both} solved, random - staticH", "set1", ("random",), ("staticH",), seqs, "solved"),
            Spec(f"{both} distance, random - sins", "set1", ("random",), (s,), seqs, "distance")]


def _c5(df, s, q):
    return [x for c in (0.15, 0.5) for x in (
        Spec(f"{q(c)} solved, sins - staticH", "set1", (s,), ("staticH",), (q(c),), "solved"),
        Spec(f"{q(c)} steps, sins / staticH", "set1", (s,), ("staticH",), (q(c),), "steps"))]


def _c10(data):
    role, df, sins, column = c10_rows(data)
    timing = role == TIMING_ROLE
    what = "CPU time (timing run)" if timing else "wall time (set 1; no timing run)"
    seqs = {c: W.sequence_of(fastest_repeat(df, column) if timing else df, c) for c in (0.15, 0.5)}
    return [Spec(f"{seqs[c]} {what}, sins / {b}", role, (sins,), (b,), (seqs[c],), column, timing)
            for c in (0.15, 0.5) for b in W.STATICS]


def _c11(df, s, q):
    return [x for c in (0.15, 0.5) for x in (
        Spec(f"{q(c)} solved, sins - random", "set1", (s,), ("random",), (q(c),), "solved"),
        Spec(f"{q(c)} steps, sins / random", "set1", (s,), ("random",), (q(c),), "steps"),
        Spec(f"{q(c)} virtual collisions, sins - random", "set1", (s,), ("random",), (q(c),), "virtual_collisions"))]


def _c7(data):
    df = W.need(data, "set2")
    grid = W.sins_grid(df)
    sizes = sorted({g[1] for g in grid.values()})
    group = {ms: tuple(p for p, g in grid.items() if g[1] == ms) for ms in sizes}
    out = []
    for clutter, target in ((0.15, 5), (0.5, 15)):
        seq = W.sequence_of(df, clutter)
        if target not in group:
            raise W.NotRun(f"set2 lacks max_size {target}")
        out += [Spec(f"{seq} steps, ms{target} - ms{ms}", "set2", group[target], group[ms], (seq,), "steps")
                for ms in sizes if ms != target]
    return out


SPECS = (("C1", _set1(_c1)), ("C2", _set1(_c2)), ("C3", _set1(_c3)), ("C4", _set1(_c4)), ("C5", _set1(_c5)),
         ("C7", _c7), ("C10", _c10), ("C11", _set1(_c11)))


# --- sizes and shifts ---------------------------------------------------------------------------------

def per_replication(df: pd.DataFrame, spec: Spec) -> tuple[np.ndarray, np.ndarray]:
    """The per-replication means of the two systems on the comparison's worlds."""
    if spec.fastest:
        df = fastest_repeat(df, spec.column)
    a, b = W.aligned(W.world_matrix(df, list(spec.sequences), list(spec.a), spec.column),
                     W.world_matrix(df, list(spec.sequences), list(spec.b), spec.column))
    return a.mean(axis=1), b.mean(axis=1)


def standard_error(ma: np.ndarray, mb: np.ndarray, stat: str) -> float:
    """The SE over replications of the paired statistic (a ratio of means: the delta method)."""
    n = len(ma)
    if n < 2:
        return float("nan")
    if stat == "ratio":
        r = ma.mean() / mb.mean()
        return float(np.std((ma - r * mb) / mb.mean(), ddof=1) / np.sqrt(n))
    return float(np.std(ma - mb, ddof=1) / np.sqrt(n))


def shift_for(ma, mb, stat: str, margin: float, side: str, k: float, se: float) -> float:
    """The change of system b that puts the estimate k SE beyond the margin on the claim's side:
    a constant added to b (a difference) or the factor b is multiplied by (a ratio; its SE scales with it)."""
    sign = 1.0 if side == "above" else -1.0
    if stat == "ratio":
        r = ma.mean() / mb.mean()
        if 1.0 - sign * k * se / r <= 0:
            raise W.NotRun(f"a ratio's standard error is over 1/{abs(k):g} of it: it cannot be shifted by {k:+g} SE")
        target = margin / (1.0 - sign * k * se / r)
        return float(r / target)
    return float(ma.mean() - mb.mean() - (margin + sign * k * se))


def shifted(df: pd.DataFrame, moves: list) -> pd.DataFrame:
    """df with each (spec, statistic, amount)'s b rows changed by amount (added; for a ratio, multiplied;
    solved in points), in one copy."""
    cols = {}
    for spec, stat, amount in moves:
        sel = np.zeros(len(df), dtype=bool)
        sel[W.point_rows(df, spec.b)] = True
        sel &= W.sequence_rows(df, spec.sequences)
        col = cols.setdefault(spec.column, df[spec.column].to_numpy(float).copy())
        if stat == "ratio":
            col[sel] *= amount
        else:
            col[sel] += amount / (100.0 if spec.column == "solved" else 1.0)
    return df.assign(**cols)


# --- detection rates ------------------------------------------------------------------------------------

def detection_rates(label: str, ma, mb, stat: str, margin: float, side: str, amounts: dict,
                    method: str = "percentile") -> dict:
    """level -> (rate, verdict): the share of DRAWS redrawn replication sets whose interval passes the
    test with b changed by the level's amount, and the verdict on the replications as they are. The draws
    are seeded by the label; the percentile bootstrap of each draw uses the comparison's own resampling
    indices (as counts: one matrix product for all draws); ``t`` is Student's t of each draw's paired
    values (a ratio: the delta method); BCa is measured as the percentile bootstrap."""
    n = len(ma)
    draws = np.vstack([np.arange(n), resample(n, label + " / redrawn replications", DRAWS)])  # row 0: as is
    a, b = ma[draws], mb[draws]
    bounds = {}
    if method == "t":
        from scipy.special import stdtrit  # scipy.stats.t.ppf's own function (x 1 + 0), without importing scipy.stats

        crit = float(stdtrit(n - 1, CONFIDENCE + (1.0 - CONFIDENCE) / 2.0) * 1.0 + 0.0) if n > 1 else float("nan")
        for k, amount in amounts.items():
            bb = b * amount if stat == "ratio" else b + amount
            if stat == "ratio":
                est = a.mean(axis=1) / bb.mean(axis=1)
                vals = (a - est[:, None] * bb) / bb.mean(axis=1)[:, None]
            else:
                est, vals = (a - bb).mean(axis=1), a - bb
            half = crit * vals.std(axis=1, ddof=1) / np.sqrt(n)
            bounds[k] = (est - half, est + half)
    else:
        inner = resample(n, label)  # resamples x n: the comparison's own indices, as counts per replication
        counts = np.zeros((len(inner), n))
        np.add.at(counts, (np.repeat(np.arange(len(inner)), n), inner.ravel()), 1.0 / n)
        sa, sb = a @ counts.T, b @ counts.T  # (1 + DRAWS) x resamples: each draw's resampled means
        q = round((1.0 - CONFIDENCE) / 2.0, 12)
        for k, amount in amounts.items():
            st = statistic(stat, sa, sb * amount) if stat == "ratio" else statistic(stat, sa, sb + amount)
            bounds[k] = tuple(np.quantile(st, [q, 1.0 - q], axis=1))
    out = {}
    for k, (lo, hi) in bounds.items():
        passes = lo[1:] > margin if side == "above" else hi[1:] < margin
        out[k] = (float(np.mean(passes)), verdict(float(lo[0]), float(hi[0]), margin, side))
    return out


# --- the controls ---------------------------------------------------------------------------------------

def _claim_controls(cid: str, specs: list, data: dict, method: str, claim=None) -> list[Control]:
    claim = claim if claim is not None else C.evaluate_claim(cid, data, method)
    real = {c.label: c for c in claim.comparisons}
    plan = []
    for spec in specs:
        comp = real.get(spec.label)
        if comp is None:
            raise W.NotRun(f"{cid} has no comparison {spec.label!r}")
        margin, side = margin_of(comp.criterion)
        got = getattr(comp, "values", ())  # the per-replication means the comparison was tested on, if it keeps them
        ma, mb = (np.asarray(got[0], float), np.asarray(got[1], float)) if len(got) == 2 and got[1] is not None \
            else per_replication(data[spec.role], spec)
        se = standard_error(ma, mb, comp.statistic)
        if not se > 0:
            raise W.NotRun(f"{spec.label} has no noise over replications to size a shift")
        rates = detection_rates(spec.label, ma, mb, comp.statistic, margin, side,
                                {k: shift_for(ma, mb, comp.statistic, margin, side, k, se) for k in RATED}, method)
        plan.append((spec, comp.statistic, margin, side, ma, mb, se, rates))
    out, by = [], {}
    for k, expected in levels(len(plan[0][4]), len(claim.comparisons)):
        moved = dict(data)
        for role in {p[0].role for p in plan}:
            moved[role] = shifted(data[role], [(p[0], p[1], shift_for(*p[4:6], p[1], p[2], p[3], k, p[6]))
                                               for p in plan if p[0].role == role])
        claim = C.evaluate_claim(cid, moved, method)
        by[k] = {c.label: c.verdict for c in claim.comparisons}
        out.append(Control(cid, f"every comparison shifted to {k:+g} SE from its margin (the other system's "
                           "real rows moved)", expected, claim.verdict, k))
    few = len(plan[0][4]) < FEW_REPLICATIONS  # too few replications to redraw: rates not measured
    for k in RATED:
        for spec, *_, rates in plan:
            rate, got = rates[k]  # the verdict: the claim's test at the levels it was run at, else the rates' own
            text = f"{spec.label} shifted to {k:+g} SE from its margin" + ("" if k in by else " (verdict of the rates)")
            out.append(Control(cid, text, HOLDS if k > 0 else NOT_HOLDS, by[k].get(spec.label, NOT_RUN) if k in by
                               else got, k, float("nan") if few else rate, False))
    return out


def pooled(controls: list[Control]) -> list[Control]:
    """Each rated level's rate pooled over every comparison's draws (D64, as D56 pools its nulls): 4 SE
    detected in at least 90%, a zero shift in at most 7.5% (3 SE's is reported). The verdict: every
    comparison holds (a shift beyond the margin), or any does (a zero shift)."""
    out = []
    for k in RATED:
        mine = [c for c in controls if c.shift_se == k and c.detection_rate == c.detection_rate]
        if mine:
            expected, combine = (HOLDS, all_of) if k > 0 else (NOT_HOLDS, any_of)
            out.append(Control(POOLED, f"every comparison shifted to {k:+g} SE from its margin, the rate pooled over "
                               f"{len(mine)} comparisons x {DRAWS} draws", expected,
                               combine([c.verdict for c in mine]), k, float(np.mean([c.detection_rate for c in mine])),
                               k in GATED))
    return out


def shifted_controls(data: dict, claims=None, method: str = "percentile", evaluated=None) -> list[Control]:
    """The shifted controls of every claim in SPECS (or of the given ids); a claim whose rows are
    missing, or whose comparisons have no noise to size a shift, gets one control 'not run'.
    ``evaluated``: claim id -> the claim already tested on ``data`` (not tested again)."""
    out = []
    for cid, fn in SPECS:
        if claims is not None and cid not in claims:
            continue
        try:
            out += _claim_controls(cid, fn(data), data, method, (evaluated or {}).get(cid))
        except W.NotRun as exc:
            out.append(Control(cid, f"shifted by standard errors ({exc})", HOLDS, NOT_RUN))
    return out + pooled(out)
