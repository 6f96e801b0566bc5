"""The claims against the paper's own numbers (D124): the paper's printed static and random values of
Tables 2-3 (``sins_cli/data/paper_tables.csv``) as fixed constants in place of our static and random rows.

A comparison of set 1 of the form "A - B", "A / B" or "sins - 1.1 x B" (``claims_set1``) whose static or
random side is replaced by the paper's value of that system, clutter and estimator becomes a one-sample
test of our other side's per-replication values against a constant: a difference mean(a) - c with SE
sd(a) / sqrt(n), a ratio mean(a) / c with SE sd(a) / sqrt(n) / c, Student's t at n - 1 degrees of freedom
(both sides the paper's: a constant, exact). The claim is then decided by the family-wise rule (D118) and
its combining rule. A claim with no static or random side (C6-C9, within SINS) says so; time per world is
another machine's in the paper, so C10 and C12's time comparisons are not compared with it.
"""

from __future__ import annotations

import io
import math
import re
from importlib import resources

import numpy as np
import pandas as pd

from sins_cli.analysis import familywise as F
from sins_cli.analysis.intervals import t_quantile
from sins_cli.analysis.verdicts import INCONCLUSIVE, margin_of, verdict

PAPER_SYSTEMS = ("static15", "static50", "staticH", "random")
NO_ROW = "n/a (no static or random row)"
NO_TIME = "n/a (the paper's times are of another machine)"
NO_REPLICATIONS = "n/a (needs 2 or more replications)"
ESTIMATOR = {"solved": "percent_solved", "percent solved": "percent_solved", "steps": "avg_steps",
             "distance": "avg_distance", "actual/optimal distance": "avg_actual_optimal",
             "virtual collisions": "avg_virtual_collisions"}
LABEL = re.compile(r"^(?P<seqs>\S+) (?P<est>.+), (?P<a>\S+) (?P<op>[-/]) (?:(?P<factor>[0-9.]+) x )?(?P<b>\S+)$")


def paper_tables() -> pd.DataFrame:
    """The paper's Tables 2 and 3 (long form: table, clutter, estimator, one column per system)."""
    return pd.read_csv(io.StringIO((resources.files("sins_cli") / "data" / "paper_tables.csv").read_text()))


def _clutters(seqs: str) -> list[float] | None:
    got = [int(x) / 100.0 for x in re.findall(r"c(\d+)", seqs)]
    return got or None


def paper_value(table: pd.DataFrame, system: str, estimator: str, clutters: list) -> float:
    """The paper's value of a system and estimator, averaged over the clutters (C4 pools both)."""
    vals = []
    for c in clutters:
        row = table[(np.isclose(table["clutter"].astype(float), c)) & (table["estimator"] == estimator)]
        if not len(row):
            return float("nan")
        vals.append(float(row[system].iloc[0]))
    return float(np.mean(vals))


