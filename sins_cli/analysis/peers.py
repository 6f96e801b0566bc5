"""SINS against its peers: per world set, the estimators of every system per replication, and the
paired comparison of SINS with each other system, with the controls that test the comparison.

A *world set* is one sequence of one experiment (``peers_set1`` c15, ...). Within a replication
every system sees the same worlds, so SINS - peer is paired by replication and bootstrapped
over replications (``sins_cli.analysis.bootstrap.paired_bootstrap``, the claims' bootstrap); the
verdict is ``direction_verdict``: **better** when the 95% CI of the difference lies wholly on
SINS's favourable side, **worse** when wholly on the other, else no clear difference.

The BARN score needs a reference path: a suite's ``optimal_time`` when the rows carry it, else
the true shortest path (``shortest_distance``) at full speed (``with_reference``).

Controls (``controls``), known answers the test must give before it decides anything:

- the *direction controls* (``HAND_CONTROLS``, D60), written by hand per estimator and blind to
  ``DIRECTION``: SINS's real per-replication values in the world set against a copy of them moved
  by a known amount in a known direction (one more virtual collision per world, 5 points fewer
  worlds solved, 1.2 x the steps, ..., and their mirrors). Each states literally the verdict its
  copy must get against SINS (``worse`` for a copy made worse), and the copy is judged by the
  comparison under test (``compare_values``, which reads ``DIRECTION``), so a wrong direction of
  any estimator fails its controls. A control is made only where its copy differs from SINS in
  every replication (a clipped shift that leaves a replication unchanged is no known answer);
- ``self (passes by construction)``, not evidence: every system against itself, a difference of
  exactly 0, which no direction can turn into a difference; kept as a check of the plumbing and
  counted apart from the controls that could fail (``can_fail`` False);
- ``twin`` (a calibration at the real number of replications): SINS against ``sins_twin``,
  SINS again on the same worlds with its own random stream, a system that differs from SINS in
  nothing but chance; the share of its comparisons that report a difference is the test's
  false-difference rate (nominally 5%). The twin is a control, never shown as a system.

Every comparison carries three 95% intervals over replications: the claims' percentile bootstrap
(``lo``, ``hi``; method ``bootstrap``), the BCa bootstrap of the same resamples (``bca_lo``, ``bca_hi``) and
Student's t of the paired differences (``t_lo``, ``t_hi``). Which decides is D119's rule, the claims' (D121):
the skew-keeping null of every comparison over replications (``null_pairs``; ``choose``), Student's t unless
the same condition picks BCa or the percentile bootstrap. The twin is a calibration and decides nothing.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from sins_cli.analysis.bootstrap import paired_bootstrap
from sins_cli.analysis.estimators import (BARN, DEFAULT_SETTINGS, ESTIMATORS, EstimatorSettings, has_reference,
                                          per_replication, t_quantile)
from sins_cli.analysis.intervals import choose_skew, intervals, skew_null_rates
from sins_cli.analysis.verdicts import BETTER, NA, UNCLEAR, WORSE, direction_verdict
from sins_cli.analysis.worlds import SINS_POINT

# the systems of a peers report, in the order shown (others follow by name)
ORDER = ("sins", "lm", "lm_staticH", "bandit", "bandit_nocontext", "static15", "static50", "staticH", "random")
PEERS = ("lm", "lm_staticH", "bandit", "bandit_nocontext")
# +1: higher is better
DIRECTION = {"percent_solved": 1, "avg_steps": -1, "avg_distance": -1, "avg_actual_optimal": -1,
             "avg_virtual_collisions": -1, "avg_time_ms": -1, BARN: 1}
TWINS = {"sins": "sins_twin", "sins_plus": "sins_plus_twin"}  # a system -> its twin: the same system on its own
# random stream (a control)
METHODS = ("bootstrap", "bca", "t")  # the percentile bootstrap, BCa, Student's t (D121)
COLUMNS = {"bootstrap": ("lo", "hi"), "bca": ("bca_lo", "bca_hi"), "t": ("t_lo", "t_hi")}  # each one's interval
NAMES = {"bootstrap": "the percentile bootstrap", "bca": "the BCa bootstrap", "t": "Student's t"}
# D119's method names (``intervals.METHODS``) -> the peers'
FROM_D119 = {"percentile": "bootstrap", "bca": "bca", "t": "t"}


def system_of(point: str) -> str:
    """A SINS point (sins-mc20-ms15-ci4) -> its system name (sins); other points are their system."""
    m = SINS_POINT.match(str(point))
    return m.group("name") if m else str(point)


def ordered(systems) -> list[str]:
    """The systems shown (twins left out), in ``ORDER``."""
    systems = [s for s in dict.fromkeys(systems) if s not in TWINS.values()]
    return [s for s in ORDER if s in systems] + sorted(s for s in systems if s not in ORDER)


def with_reference(df: pd.DataFrame, max_step: float) -> pd.DataFrame:
    """The rows with BARN's optimal time: the suite's own, else the true shortest path at full speed."""
    if has_reference(df) or "shortest_distance" not in df.columns:
        return df
    out = df.copy()
    out["optimal_time"] = out["shortest_distance"].to_numpy(dtype=float) / float(max_step)
    return out


def estimators_in(df: pd.DataFrame) -> list[str]:
    """The six estimators, and the BARN score when the rows carry a reference."""
    return list(ESTIMATORS) + ([BARN] if has_reference(df) else [])


def replication_table(df: pd.DataFrame, *, settings: EstimatorSettings = DEFAULT_SETTINGS) -> pd.DataFrame:
    """One row per (sequence, system, replication) with every estimator."""
    reps = per_replication(df, keys=("sequence", "point"), settings=settings)
    reps.insert(1, "system", reps["point"].map(system_of))
    return reps


def _by_system(reps: pd.DataFrame, sequence: str) -> dict:
    """system -> its rows of ``sequence``, indexed by replication in order (what ``_values`` reads)."""
    mine = reps[reps["sequence"] == sequence]
    return {s: g.set_index("replication").sort_index() for s, g in mine.groupby("system", sort=False)}


def _values(groups: dict, system: str, estimator: str) -> pd.Series:
    """One system's per-replication values of one estimator (``_by_system``'s groups); empty when it did not run."""
    g = groups.get(system)
    return pd.Series(dtype=float) if g is None else g[estimator]


def t_interval(d: np.ndarray) -> tuple[float, float]:
    """The 95% Student-t interval of the mean of paired differences (NaN with fewer than 2)."""
    if len(d) < 2:
        return float("nan"), float("nan")
    half = t_quantile(len(d) - 1) * float(np.std(d, ddof=1)) / np.sqrt(len(d))
    return float(d.mean() - half), float(d.mean() + half)


def interval_of(row, method: str) -> tuple[float, float]:
    """(lo, hi) of ``method``'s interval in a comparison's row (a dict, a Series or a namedtuple)."""
    lo, hi = COLUMNS[method]
    get = row.get if hasattr(row, "get") else lambda k: getattr(row, k)
    return get(lo), get(hi)


def compare_values(a: pd.Series, b: pd.Series, estimator: str, key: str, method: str = "bootstrap") -> dict:
    """SINS - peer on the replications both have: the estimate, the claims' bootstrap CI, the BCa CI of the same
    resamples and the Student-t CI of the paired differences, and the verdict (better/worse/...) of ``method``'s
    CI."""
    if method not in METHODS:
        raise ValueError(f"method: one of {', '.join(METHODS)}, got {method!r}")
    common = a.index.intersection(b.index)
    x, y = a.loc[common].to_numpy(float), b.loc[common].to_numpy(float)
    if len(common) == 0 or np.isnan(x).any() or np.isnan(y).any():
        nan = float("nan")
        return {"estimate": nan, "lo": nan, "hi": nan, "bca_lo": nan, "bca_hi": nan, "t_lo": nan, "t_hi": nan,
                "replications": len(common), "method": method, "verdict": NA}
    est, lo, hi, _ = paired_bootstrap(x, y, "difference", key)
    bca_lo, bca_hi = intervals(x, y, "difference", key)["bca"] if len(common) >= 2 else (float("nan"),) * 2
    t_lo, t_hi = t_interval(x - y)
    out = {"estimate": est, "lo": lo, "hi": hi, "bca_lo": bca_lo, "bca_hi": bca_hi, "t_lo": t_lo, "t_hi": t_hi,
           "replications": len(common), "method": method}
    return {**out, "verdict": direction_verdict(*interval_of(out, method), DIRECTION[estimator])}


def pair_order(base: str, peer: str) -> tuple[str, str]:
    """The pair's own orientation, whichever of the two is the base: a system compared as a base (``TWINS``'s
    keys, in that order) before any other, otherwise (base, peer). The bootstrap's key names this orientation,
    so that "a against b" and "b against a" draw the same resamples and mirror each other (D96)."""
    rank = {s: i for i, s in enumerate(TWINS)}
    ra, rb = rank.get(base, len(rank)), rank.get(peer, len(rank))
    return (peer, base) if rb < ra else (base, peer)


def mirrored(c: dict, estimator: str) -> dict:
    """A ``compare_values`` result of b - a as the one of a - b: the estimate and both intervals negated (exact in
    floating point), the verdict taken from the negated interval."""
    out = dict(c, estimate=-c["estimate"], lo=-c["hi"], hi=-c["lo"], bca_lo=-c["bca_hi"], bca_hi=-c["bca_lo"],
               t_lo=-c["t_hi"], t_hi=-c["t_lo"])
    if c["verdict"] != NA:
        out["verdict"] = direction_verdict(*interval_of(out, c["method"]), DIRECTION[estimator])
    return out


def _key(world_set: str, estimator: str, first: str, second: str) -> str:
    return f"peers {world_set} {estimator} {first} - {second}"


def compare_pair(groups: dict, world_set: str, estimator: str, base: str, peer: str, method: str) -> dict:
    """``base`` - ``peer`` on one estimator, computed in the pair's own orientation (``pair_order``)."""
    first, second = pair_order(base, peer)
    c = compare_values(_values(groups, first, estimator), _values(groups, second, estimator), estimator,
                       _key(world_set, estimator, first, second), method)
    return c if first == base else mirrored(c, estimator)


