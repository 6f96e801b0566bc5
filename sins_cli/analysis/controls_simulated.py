"""Simulated controls of the claim tests (D120): fresh noise of the real data's size around known effects.

For every claim whose comparisons run over replications (C1-C12), each comparison is simulated with
normal noise of its real size: its number of replications n and the SD over replications of its paired
values (a difference: of a_i - b_i, drawn as a_i = b_i + theta + noise on the real b_i; a ratio of means:
of a_i - R b_i, drawn as a_i = theta b_i + noise; a one-system mean: of a_i, drawn as theta + noise). Every
comparison of the claim is put at once at a known true value theta (``LEVELS``): at its margin, 4 of its
own standard errors beyond it on the holding side, 4 on the failing side, and at zero (a difference 0, a
ratio 1; a mean at its margin). Each draw re-estimates the deciding interval from its own values, and the
family-wise rule (D118) with the claim's combining rule gives its verdict. The rates of holds, does not hold
and inconclusive over the draws are the controls; what passes was fixed before any ran (``PASS``).
"""

from __future__ import annotations

import zlib

import numpy as np
import pandas as pd

from sins_cli.analysis import familywise as F
from sins_cli.analysis.bootstrap import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED
from sins_cli.analysis.intervals import _indices, _t_interval, intervals_many
from sins_cli.analysis.verdicts import FAILS, HOLDS, INCONCLUSIVE, margin_of

DRAWS = 400        # D120: draws per claim and level in the pipeline (the tests use fewer)
SEED = 1993
SHIFT = 4.0        # D120: standard errors beyond the margin
MARGIN, PLUS, MINUS, ZERO = "at the margin", f"+{SHIFT:g} SE", f"-{SHIFT:g} SE", "zero"
LEVELS = (MARGIN, PLUS, MINUS, ZERO)
FALSE_AT_MOST = 0.075   # D120: at the margin, holds + does not hold at most this
DETECT_AT_LEAST = 0.50  # D120: beyond the margin, the right verdict at least this
WRONG_AT_MOST = 0.025   # D120: beyond the margin, the opposite verdict at most this
PASS = {MARGIN: f"holds + does not hold <= {FALSE_AT_MOST:g}",
        PLUS: f"holds >= {DETECT_AT_LEAST:g} and does not hold <= {WRONG_AT_MOST:g}",
        MINUS: f"does not hold >= {DETECT_AT_LEAST:g} and holds <= {WRONG_AT_MOST:g}",
        ZERO: "reported (its true verdict depends on the margin)"}
COLUMNS = ["claim", "level", "draws", "comparisons", "holds", "fails", "inconclusive", "criterion", "passed", "note"]


class NotSized(Exception):
    """A claim whose comparisons cannot be simulated (no replications, or no noise)."""


def _spec(comp) -> dict:
    vals = getattr(comp, "values", ())
    if not vals or len(vals[0]) < 2:
        raise NotSized(f"{comp.label} is not over replications")
    a = np.asarray(vals[0], float)
    b = None if vals[1] is None else np.asarray(vals[1], float)
    name = "mean" if b is None else comp.statistic
    margin, side = margin_of(comp.criterion)
    if name == "mean":
        sd = float(np.std(a, ddof=1))
    elif name == "ratio":
        if not b.mean() > 0:
            raise NotSized(f"{comp.label}: the other system's mean is not positive")
        sd = float(np.std(a - a.mean() / b.mean() * b, ddof=1))
    else:
        sd = float(np.std(a - b, ddof=1))
    if not sd > 0:
        raise NotSized(f"{comp.label} has no noise over replications")
    n = len(a)
    se = sd / np.sqrt(n) / (b.mean() if name == "ratio" else 1.0)
    return {"label": comp.label, "name": name, "a": a, "b": b, "n": n, "sd": sd, "se": float(se), "margin": margin,
            "side": side}


def true_value(spec: dict, level: str) -> float:
    sign = 1.0 if spec["side"] == "above" else -1.0
    if level == MARGIN:
        return spec["margin"]
    if level == PLUS:
        return spec["margin"] + sign * SHIFT * spec["se"]
    if level == MINUS:
        return spec["margin"] - sign * SHIFT * spec["se"]
    return {"difference": 0.0, "ratio": 1.0}.get(spec["name"], spec["margin"])


def draw(spec: dict, theta: float, draws: int, rng: np.random.Generator) -> tuple:
    """(a, b) n x draws: the simulated per-replication values of one comparison at true value theta."""
    n, sd = spec["n"], spec["sd"]
    noise = rng.standard_normal((n, draws)) * sd
    if spec["name"] == "mean":
        return theta + noise, None
    b = np.repeat(spec["b"][:, None], draws, axis=1)
    if spec["name"] == "ratio":
        return theta * b + noise, b
    return b + theta + noise, b


def _interval(spec: dict, a, b, method: str):
    name = spec["name"]
    bb = a if b is None else b
    if method == "t":
        with np.errstate(divide="ignore", invalid="ignore"):
            est = a.mean(axis=0) - bb.mean(axis=0) if name == "difference" else (
                a.mean(axis=0) / bb.mean(axis=0) if name == "ratio" else a.mean(axis=0))
        return _t_interval(a, bb, name, est)
    idx = _indices(spec["n"], spec["label"], BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED)
    return intervals_many(a, b, name, idx)[method]


