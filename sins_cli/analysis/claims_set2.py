"""The claims of experiment set 2 (Figures 7-8, section 3.4): C6 (learning speed) and C7 (max-size).

C6 reads learning curves: the steps per world, averaged over the grid points of a group
of max-cases, compared between windows of worlds by their medians per replication and
bootstrapped over replications (world order matters, so worlds are never resampled).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from sins_cli.analysis.comparisons import Comparison, compare, replication_compare
from sins_cli.analysis.tolerances import (LEARN_ABOUT_WORLDS, LEARN_EARLY, LEARN_GAIN, LEARN_TOLERANCE,
                                          NO_LATER_GAIN)
from sins_cli.analysis.worlds import NotRun, aligned, need, sequence_of, sins_grid, world_matrix


def _median(m: np.ndarray, start: int, stop: int) -> np.ndarray:
    """Per replication, the median steps of worlds start .. stop-1 (robust to the unsolved worlds'
    1000-step outliers, which percent solved counts separately)."""
    return np.median(np.asarray(m, float)[..., start:stop], axis=-1)


def learn_windows(n: int) -> dict:
    """The windows of a learning curve of n worlds: start, settled (from world 40), and the settled
    part's two halves (n = 200: 0-19, 40-199, 40-119, 120-199)."""
    if n < 2 * LEARN_ABOUT_WORLDS:
        raise NotRun(f"set2 has fewer than {2 * LEARN_ABOUT_WORLDS} worlds")
    half = (LEARN_ABOUT_WORLDS + n) // 2
    return {"start": (0, LEARN_EARLY), "first40": (0, LEARN_ABOUT_WORLDS), "settled": (LEARN_ABOUT_WORLDS, n),
            "mid": (LEARN_ABOUT_WORLDS, half), "late": (half, n)}


def learning_gain(m: np.ndarray) -> np.ndarray:
    """Per replication: median steps of the start / of the settled worlds (> 1: fewer steps later)."""
    w = learn_windows(m.shape[-1])
    return _median(m, *w["start"]) / _median(m, *w["settled"])


def later_gain(m: np.ndarray) -> np.ndarray:
    """Per replication: median steps of worlds 40-119 / 120-199 (> 1: still improving after world 40)."""
    w = learn_windows(m.shape[-1])
    return _median(m, *w["mid"]) / _median(m, *w["late"])


def start_excess(m: np.ndarray) -> np.ndarray:
    """Per replication: median steps of the first 40 worlds / of the settled worlds (the slower a
    learner, the more of its first 40 worlds are still above its settled level)."""
    w = learn_windows(m.shape[-1])
    return _median(m, *w["first40"]) / _median(m, *w["settled"])


def final_level(m: np.ndarray) -> np.ndarray:
    """Per replication: median steps of the last half of the settled worlds (120-199)."""
    return _median(m, *learn_windows(m.shape[-1])["late"])


def _span(w) -> str:
    return f"{w[0]}-{w[1] - 1}"


def check_learns(label: str, m: np.ndarray) -> Comparison:
    """'learns': the start takes clearly more steps than the settled worlds (CI lower bound > 1.1)."""
    w = learn_windows(m.shape[-1])
    return replication_compare(f"{label} learns: median steps, worlds {_span(w['start'])} / {_span(w['settled'])}",
                               learning_gain(m), "ratio", "above", 1.0 + LEARN_GAIN, "ratio")


def check_settled(label: str, m: np.ndarray) -> Comparison:
    """'within about 40 worlds': no appreciable further gain after world 40 (CI upper bound < 1.1)."""
    w = learn_windows(m.shape[-1])
    return replication_compare(f"{label} settled by world {LEARN_ABOUT_WORLDS}: median steps, worlds "
                               f"{_span(w['mid'])} / {_span(w['late'])}", later_gain(m), "ratio", "below",
                               1.0 + LEARN_TOLERANCE, "ratio")