def null_pairs(reps: pd.DataFrame, world_set: str, sequence: str, estimators, base: str = "sins",
               peers=None) -> list:
    """(key, "difference", a, b) of every comparison of ``base`` with another system (or with ``peers``) on this
    world set, in the pair's own orientation, on the replications both have: what D119's skew-keeping nulls are
    drawn from (``choose``)."""
    systems = ordered(reps.loc[reps["sequence"] == sequence, "system"])
    if base not in systems:
        return []
    groups = _by_system(reps, sequence)
    out = []
    for peer in [s for s in systems if s != base and (peers is None or s in peers)]:
        first, second = pair_order(base, peer)
        for e in estimators:
            a, b = _values(groups, first, e), _values(groups, second, e)
            common = a.index.intersection(b.index)
            out.append((_key(world_set, e, first, second), "difference", a.loc[common].to_numpy(float),
                        b.loc[common].to_numpy(float)))
    return out


def choose(pairs: list, nulls: int | None = None) -> tuple[str, str, dict]:
    """D121: D119's rule on the skew-keeping nulls of ``pairs`` (``null_pairs``): (the deciding method, why in
    words, the rates: per comparison and pooled, ``intervals.skew_null_rates``)."""
    skew = skew_null_rates(pairs, **({} if nulls is None else {"nulls": nulls}))
    method, why = choose_skew(skew)
    return FROM_D119[method], why, skew


