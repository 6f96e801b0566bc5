"""Which interval decides the claims (D119): the false-difference rates of every method, and the rule.

``decide(claims, data, setting)`` takes the claims evaluated once (every comparison carries all three
methods' intervals and its per-replication values), measures each method's false-difference rate on
the skew-keeping nulls of every comparison over replications (``intervals.skew_null_rates``, D119), on
D56's swap nulls of the two-system comparisons (``intervals.null_rates``, reported) and on SINS against
its twin (``sins_twin`` in experiment ``set1_twin``: SINS again on set 1's worlds with its own random
stream, reported), and applies D119's rule (``intervals.choose_skew``) unless ``setting`` names a method.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from sins_cli.analysis.claims_set1 import C12_ESTIMATORS
from sins_cli.analysis.comparisons import compare
from sins_cli.analysis.intervals import (AUTO, LABELS, METHODS, RATE_BOUND, choose_skew, excludes, null_rates,
                                         skew_null_rates)
from sins_cli.analysis.worlds import SINS_POINT, NotRun, sequence_of, world_matrix

TWIN_ROLE = "set1_twin"
TWIN_NAME = "sins_twin"
# how each estimator is compared with the twin: a difference or a ratio of means, as the claims do
TWIN_STATISTIC = {"solved": "difference", "virtual_collisions": "difference"}
SETTINGS = (AUTO,) + METHODS
# the twin runs in a stage of its own, at another moment than set 1, so its wall times differ from set 1's
# by the machine's load, not by chance alone: time is left out of the twin's comparisons
TWIN_LEFT_OUT = ("time_ms",)


@dataclass
class Decision:
    """The deciding method, why, and the rates it was chosen by."""

    method: str
    why: str
    rates: dict = field(default_factory=dict)  # the simulated nulls: comparisons, nulls, method -> rate
    twin: pd.DataFrame | None = None           # one row per twin comparison, every method's interval
    setting: str = AUTO
    skew: dict = field(default_factory=dict)   # D119's skew-keeping nulls: per (label -> method -> rate), pooled

    def null_columns(self, label: str) -> dict:
        """claim_comparisons.csv's columns of one comparison: its skew-keeping null rate per method and
        whether the deciding method's exceeds the bound (NaN / False when it was not measured)."""
        got = (self.skew.get("per") or {}).get(label)
        out = {f"null_rate_{m}": (got[m] if got else float("nan")) for m in METHODS}
        out["null_rate_exceeds_bound"] = bool(got is not None and got[self.method] > RATE_BOUND)
        return out

    def worst(self, method: str | None = None) -> tuple[str, float]:
        """(label, rate) of the comparison with the highest skew-keeping null rate of ``method`` (the deciding one)."""
        per = self.skew.get("per") or {}
        m = method or self.method
        if not per:
            return "", float("nan")
        label = max(per, key=lambda k: (per[k][m], k))
        return label, per[label][m]

    def exceeding(self, method: str | None = None) -> int:
        m = method or self.method
        return sum(1 for r in (self.skew.get("per") or {}).values() if r[m] > RATE_BOUND)

    def rows(self) -> pd.DataFrame:
        """interval_rates.csv: per method, its rate on the nulls and on the twin, and whether it decides."""
        out = []
        for m in METHODS:
            twin = self.twin_rate(m)
            out.append({"method": m, "label": LABELS[m], "null_comparisons": self.rates.get("comparisons", 0),
                        "nulls": self.rates.get("nulls", 0), "null_rate": self.rates.get(m, float("nan")),
                        "bound": RATE_BOUND, "twin_comparisons": 0 if self.twin is None else len(self.twin),
                        "twin_differences": (int(self.twin[f"{m}_difference"].sum())
                                             if self.twin is not None and len(self.twin) else 0),
                        "twin_rate": twin, "decides": m == self.method,
                        "skew_comparisons": self.skew.get("comparisons", 0), "skew_nulls": self.skew.get("nulls", 0),
                        "skew_null_rate": (self.skew.get("pooled") or {}).get(m, float("nan")),
                        "skew_worst_rate": self.worst(m)[1], "skew_worst_comparison": self.worst(m)[0],
                        "skew_over_bound": self.exceeding(m)})
        return pd.DataFrame(out)

    def twin_rate(self, method: str) -> float:
        if self.twin is None or not len(self.twin):
            return float("nan")
        return float(self.twin[f"{method}_difference"].mean())


