"""The verdict of a confidence interval against a margin, and how a claim's verdicts combine.

One rule for every report. ``verdict(lo, hi, margin, "above")`` is ``holds`` when the whole
CI lies above the margin, ``does not hold`` when it lies at or below it, and
``inconclusive`` when it straddles it (or is NaN); ``"below"`` mirrors it. A claim of several
comparisons holds when all of them hold and does not hold as soon as one does not
(``all_of``); ``any_of`` mirrors it.

The report beyond the paper asks the two-sided question of a difference A - B against 0
(``direction_verdict``): **better** when the CI lies wholly on A's favourable side,
**worse** when it lies wholly on the other side, else no clear difference. Both sides are
the one rule above with margin 0, so touching 0 is never "better" nor "worse".
"""

from __future__ import annotations

import math
import re

HOLDS, FAILS, INCONCLUSIVE, NOT_RUN = "holds", "does not hold", "inconclusive", "not run"
VERDICTS = (HOLDS, FAILS, INCONCLUSIVE, NOT_RUN)
PLURAL = {HOLDS: "hold", FAILS: "do not hold", INCONCLUSIVE: "inconclusive", NOT_RUN: "not run"}

BETTER, WORSE, UNCLEAR, NA = "better", "worse", "no clear difference", "n/a"
SIDES = ("above", "below")


def verdict(lo: float, hi: float, margin: float, side: str) -> str:
    """holds / does not hold / inconclusive of the CI [lo, hi] against margin (side 'above' or 'below')."""
    if side not in SIDES:
        raise ValueError(f"side: one of {', '.join(SIDES)}, got {side!r}")
    if math.isnan(lo) or math.isnan(hi):
        return INCONCLUSIVE
    if side == "above":
        return HOLDS if lo > margin else FAILS if hi <= margin else INCONCLUSIVE
    return HOLDS if hi < margin else FAILS if lo >= margin else INCONCLUSIVE


def criterion(margin: float, side: str) -> str:
    """The test in words, e.g. 'CI lower bound > -2'."""
    return f"CI lower bound > {margin:g}" if side == "above" else f"CI upper bound < {margin:g}"


def margin_of(text: str) -> tuple[float, str]:
    """(margin, side) of a ``criterion`` text: its inverse, e.g. 'CI upper bound < 1.1' -> (1.1, 'below')."""
    m = re.fullmatch(r"CI (lower bound >|upper bound <) (\S+)", text)
    if m is None:
        raise ValueError(f"criterion: not of the form 'CI lower bound > m' or 'CI upper bound < m': {text!r}")
    return float(m.group(2)), "above" if m.group(1) == "lower bound >" else "below"


def all_of(verdicts) -> str:
    verdicts = list(verdicts)
    if any(v == FAILS for v in verdicts):
        return FAILS
    if verdicts and all(v == HOLDS for v in verdicts):
        return HOLDS
    return INCONCLUSIVE


def any_of(verdicts) -> str:
    verdicts = list(verdicts)
    if any(v == HOLDS for v in verdicts):
        return HOLDS
    if verdicts and all(v == FAILS for v in verdicts):
        return FAILS
    return INCONCLUSIVE


def direction_verdict(lo: float, hi: float, direction: int) -> str:
    """better / worse / no clear difference / n/a of the CI of A - B; direction +1 if higher is better."""
    if math.isnan(lo) or math.isnan(hi):
        return NA
    good, bad = ("above", "below") if direction > 0 else ("below", "above")
    if verdict(lo, hi, 0.0, good) == HOLDS:
        return BETTER
    if verdict(lo, hi, 0.0, bad) == HOLDS:
        return WORSE
    return UNCLEAR


def verdict_counts(verdicts) -> dict:
    verdicts = list(verdicts)
    return {v: sum(1 for x in verdicts if x == v) for v in VERDICTS}