def comparisons(reps: pd.DataFrame, world_set: str, sequence: str, estimators, base: str = "sins",
                method: str = "bootstrap") -> pd.DataFrame:
    """SINS (or ``base``) against every other system of the world set, per estimator."""
    systems = ordered(reps.loc[reps["sequence"] == sequence, "system"])
    if base not in systems:
        return pd.DataFrame()
    rows = []
    groups = _by_system(reps, sequence)
    for peer in [s for s in systems if s != base]:
        for e in estimators:
            rows.append({"world_set": world_set, "peer": peer, "estimator": e,
                         **compare_pair(groups, world_set, e, base, peer, method)})
    return pd.DataFrame(rows)


# The direction controls, written by hand and blind to DIRECTION (D60): (estimator, control, the copy of SINS's
# per-replication values, the verdict that copy must get against SINS). The copy is judged by compare_values.
HAND_CONTROLS = (
    ("avg_virtual_collisions", "one more virtual collision per world", lambda a: a + 1.0, "worse"),
    ("avg_virtual_collisions", "one fewer virtual collision per world (clipped at 0)",
     lambda a: np.maximum(a - 1.0, 0.0), "better"),
    ("percent_solved", "5 points fewer worlds solved (clipped at 0)", lambda a: np.maximum(a - 5.0, 0.0), "worse"),
    ("percent_solved", "5 points more worlds solved (clipped at 100)", lambda a: np.minimum(a + 5.0, 100.0),
     "better"),
    ("avg_steps", "1.2 x the steps", lambda a: a * 1.2, "worse"),
    ("avg_steps", "the steps / 1.2", lambda a: a / 1.2, "better"),
    ("avg_distance", "1.2 x the distance", lambda a: a * 1.2, "worse"),
    ("avg_distance", "the distance / 1.2", lambda a: a / 1.2, "better"),
    ("avg_actual_optimal", "1.2 x actual/optimal", lambda a: a * 1.2, "worse"),
    ("avg_actual_optimal", "actual/optimal / 1.2", lambda a: a / 1.2, "better"),
    ("avg_time_ms", "1.2 x the time per world", lambda a: a * 1.2, "worse"),
    ("avg_time_ms", "the time per world / 1.2", lambda a: a / 1.2, "better"),
    ("barn_score", "a BARN score 0.05 lower (clipped at 0)", lambda a: np.maximum(a - 0.05, 0.0), "worse"),
)
SELF = "self (passes by construction)"  # a system against itself: a difference of exactly 0