def two_system_pairs(claims: list) -> list:
    """(label, statistic, a, b) of every comparison of two systems over replications, once per label."""
    seen, out = set(), []
    for c in claims:
        for comp in c.comparisons:
            if not comp.values or comp.values[1] is None or comp.statistic not in ("difference", "ratio"):
                continue
            if comp.label in seen:
                continue
            seen.add(comp.label)
            out.append((comp.label, comp.statistic, comp.values[0], comp.values[1]))
    return out


def replication_pairs(claims: list) -> list:
    """(label, statistic, a, b or None) of every comparison over replications, once per label: the
    two-system comparisons and the one-system means (D119's skew-keeping nulls are measured on all)."""
    seen, out = set(), []
    for c in claims:
        for comp in c.comparisons:
            if not comp.values or comp.label in seen:
                continue
            seen.add(comp.label)
            b = comp.values[1]
            out.append((comp.label, "mean" if b is None else comp.statistic, comp.values[0], b))
    return out


def _twin_point(df: pd.DataFrame) -> str | None:
    for p in sorted(df["point"].unique()):
        m = SINS_POINT.match(str(p))
        if m and m.group("name") == TWIN_NAME:
            return str(p)
    return None


def twin_table(data: dict) -> pd.DataFrame | None:
    """SINS (set 1) against its twin, per clutter and estimator, with every method's interval and whether
    it shows a difference (a false one: the two differ by chance alone). None without the twin's results."""
    from sins_cli.analysis.worlds import set1

    twin_df = data.get(TWIN_ROLE)
    if twin_df is None or not len(twin_df):
        return None
    try:
        df, sins = set1(data)
    except NotRun:
        return None
    twin = _twin_point(twin_df)
    if twin is None:
        return None
    rows = []
    for clutter in (0.15, 0.5):
        try:
            seq = sequence_of(df, clutter)
        except NotRun:
            continue
        for name, column in C12_ESTIMATORS:
            if column in TWIN_LEFT_OUT:
                continue
            stat = TWIN_STATISTIC.get(column, "ratio")
            a = world_matrix(df, seq, sins, column)
            b = world_matrix(twin_df, seq, twin, column)
            comp = compare(f"{seq} {name}, sins / twin" if stat == "ratio" else f"{seq} {name}, sins - twin",
                           a, b, stat, "above", 0.0, "n")
            row = {"sequence": seq, "estimator": name, "statistic": stat, "estimate": comp.estimate}
            for m in METHODS:
                lo, hi = comp.interval(m)
                row[f"{m}_lo"], row[f"{m}_hi"] = lo, hi
                row[f"{m}_difference"] = bool(excludes(lo, hi, stat)) if np.isfinite([lo, hi]).all() else False
            rows.append(row)
    return pd.DataFrame(rows) if rows else None


def decide(claims: list, data: dict, setting: str = AUTO, nulls: int | None = None) -> Decision:
    """D119: measure every method's rate on the claims' skew-keeping nulls (and, reported, D56's swap nulls
    and the twin), then pick."""
    if setting not in SETTINGS:
        raise ValueError(f"claims.interval: one of {', '.join(SETTINGS)}, got {setting!r}")
    kw = {} if nulls is None else {"nulls": nulls}
    rates = null_rates(two_system_pairs(claims), **kw)
    skew = skew_null_rates(replication_pairs(claims), **kw)
    twin = twin_table(data)
    if setting == AUTO:
        method, why = choose_skew(skew)
    else:
        method, why = setting, f"claims.interval={setting} names it (the rule of D119 is not applied)"
    return Decision(method, why, rates, twin, setting, skew)