def against_paper(comp, table: pd.DataFrame) -> dict | None:
    """vs_paper_estimate, vs_paper_lo, vs_paper_hi, vs_paper_verdict (and the p-values) of one comparison,
    or None when it has no static or random side; ``vs_paper_verdict`` says why when it cannot be tested."""
    m = LABEL.match(comp.label)
    if m is None or (m["a"] not in PAPER_SYSTEMS and m["b"] not in PAPER_SYSTEMS):
        return None
    nan = float("nan")
    out = {"vs_paper_estimate": nan, "vs_paper_lo": nan, "vs_paper_hi": nan, "p_hold": nan, "p_fail": nan}
    est_name = ESTIMATOR.get(m["est"])
    clutters = _clutters(m["seqs"])
    if est_name is None or clutters is None:
        return {**out, "vs_paper_verdict": NO_TIME}
    vals = getattr(comp, "values", ())
    if not vals or len(vals[0]) < 2:
        return {**out, "vs_paper_verdict": NO_REPLICATIONS}
    factor = float(m["factor"]) if m["factor"] else 1.0
    side_a = paper_value(table, m["a"], est_name, clutters) if m["a"] in PAPER_SYSTEMS else np.asarray(vals[0], float)
    side_b = (factor * paper_value(table, m["b"], est_name, clutters) if m["b"] in PAPER_SYSTEMS
              else np.asarray(vals[1], float))
    ours = side_a if isinstance(side_a, np.ndarray) else side_b if isinstance(side_b, np.ndarray) else None
    mean = lambda x: float(x.mean()) if isinstance(x, np.ndarray) else float(x)  # noqa: E731
    ratio = m["op"] == "/"
    a_, b_ = mean(side_a), mean(side_b)
    est = a_ / b_ if ratio else a_ - b_
    if ours is None:
        se, df = 0.0, 1
    else:
        n = len(ours)
        se = float(np.std(ours, ddof=1) / math.sqrt(n))
        if ratio:
            se = se / abs(b_) if isinstance(side_a, np.ndarray) else se * abs(a_) / b_ ** 2  # c / mean(b): the delta
        df = n - 1
    half = t_quantile(df) * se
    margin, side = margin_of(comp.criterion)
    lo, hi = est - half, est + half
    p_hold, p_fail = F.p_values(est, se, df, margin, side)
    return {"vs_paper_estimate": est, "vs_paper_lo": lo, "vs_paper_hi": hi, "p_hold": p_hold, "p_fail": p_fail,
            "vs_paper_verdict": verdict(lo, hi, margin, side)}


def comparison_columns(claims: list, data: dict | None = None) -> dict:
    """(claim id, comparison label) -> {vs_paper_estimate, vs_paper_lo, vs_paper_hi, vs_paper_verdict} for every
    comparison of the claims (an empty string for a comparison with no static or random side)."""
    table = paper_tables()
    out = {}
    for c in claims:
        for comp in c.comparisons:
            got = against_paper(comp, table)
            out[(c.id, comp.label)] = ({k: got[k] for k in ("vs_paper_estimate", "vs_paper_lo", "vs_paper_hi",
                                                            "vs_paper_verdict")} if got else
                                       {"vs_paper_estimate": float("nan"), "vs_paper_lo": float("nan"),
                                        "vs_paper_hi": float("nan"), "vs_paper_verdict": ""})
    return out


def claim_vs_paper(claim, table: pd.DataFrame | None = None) -> str:
    """One claim's verdict against the paper's constants (D124), or why there is none."""
    from sins_cli.analysis.claims import CLAIMS

    if not claim.comparisons:
        return claim.verdict
    table = paper_tables() if table is None else table
    got = [against_paper(comp, table) for comp in claim.comparisons]
    if all(g is None for g in got):
        return NO_ROW
    tested = [g for g in got if g is not None and g["vs_paper_verdict"] not in (NO_TIME, NO_REPLICATIONS)]
    if not tested:
        reasons = {g["vs_paper_verdict"] for g in got if g is not None}
        return NO_TIME if NO_TIME in reasons else NO_REPLICATIONS
    iv, ph, pf = [], [], []
    for comp, g in zip(claim.comparisons, got):
        if g is None:  # a side of our own only (none in set 1's claims): its own verdict and p-values
            iv.append(comp.verdict)
            ph.append(getattr(comp, "p_hold", float("nan")))
            pf.append(getattr(comp, "p_fail", float("nan")))
        elif g["vs_paper_verdict"] in (NO_TIME, NO_REPLICATIONS):
            iv.append(INCONCLUSIVE)  # not tested against the paper: counts as neither
            ph.append(1.0)
            pf.append(1.0)
        else:
            iv.append(g["vs_paper_verdict"])
            ph.append(g["p_hold"])
            pf.append(g["p_fail"])
    combine = {e[0]: e[6] for e in CLAIMS}[claim.id]
    return combine(F.verdicts(claim.id, iv, np.array(ph, float), np.array(pf, float)))


def verdicts_vs_paper(claims: list, data: dict | None = None) -> dict:
    """{claim id: its verdict against the paper's static and random values} (D124)."""
    table = paper_tables()
    return {c.id: claim_vs_paper(c, table) for c in claims}