def _p(spec: dict, a, b) -> tuple:
    """Per draw (p_hold, p_fail) from Student's t of the draw's values (D118)."""
    n = spec["n"]
    with np.errstate(divide="ignore", invalid="ignore"):
        if spec["name"] == "mean":
            est, sd = a.mean(axis=0), a.std(axis=0, ddof=1)
            se = sd / np.sqrt(n)
        elif spec["name"] == "ratio":
            mb = b.mean(axis=0)
            est = a.mean(axis=0) / mb
            se = (a - est * b).std(axis=0, ddof=1) / np.sqrt(n) / np.abs(mb)
        else:
            d = a - b
            est, se = d.mean(axis=0), d.std(axis=0, ddof=1) / np.sqrt(n)
    return F.p_values(est, se, n - 1, spec["margin"], spec["side"])


def rates(cid: str, comparisons: list, combine, method: str = "t", draws: int = DRAWS, seed: int = SEED) -> list[dict]:
    """One row per level (``COLUMNS``) of a claim's simulated controls."""
    try:
        specs = [_spec(c) for c in comparisons]
        if not specs:
            raise NotSized("no comparison")
    except NotSized as exc:
        return [{"claim": cid, "level": lv, "draws": 0, "comparisons": len(comparisons), "holds": np.nan,
                 "fails": np.nan, "inconclusive": np.nan, "criterion": PASS[lv], "passed": "not run",
                 "note": str(exc)} for lv in LEVELS]
    out = []
    for level in LEVELS:
        rng = np.random.default_rng([int(seed), zlib.crc32(f"{cid} {level}".encode("utf-8"))])
        iv, ph, pf = [], [], []
        for s in specs:
            a, b = draw(s, true_value(s, level), draws, rng)
            lo, hi = _interval(s, a, b, method)
            m = s["margin"]
            with np.errstate(invalid="ignore"):
                hold = lo > m if s["side"] == "above" else hi < m
                fail = hi <= m if s["side"] == "above" else lo >= m
            iv.append(np.where(hold, HOLDS, np.where(fail, FAILS, INCONCLUSIVE)))
            p_h, p_f = _p(s, a, b)
            ph.append(p_h)
            pf.append(p_f)
        iv, ph, pf = np.array(iv), np.array(ph), np.array(pf)
        got = [combine(F.verdicts(cid, iv[:, d], ph[:, d], pf[:, d])) for d in range(draws)]
        r = {v: sum(g == v for g in got) / draws for v in (HOLDS, FAILS, INCONCLUSIVE)}
        out.append({"claim": cid, "level": level, "draws": draws, "comparisons": len(specs), "holds": r[HOLDS],
                    "fails": r[FAILS], "inconclusive": r[INCONCLUSIVE], "criterion": PASS[level],
                    "passed": passed(level, r[HOLDS], r[FAILS]), "note": ""})
    return out


def passed(level: str, holds: float, fails: float) -> str:
    """D120's criterion of one level, committed before any simulated control ran."""
    if level == MARGIN:
        return "yes" if holds + fails <= FALSE_AT_MOST else "no"
    if level == PLUS:
        return "yes" if holds >= DETECT_AT_LEAST and fails <= WRONG_AT_MOST else "no"
    if level == MINUS:
        return "yes" if fails >= DETECT_AT_LEAST and holds <= WRONG_AT_MOST else "no"
    return "reported"


def table(claims: list, method: str = "t", draws: int = DRAWS, seed: int = SEED) -> pd.DataFrame:
    """claim_controls_simulated.csv: every claim that ran, per level (claims not run are left out)."""
    from sins_cli.analysis.claims import CLAIMS

    combine = {e[0]: e[6] for e in CLAIMS}
    rows = []
    for c in claims:
        if not c.comparisons:
            continue
        rows += rates(c.id, c.comparisons, combine[c.id], method, draws, seed)
    return pd.DataFrame(rows, columns=COLUMNS)


def summary(t: pd.DataFrame) -> str:
    """One sentence: which claims' tests pass every simulated control, which fail which level."""
    if t is None or not len(t):
        return "No claim had comparisons over replications to simulate."
    judged = t[t["passed"].isin(["yes", "no"])]
    order = list(dict.fromkeys(t["claim"]))
    bad = {c: list(judged[(judged["claim"] == c) & (judged["passed"] == "no")]["level"]) for c in order}
    ok = [c for c in order if not bad[c] and (judged["claim"] == c).any()]
    unrun = [c for c in order if not (judged["claim"] == c).any()]
    text = f"Simulated controls (D120): {', '.join(ok) or 'no claim'} passed every level"
    failed = [f"{c} ({', '.join(v)})" for c, v in bad.items() if v]
    text += f"; failed: {'; '.join(failed)}" if failed else "; none failed"
    if unrun:
        text += f"; not run: {', '.join(unrun)}"
    margin = judged[judged["level"] == MARGIN]
    if len(margin):
        worst = margin.assign(false=margin["holds"] + margin["fails"]).sort_values("false").iloc[-1]
        text += (f". The highest family-wise false-verdict rate at the margin is {worst['false']:.1%} ({worst['claim']}; "
                 f"bound {FALSE_AT_MOST:.1%})")
    return text + "."
