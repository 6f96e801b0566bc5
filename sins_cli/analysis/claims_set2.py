"""The claims of experiment set 2 (Figures 7-8, section 3.4): C6 (learning speed) and C7 (max-size).

C6 reads learning curves against the learner that forgets between worlds (``sins_forget``, SINS whose
library starts empty at every world, on the same worlds of each replication; D140, D62's windows): the gain
of a world is that learner's steps / the group's steps, the gain of a window of worlds is the median of its worlds' gains, and
every statistic is one value per replication, bootstrapped over replications (world order matters,
so worlds are never resampled).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from sins_cli.analysis.comparisons import Comparison, compare, replication_compare
from sins_cli.analysis.tolerances import (LEARN_ABOUT_WORLDS, LEARN_EARLY, LEARN_FIRST, LEARN_GAIN, LEARN_TOLERANCE,
                                          NO_LATER_GAIN)
from sins_cli.analysis.worlds import (NotRun, aligned, forget_points, frozen_points, need, sequence_of, sins_grid,
                                      world_matrix)

EARLY = ("first", "early", "before40")  # the windows before world 40, in order


def _median(m: np.ndarray, start: int, stop: int) -> np.ndarray:
    """Per replication, the median of worlds start .. stop-1 (robust to the unsolved worlds'
    1000-step outliers, which percent solved counts separately)."""
    return np.median(np.asarray(m, float)[..., start:stop], axis=-1)


def learn_windows(n: int) -> dict:
    """The windows of a learning curve of n worlds (n = 200: 0-4, 5-19, 20-39, 40-199 and its halves
    40-119, 120-199; the start 0-19 and the first 40 worlds of D37's statistics)."""
    if n < 2 * LEARN_ABOUT_WORLDS:
        raise NotRun(f"set2 has fewer than {2 * LEARN_ABOUT_WORLDS} worlds")
    half = (LEARN_ABOUT_WORLDS + n) // 2
    return {"first": (0, LEARN_FIRST), "early": (LEARN_FIRST, LEARN_EARLY), "before40": (LEARN_EARLY,
            LEARN_ABOUT_WORLDS), "settled": (LEARN_ABOUT_WORLDS, n), "mid": (LEARN_ABOUT_WORLDS, half),
            "late": (half, n), "start": (0, LEARN_EARLY), "first40": (0, LEARN_ABOUT_WORLDS)}


def window_gain(gain: np.ndarray, window: str) -> np.ndarray:
    """Per replication: the median of the per-world gains (reference / learner steps) of a window."""
    return _median(gain, *learn_windows(gain.shape[-1])[window])


def early_share(gain: np.ndarray) -> np.ndarray:
    """Per replication: the settled gain reached over worlds 0-39, averaged over worlds,
    (5 g(0-4) + 15 g(5-19) + 20 g(20-39)) / (40 g(40-199)); 1 = settled from world 0."""
    w = learn_windows(gain.shape[-1])
    total = sum((w[k][1] - w[k][0]) * window_gain(gain, k) for k in EARLY)
    return total / (LEARN_ABOUT_WORLDS * window_gain(gain, "settled"))


# D37's statistics of one curve alone (no reference): kept to show what they read
def learning_gain(m: np.ndarray) -> np.ndarray:
    """Per replication: median steps of worlds 0-19 / of worlds 40 on."""
    return _median(m, *learn_windows(m.shape[-1])["start"]) / _median(m, *learn_windows(m.shape[-1])["settled"])


def later_gain(m: np.ndarray) -> np.ndarray:
    """Per replication: median steps of worlds 40-119 / 120-199."""
    w = learn_windows(m.shape[-1])
    return _median(m, *w["mid"]) / _median(m, *w["late"])


def start_excess(m: np.ndarray) -> np.ndarray:
    """Per replication: median steps of the first 40 worlds / of worlds 40 on."""
    w = learn_windows(m.shape[-1])
    return _median(m, *w["first40"]) / _median(m, *w["settled"])


def _span(w) -> str:
    return f"{w[0]}-{w[1] - 1}"


def check_learns(label: str, gain: np.ndarray) -> Comparison:
    """'learns': the settled worlds' gain over the frozen learner is clearly above 1 (CI lower bound > 1.1)."""
    w = learn_windows(gain.shape[-1])
    return replication_compare(f"{label} learns: gain over the reference, worlds {_span(w['settled'])}",
                               window_gain(gain, "settled"), "ratio", "above", 1.0 + LEARN_GAIN, "ratio")


def check_settled(label: str, gain: np.ndarray) -> Comparison:
    """'within about 40 worlds': no later window improves on world 40's gain (CI upper bound < 1.1)."""
    w = learn_windows(gain.shape[-1])
    return replication_compare(f"{label} settled by world {LEARN_ABOUT_WORLDS}: gain over the reference, worlds "
                               f"{_span(w['late'])} / {_span(w['mid'])}", window_gain(gain, "late") /
                               window_gain(gain, "mid"), "ratio", "below", 1.0 + LEARN_TOLERANCE, "ratio")


def check_slower(label: str, slow: np.ndarray, fast: np.ndarray) -> Comparison:
    """'learn slower': the slow group's early share of its settled gain is lower (ratio CI upper bound < 1)."""
    return replication_compare(f"{label} 30-40 cases learn slower: early share of the settled gain, worlds "
                               f"0-{LEARN_ABOUT_WORLDS - 1}, (30-40) / (10-20) cases", early_share(slow) /
                               early_share(fast), "ratio", "below", 1.0, "ratio")


def check_no_later_gain(label: str, slow: np.ndarray, fast: np.ndarray) -> Comparison:
    """'no later gain': the slow group ends with a gain not clearly above the fast group's (CI upper bound < 1.1)."""
    w = learn_windows(fast.shape[-1])
    return replication_compare(f"{label} no later gain: gain over the reference, worlds {_span(w['late'])}, (30-40) / "
                               f"(10-20) cases", window_gain(slow, "late") / window_gain(fast, "late"), "ratio",
                               "below", 1.0 + NO_LATER_GAIN, "ratio")


def c6_groups(df: pd.DataFrame) -> tuple[list, list]:
    """Set 2's SINS points with 10-20 cases (fast) and with 30-40 cases (slow)."""
    grid = sins_grid(df)
    fast = [p for p, (mc, _, _) in grid.items() if mc in (10, 20)]
    slow = [p for p, (mc, _, _) in grid.items() if mc in (30, 40)]
    if not fast or not slow:
        raise NotRun("set2 lacks max_cases 10-20 or 30-40")
    return fast, slow


def c6_reference(df: pd.DataFrame) -> str:
    """C6's reference (D140): the learner that forgets between worlds, else the frozen learner (D62), else
    staticH (the frozen learner keeps staticH's parameters, D38)."""
    for points in (forget_points(df), frozen_points(df)):
        if points:
            return points[0]
    if not (df["point"] == "staticH").any():
        raise NotRun("set2 lacks sins_forget, sins_frozen and staticH")
    return "staticH"


def c6_gains(df: pd.DataFrame, seq: str, points) -> np.ndarray:
    """Replications x worlds: the reference's steps / the points' mean steps, world by world."""
    ref, mine = aligned(world_matrix(df, seq, c6_reference(df), "steps"), world_matrix(df, seq, points, "steps"))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(mine > 0, ref / np.where(mine > 0, mine, 1.0), np.nan)


def claim_c6(data: dict) -> list[Comparison]:
    """C6 (set 2, Figs 7-8): 10-20 cases learn within about 40 worlds; 30-40 learn slower, no later gain.

    Per clutter (D62, D140), with gains over the learner that forgets between worlds: the 10-20 cases learn (gain of worlds
    40 on > 1.1) and are settled by world 40 (gain of the last half of worlds 40 on / of the first
    half < 1.1); the 30-40 cases reach a lower share of their settled gain over worlds 0-39 and end
    with a gain not 10% above the 10-20 cases'.
    """
    df = need(data, "set2")
    fast, slow = c6_groups(df)
    out = []
    for clutter in (0.15, 0.5):
        seq = sequence_of(df, clutter)
        a, b = c6_gains(df, seq, fast), c6_gains(df, seq, slow)
        n = min(a.shape[1], b.shape[1])
        a, b = a[:, :n], b[:, :n]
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
