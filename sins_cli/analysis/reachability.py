"""Is there a reading under which the paper comes back? The search's protocol (D149), as code.

``SPACE`` is the readings the search combines (every key at once, never one at a time), ``DEFAULTS`` the
project's own value of each; ``draws`` picks the readings the budget allows, uniformly and without
replacement from the whole space, from their own seed; ``distance`` is how far a reading's SINS cells of
Tables 2-3 (without time) lie from the paper's SINS cells; ``winner`` applies the protocol's choice and its
rule for saying that the paper came back. Nothing here runs a world (``pipelines/reachability.py`` does).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd

# D149's space: setting -> its values (the first of each is not necessarily the default: see DEFAULTS)
SPACE = {
    "sins.good_motion": (0.2, 0.35, 0.5, 0.7, 0.85, 1.0),
    "sins.explore_range": ("full", "case"),
    "sins.rho_velocity": ("text", "literal"),
    "sins.replacement": ("none", "least_used"),
    "sins.reinforce_align": ("printed", "next"),
    "sins.reinforce_weights": ("printed", "recency"),
    "sins.create_min_uses": (1, 3),
    "sins.create_against": ("previous", "updated"),
    "sins.history_across_worlds": (False, True),
    "robot.sensor_range": (4.0, 5.0, 6.0),
    "robot.density_norm": (4.0, 5.0, 6.0),
}
DEFAULTS = {"sins.good_motion": 0.7, "sins.explore_range": "full", "sins.rho_velocity": "text",
            "sins.replacement": "none", "sins.reinforce_align": "printed", "sins.reinforce_weights": "printed",
            "sins.create_min_uses": 1, "sins.create_against": "previous", "sins.history_across_worlds": False,
            "robot.sensor_range": 5.0, "robot.density_norm": 5.0}
BUDGET = 64          # D149: readings drawn besides the defaults
SEARCH_SEED = 1993   # D149: the draws' own root seed
WORLDS = 100         # D149: calibration worlds per clutter
REPLICATIONS = 2     # D149
STREAM = "reachability"  # D149: the calibration worlds' own seed stream (never the report's)
# the ten SINS cells the distance reads: Tables 2-3's estimators without time
CELLS = ("percent_solved", "avg_steps", "avg_distance", "avg_actual_optimal", "avg_virtual_collisions")
FLOOR = 1e-3  # a ratio below this (a cell of ours at 0) counts as this, so the distance stays finite
FITTED = "fitted to the paper's SINS rows"


def space_size() -> int:
    return math.prod(len(v) for v in SPACE.values())


def reading_of(index: int) -> dict:
    """The reading at ``index`` of the space's product, in ``SPACE``'s key order (mixed radix, last key fastest)."""
    out = {}
    for key in reversed(list(SPACE)):
        values = SPACE[key]
        index, i = divmod(index, len(values))
        out[key] = values[i]
    return {k: out[k] for k in SPACE}


def index_of(reading: dict) -> int:
    index = 0
    for key, values in SPACE.items():
        index = index * len(values) + values.index(reading[key])
    return index


def draws(budget: int = BUDGET, seed: int = SEARCH_SEED) -> list[dict]:
    """The defaults, then ``budget`` readings drawn uniformly without replacement from the rest of the space."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    default = index_of(DEFAULTS)
    others = np.delete(np.arange(space_size()), default)
    picked = rng.choice(others, size=min(budget, others.size), replace=False)
    return [dict(DEFAULTS)] + [reading_of(int(i)) for i in picked]


def changes(reading: dict) -> list[str]:
    """The reading's settings that are not the defaults', as overrides."""
    return [f"{k}={override(v)}" for k, v in reading.items() if v != DEFAULTS[k]]


def override(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


def overrides_of(reading: dict) -> list[str]:
    """Every setting of the reading as an override (the defaults' too: the reading is explicit)."""
    return [f"{k}={override(v)}" for k, v in reading.items()]


def distance(ours: dict, paper: dict) -> float:
    """Mean over the cells of |log(ours / paper)|: ``ours`` and ``paper`` map (clutter, estimator) -> value."""
    terms = []
    for key, p in paper.items():
        o = ours.get(key, float("nan"))
        if not (p > 0) or not np.isfinite(o):
            return float("nan")
        terms.append(abs(math.log(max(o / p, FLOOR))))
    return float(np.mean(terms)) if terms else float("nan")


def cells_of(per_rep: pd.DataFrame, clutter_of: dict) -> dict:
    """(clutter, estimator) -> the mean over replications, from ``per_replication`` rows of one point (their
    ``sequence`` mapped to a clutter by ``clutter_of``)."""
    out = {}
    for seq, g in per_rep.groupby("sequence"):
        for est in CELLS:
            out[(float(clutter_of[seq]), est)] = float(g[est].mean())
    return out


def replication_distances(per_rep: pd.DataFrame, clutter_of: dict, paper: dict) -> list[float]:
    """The distance of each replication's cells alone (the search's own spread)."""
    return [distance(cells_of(g, clutter_of), paper) for _r, g in per_rep.groupby("replication")]


def winner(search: pd.DataFrame) -> tuple[pd.Series, bool]:
    """(the winning row, whether the paper came back). The winner is the lowest distance (ties: the fewest
    changes from the defaults, then the draw order); the paper comes back when the defaults' distance exceeds
    the winner's by more than the larger of the two readings' ranges of their replications' distances
    (D149's "the two replications' spread", read for both readings)."""
    ranked = search.sort_values(["distance", "n_changes", "draw"], kind="stable")
    best = ranked.iloc[0]
    base = search[search["draw"] == 0].iloc[0]
    spread = max(float(best["spread"]), float(base["spread"]))
    return best, bool(float(base["distance"]) - float(best["distance"]) > spread)


def _check_space() -> None:
    for key, values in SPACE.items():
        assert DEFAULTS[key] in values, key
    assert len(set(itertools.chain(SPACE))) == len(SPACE)


_check_space()