def controls(reps: pd.DataFrame, world_set: str, sequence: str, estimators, base: str = "sins",
             method: str = "bootstrap") -> pd.DataFrame:
    """The known-answer controls of the comparison on this world set (module docstring)."""
    systems = ordered(reps.loc[reps["sequence"] == sequence, "system"])
    groups = _by_system(reps, sequence)
    rows = []

    def add(control, system, e, a, b, expected, can_fail):
        c = compare_values(a, b, e, f"peers control {control} {world_set} {e} {system}", method)
        rows.append({"world_set": world_set, "control": control, "system": system, "estimator": e,
                     "expected": expected, "method": method, "verdict": c["verdict"], "lo": c["lo"], "hi": c["hi"],
                     "bca_lo": c["bca_lo"], "bca_hi": c["bca_hi"], "t_lo": c["t_lo"], "t_hi": c["t_hi"],
                     "passed": c["verdict"] == expected, "can_fail": can_fail})

    for s in systems:
        for e in estimators:
            v = _values(groups, s, e)
            if len(v) and not v.isna().any():
                add(SELF, s, e, v, v, UNCLEAR, False)
    if base in systems:
        for e in estimators:
            a = _values(groups, base, e)
            if a.isna().any() or len(a) == 0:
                continue
            for estimator, control, copy_of, expected in HAND_CONTROLS:
                if estimator != e:
                    continue
                copy = pd.Series(copy_of(a.to_numpy(float)), index=a.index)
                if (copy.to_numpy() != a.to_numpy(float)).all():  # a real shift in every replication
                    add(control, base, e, copy, a, expected, True)
            twin = TWINS.get(base)
            if twin and twin in groups:
                add("twin", base, e, a, _values(groups, twin, e), UNCLEAR, False)
    return pd.DataFrame(rows)


def control_summary(table: pd.DataFrame) -> dict:
    """Pass/fail counts of the controls that must pass (all, and those that could fail), and the
    calibration's false-difference rate."""
    if table.empty:
        return {"passed": 0, "total": 0, "could_fail": 0, "could_fail_passed": 0, "by_construction": 0,
                "twin_differences": 0, "twin_total": 0, "twin_rate": float("nan"),
                "twin_differences_bca": 0, "twin_rate_bca": float("nan"),
                "twin_differences_t": 0, "twin_rate_t": float("nan")}
    must = table[table["control"] != "twin"]
    real = must[must["can_fail"].astype(bool)]
    cal = table[table["control"] == "twin"]
    diff, diff_bca, diff_t = (sum(direction_verdict(*interval_of(r, m), DIRECTION[r.estimator]) in (BETTER, WORSE)
                                  for r in cal.itertuples()) for m in METHODS)
    n = len(cal)
    return {"passed": int(must["passed"].sum()), "total": int(len(must)), "could_fail": int(len(real)),
            "could_fail_passed": int(real["passed"].sum()), "by_construction": int(len(must) - len(real)),
            "twin_differences": diff, "twin_total": n, "twin_rate": diff / n if n else float("nan"),
            "twin_differences_bca": diff_bca, "twin_rate_bca": diff_bca / n if n else float("nan"),
            "twin_differences_t": diff_t, "twin_rate_t": diff_t / n if n else float("nan")}


def twin_differences(summary: dict, method: str) -> int:
    """The twin's comparisons that show a difference with ``method``'s interval (``control_summary``)."""
    return summary["twin_differences" + {"bootstrap": "", "bca": "_bca", "t": "_t"}[method]]


def verdict_counts(comp: pd.DataFrame) -> pd.DataFrame:
    """Per (world set, peer): how many estimators SINS is better / worse / not clearly different in."""
    rows = []
    for (ws, peer), g in comp.groupby(["world_set", "peer"], sort=False):
        rows.append({"world_set": ws, "peer": peer, "better": int((g["verdict"] == BETTER).sum()),
                     "worse": int((g["verdict"] == WORSE).sum()), "unclear": int((g["verdict"] == UNCLEAR).sum()),
                     "n/a": int((g["verdict"] == NA).sum())})
    return pd.DataFrame(rows)
