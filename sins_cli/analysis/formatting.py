"""How every report prints a number: fixed decimals, 'n/a' for a missing value, '±' for a CI.

The decimals of the six estimators of section 3.1 follow the paper's Tables 2-3 (one
decimal for percent solved, steps and distance, two for ratios and collisions); a
comparison prints by its kind (percentage points signed, ratios to three decimals).
"""

from __future__ import annotations

import math

# the estimators of section 3.1, as printed in Tables 2-3
DECIMALS = {"percent_solved": 1, "avg_steps": 1, "avg_distance": 1, "avg_actual_optimal": 2,
            "avg_virtual_collisions": 2, "avg_time_ms": 3}
# a comparison's kind -> its unit as printed
UNITS = {"pp": " pp", "ratio": "x", "pct": "%", "worlds": " worlds", "steps": " steps", "n": ""}


def missing(value) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def number(value, decimals: int = 2, signed: bool = False) -> str:
    """value with fixed decimals ('+' shown when signed); 'n/a' when missing."""
    if missing(value):
        return "n/a"
    return f"{value:+.{decimals}f}" if signed else f"{value:.{decimals}f}"


def estimator(value, name: str | None = None, decimals: int | None = None) -> str:
    """An estimator's value with the decimals of Tables 2-3 (2 for anything else)."""
    return number(value, decimals if decimals is not None else DECIMALS.get(name, 2))


def mean_ci(mean, half, decimals: int) -> str:
    """'mean ± half' ('mean' alone without a half-width, 'n/a' without a mean)."""
    if missing(mean):
        return "n/a"
    return number(mean, decimals) if missing(half) else f"{number(mean, decimals)} ± {number(half, decimals)}"


def interval(estimate, lo, hi, decimals: int, signed: bool = True) -> str:
    """'+1.00 [+0.50, +2.00]'."""
    return (f"{number(estimate, decimals, signed)} [{number(lo, decimals, signed)}, "
            f"{number(hi, decimals, signed)}]")


def adaptive(value) -> str:
    """Three significant-looking decimals for a value of unknown scale: 123.4, 12.34, 0.123."""
    if missing(value):
        return "n/a"
    if abs(value) >= 100:
        return number(value, 1)
    return number(value, 3 if abs(value) < 1 else 2)


def of_kind(value, kind: str) -> str:
    """A comparison's value by its kind: ratio 0.975, worlds 12, pp +1.50, else adaptive."""
    if missing(value):
        return "n/a"
    if kind == "ratio":
        return number(value, 3)
    if kind == "worlds":
        return number(value, 0)
    if kind == "pp":
        return number(value, 2, signed=True)
    return adaptive(value)
