"""Which interval decides the claims (D56): the false-difference rates of every method, and the rule.

``decide(claims, data, setting)`` takes the claims evaluated once (every comparison carries all three
methods' intervals and its per-replication values), measures each method's false-difference rate on
the simulated nulls of their two-system comparisons (``intervals.null_rates``) and on SINS against
its twin (``sins_twin`` in experiment ``set1_twin``: SINS again on set 1's worlds with its own random
stream), and applies D56's rule (``intervals.choose``) unless ``setting`` names a method.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from sins_cli.analysis.claims_set1 import C12_ESTIMATORS
from sins_cli.analysis.comparisons import compare
from sins_cli.analysis.intervals import AUTO, LABELS, METHODS, RATE_BOUND, choose, excludes, null_rates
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
                        "twin_rate": twin, "decides": m == self.method})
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


def decide(claims: list, data: dict, setting: str = AUTO) -> Decision:
    """D56: measure every method's rate on the claims' simulated nulls (and the twin), then pick."""
    if setting not in SETTINGS:
        raise ValueError(f"claims.interval: one of {', '.join(SETTINGS)}, got {setting!r}")
    rates = null_rates(two_system_pairs(claims))
    twin = twin_table(data)
    if setting == AUTO:
        method, why = choose(rates)
    else:
        method, why = setting, f"claims.interval={setting} names it (the rule of D56 is not applied)"
    return Decision(method, why, rates, twin, setting)