def check_slower(label: str, slow: np.ndarray, fast: np.ndarray) -> Comparison:
    """'learn slower': more excess over the first 40 worlds than the fast group (ratio CI lower bound > 1)."""
    w = learn_windows(fast.shape[-1])
    return replication_compare(f"{label} learn slower: excess of worlds {_span(w['first40'])} over "
                               f"{_span(w['settled'])}, (30-40) / (10-20) cases", start_excess(slow) /
                               start_excess(fast), "ratio", "above", 1.0, "ratio")


def check_no_later_gain(label: str, slow: np.ndarray, fast: np.ndarray) -> Comparison:
    """'no later gain': the slow group's final level is not clearly better (ratio CI lower bound > 0.9)."""
    w = learn_windows(fast.shape[-1])
    return replication_compare(f"{label} final median steps (worlds {_span(w['late'])}), (30-40) / (10-20) cases",
                               final_level(slow) / final_level(fast), "ratio", "above", 1.0 - NO_LATER_GAIN,
                               "ratio")


def c6_groups(df: pd.DataFrame) -> tuple[list, list]:
    """Set 2's SINS points with 10-20 cases (fast) and with 30-40 cases (slow)."""
    grid = sins_grid(df)
    fast = [p for p, (mc, _, _) in grid.items() if mc in (10, 20)]
    slow = [p for p, (mc, _, _) in grid.items() if mc in (30, 40)]
    if not fast or not slow:
        raise NotRun("set2 lacks max_cases 10-20 or 30-40")
    return fast, slow


def claim_c6(data: dict) -> list[Comparison]:
    """C6 (set 2, Figs 7-8): 10-20 cases learn within about 40 worlds; 30-40 learn slower, no later gain.

    Learning curves are the steps per world averaged over the grid points of a
    group (max_cases in {10, 20} or {30, 40}, every max_size); each statistic is
    a ratio of window medians per replication, bootstrapped over replications.
    Per clutter: the fast group learns and is settled by world 40, the slow group
    has the larger excess over its first 40 worlds and a final level not clearly
    below the fast group's.
    """
    df = need(data, "set2")
    fast, slow = c6_groups(df)
    out = []
    for clutter in (0.15, 0.5):
        seq = sequence_of(df, clutter)
        a, b = aligned(world_matrix(df, seq, fast, "steps"), world_matrix(df, seq, slow, "steps"))
        out += [check_learns(f"{seq} 10-20 cases", a), check_settled(f"{seq} 10-20 cases", a),
                check_slower(seq, b, a), check_no_later_gain(seq, b, a)]
    return out


def claim_c7(data: dict) -> list[Comparison]:
    """C7 (set 2, Figs 7-8): max-size 5 is best at 15%, max-size 15 best at 50% (lowest average steps,
    averaged over max_cases): the target size has fewer steps than every other size."""
    df = need(data, "set2")
    grid = sins_grid(df)
    sizes = sorted({ms for (_, ms, _) in grid.values()})
    out = []
    for clutter, target in ((0.15, 5), (0.5, 15)):
        seq = sequence_of(df, clutter)
        if target not in sizes or len(sizes) < 2:
            raise NotRun(f"set2 lacks max_size {target} or other sizes")
        mats = {ms: world_matrix(df, seq, [p for p, g in grid.items() if g[1] == ms], "steps") for ms in sizes}
        for ms in sizes:
            if ms != target:
                out.append(compare(f"{seq} steps, ms{target} - ms{ms}", mats[target], mats[ms], "difference", "below",
                                   0.0, "n"))
    return out


def best_max_size(df: pd.DataFrame, seq: str) -> tuple[int, dict]:
    """The max_size with the lowest average steps (averaged over max_cases and replications)."""
    grid = sins_grid(df)
    means = {}
    for ms in sorted({g[1] for g in grid.values()}):
        m = world_matrix(df, seq, [p for p, g in grid.items() if g[1] == ms], "steps")
        means[ms] = float(m.to_numpy().mean())
    return min(means, key=lambda k: (means[k], k)), means
