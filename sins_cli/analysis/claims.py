"""The paper's claims C1-C12, each tested on the results (C11 and C12 read two more of its statements).

Every claim is a function of the per-world result rows (``sins_cli.run.store.read_metrics``)
and returns a :class:`Claim` whose verdict is one of ``holds``, ``does not hold``,
``inconclusive`` or ``not run``; nothing here is typed in by hand.

Method
------
A claim is made of comparisons. Each comparison is a statistic of two systems run
on the same worlds (a difference or a ratio of means), or of one system (a mean),
with a seeded percentile bootstrap 95% confidence interval:

- with two or more replications the resampling unit is the replication (the
  replications are the independent repetitions; within one replication all
  systems see the same worlds, so resampling replications keeps the pairing);
- with one replication it falls back to a paired bootstrap over worlds (the same
  resampled world indices for both systems).

The CI is then compared with a margin (the tolerance constants below, each with
its reason): ``above(m)`` holds when the whole CI is above m, does not hold when
the whole CI is at or below m, and is inconclusive when the CI straddles m;
``below(m)`` mirrors it. A claim of several comparisons holds when all of them
hold and does not hold as soon as one does not hold (``any_of`` mirrors it).
A claim whose experiment (or one of whose systems) is missing is ``not run``.
"""

from __future__ import annotations

import math
import re
import weakref
import zlib
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

HOLDS, FAILS, INCONCLUSIVE, NOT_RUN = "holds", "does not hold", "inconclusive", "not run"
VERDICTS = (HOLDS, FAILS, INCONCLUSIVE, NOT_RUN)

# --- the bootstrap and the tolerances ------------------------------------------------------------
BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 1993
CONFIDENCE = 0.95
FEW_REPLICATIONS = 5
SOLVED_MARGIN_PP = 2.0
STEPS_COMPARABLE = 0.10
FAR_BETTER_SOLVED_PP = 5.0
FAR_BETTER_STEPS_RATIO = 0.80
LEARN_EARLY = 20
LEARN_ABOUT_WORLDS = 40
LEARN_GAIN = 0.10
LEARN_TOLERANCE = 0.10
NO_LATER_GAIN = 0.10
COLLISION_SLACK = 0.1
SWITCH_SOLVED_PCT = 97.0

# one line of reason per constant (printed in the report's method section)
REASONS = {
    "BOOTSTRAP_RESAMPLES": "2000 resamples keep the Monte Carlo error of a 2.5% quantile well below the CI width",
    "BOOTSTRAP_SEED": "a fixed root seed (each comparison adds its label): two reports of the same results agree",
    "CONFIDENCE": "the level of the estimators' confidence intervals",
    "FEW_REPLICATIONS": "below this the bootstrap over replications is coarse (2 replications: 3 distinct resamples)",
    "SOLVED_MARGIN_PP": "'solves as many worlds' = at most 2 points fewer (1 world in 50; Table 2 spans 1.5 points)",
    "STEPS_COMPARABLE": "'comparable steps' = at most 10% more steps (Table 2: sins 68.9 vs static15 69.1)",
    "FAR_BETTER_SOLVED_PP": "'far better' in solved worlds = more than 5 points (Table 3: sins 100 vs staticH 82)",
    "FAR_BETTER_STEPS_RATIO": "'far better' in steps = at least 20% fewer (Table 2: 68.9 vs 108.5 steps, 36% fewer)",
    "LEARN_EARLY": "C6: the start of a learning curve = worlds 0-19 (a tenth of the paper's 200 worlds)",
    "LEARN_ABOUT_WORLDS": "C6: the paper's 'about 40 worlds' (section 3.4): the settled level is worlds 40 to the end",
    "LEARN_GAIN": "C6 'learns' = the median start world takes over 10% more steps than the median settled world",
    "LEARN_TOLERANCE": "C6 'within about 40 worlds' = worlds 40-119 at most 10% above 120-199 (no further gain)",
    "NO_LATER_GAIN": "C6 'no later gain' = 30-40 cases end (worlds 120-199) with at most 10% fewer steps than 10-20",
    "COLLISION_SLACK": "C12 'as good' in collisions = at most 10% more plus 0.1 per world (1 in 10 worlds): "
                       "a system with almost none is as good as one with none",
    "SWITCH_SOLVED_PCT": "'continued to solve 100%' = at least 97% (6 failures in 200 worlds)",
}

STATICS = ("static15", "static50", "staticH")
BASELINES = STATICS + ("random",)
SINS_POINT = re.compile(r"^(?P<name>.+)-mc(?P<mc>\d+)-ms(?P<ms>\d+)-ci(?P<ci>\d+)$")
SINS_NAME = "sins"  # the paper's SINS; other SINS-kind systems (sins_frozen) are controls, not grid points
FROZEN_NAME = "sins_frozen"


@dataclass(frozen=True)
class Comparison:
    """One bootstrap comparison and its verdict."""

    label: str
    statistic: str  # difference | ratio | mean | worlds
    estimate: float
    lo: float
    hi: float
    criterion: str
    verdict: str
    unit: str
    kind: str = "pp"  # how to print it: pp, ratio, pct, steps, worlds, n


@dataclass
class Claim:
    id: str
    text: str
    experiment: str
    quantity: str
    test: str
    verdict: str = NOT_RUN
    ours: str = ""
    note: str = ""
    comparisons: list = field(default_factory=list)


class NotRun(Exception):
    """The experiment or a system a claim needs is not in the results."""


# --- formatting --------------------------------------------------------------------------------

def _num(v: float, kind: str) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    if kind == "ratio":
        return f"{v:.3f}"
    if kind == "worlds":
        return f"{v:.0f}"
    if kind == "pp":
        return f"{v:+.2f}"
    if abs(v) >= 100:
        return f"{v:.1f}"
    return f"{v:.3f}" if abs(v) < 1 else f"{v:.2f}"


UNITS = {"pp": " pp", "ratio": "x", "pct": "%", "worlds": " worlds", "steps": " steps", "n": ""}


def describe(c: Comparison) -> str:
    """e.g. 'c15 solved, sins - static15: +0.50 pp [-1.00, +2.00]'."""
    u = UNITS.get(c.kind, "")
    return f"{c.label}: {_num(c.estimate, c.kind)}{u} [{_num(c.lo, c.kind)}, {_num(c.hi, c.kind)}]"


# --- data access -------------------------------------------------------------------------------

_ARRAYS: dict[int, dict] = {}


def _arrays(df: pd.DataFrame) -> dict:
    """The frame's key columns as numpy arrays and its rows per point, computed once per frame and
    dropped with it (claims and controls read the same frames hundreds of times; a frame is never
    changed in place once a claim has read it)."""
    key = id(df)
    got = _ARRAYS.get(key)
    if got is None or got["ref"]() is not df:
        got = {"ref": weakref.ref(df),
               "points": {k: np.asarray(v) for k, v in df.groupby("point", sort=False, observed=True).indices.items()},
               "sequence": df["sequence"].to_numpy(object), "replication": df["replication"].to_numpy(),
               "world_index": df["world_index"].to_numpy()}
        _ARRAYS[key] = got
        weakref.finalize(df, _ARRAYS.pop, key, None)
    return got


def _column(df: pd.DataFrame, column: str) -> np.ndarray:
    a = _arrays(df)
    key = "col:" + column
    if key not in a:
        a[key] = df[column].to_numpy(float)
    return a[key]


def world_matrix(df: pd.DataFrame, sequences, points, column: str, worlds=None) -> pd.DataFrame:
    """Replications x worlds of one per-world quantity, averaged over ``points``.

    Worlds are keyed by (sequence, world_index); ``solved`` becomes 0/100 so its
    mean is the percentage of worlds solved. ``worlds`` optionally keeps only
    world indices for which it returns True.
    """
    if isinstance(sequences, str):
        sequences = [sequences]
    if isinstance(points, str):
        points = [points]
    arrays = _arrays(df)
    col = _column(df, column)
    mats = []
    for p in points:
        idx = arrays["points"].get(p, np.zeros(0, dtype=np.int64))
        seq = arrays["sequence"][idx]
        idx = idx[np.isin(seq, list(sequences))]
        if len(idx) == 0:
            raise NotRun(f"no rows for {p} on {', '.join(sequences)}")
        if worlds is not None:
            idx = idx[np.asarray(worlds(pd.Series(arrays["world_index"][idx])), dtype=bool)]
        values = col[idx] * (100.0 if column == "solved" else 1.0)
        # the mean of each (replication, world) cell, by codes (a pivot table, without its cost)
        r_codes, r_uni = pd.factorize(arrays["replication"][idx], sort=True)
        # worlds in (sequence, world_index) order, by one integer key per world
        s_codes, s_uni = pd.factorize(arrays["sequence"][idx], sort=True)
        w = arrays["world_index"][idx].astype(np.int64)
        span = int(w.max()) + 1
        keys, c_codes = np.unique(s_codes.astype(np.int64) * span + w, return_inverse=True)
        columns = pd.MultiIndex.from_arrays([np.asarray(s_uni, dtype=object)[keys // span], keys % span],
                                            names=["sequence", "world_index"])
        ok = ~np.isnan(values)
        sums = np.zeros((len(r_uni), len(keys)))
        counts = np.zeros((len(r_uni), len(keys)))
        np.add.at(sums, (r_codes[ok], c_codes[ok]), values[ok])
        np.add.at(counts, (r_codes[ok], c_codes[ok]), 1.0)
        with np.errstate(invalid="ignore"):
            mean = np.where(counts > 0, sums / np.where(counts > 0, counts, 1.0), np.nan)
        mats.append(pd.DataFrame(mean, index=pd.Index(r_uni, name="replication"), columns=columns))
    return _mean_of_aligned(mats)


def _mean_of_aligned(mats: list[pd.DataFrame]) -> pd.DataFrame:
    """Mean of several replication x world matrices over their common cells."""
    if len(mats) == 1:
        return mats[0].dropna(axis=1, how="any")
    index = mats[0].index
    columns = mats[0].columns
    for m in mats[1:]:
        index = index.intersection(m.index)
        columns = columns.intersection(m.columns)
    arr = np.mean([m.loc[index, columns].to_numpy() for m in mats], axis=0)
    out = pd.DataFrame(arr, index=index, columns=columns).dropna(axis=1, how="any")
    return out


def _aligned(a: pd.DataFrame, b: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    index = a.index.intersection(b.index)
    columns = a.columns.intersection(b.columns)
    if len(index) == 0 or len(columns) == 0:
        raise NotRun("the two systems share no replication and world")
    return a.loc[index, columns].to_numpy(float), b.loc[index, columns].to_numpy(float)


def _rng(key: str) -> np.random.Generator:
    return np.random.default_rng([BOOTSTRAP_SEED, zlib.crc32(key.encode("utf-8"))])


def _stat(statistic: str, ma, mb):
    if statistic == "difference":
        return ma - mb
    if statistic == "ratio":
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(mb != 0, ma / np.where(mb != 0, mb, 1.0), np.nan)
    return ma


def paired_bootstrap(a: np.ndarray, b: np.ndarray | None, statistic: str, key: str):
    """(estimate, lo, hi, unit) of mean(a) - mean(b), mean(a) / mean(b) or mean(a).

    a and b are replications x worlds arrays over the same worlds. With two or
    more replications, replications are resampled; with one, worlds are.
    """
    a = np.asarray(a, dtype=float)
    b = a if b is None else np.asarray(b, dtype=float)
    n_rep, n_world = a.shape
    rng = _rng(key)
    if n_rep >= 2:
        ma, mb = a.mean(axis=1), b.mean(axis=1)
        idx = rng.integers(0, n_rep, size=(BOOTSTRAP_RESAMPLES, n_rep))
        ra, rb = ma[idx].mean(axis=1), mb[idx].mean(axis=1)
        unit = f"replications (n={n_rep})"
    else:
        idx = rng.integers(0, n_world, size=(BOOTSTRAP_RESAMPLES, n_world))
        ra, rb = a[0][idx].mean(axis=1), b[0][idx].mean(axis=1)
        unit = f"worlds (n={n_world}, 1 replication)"
    est = float(_stat(statistic, np.float64(a.mean()), np.float64(b.mean())))
    stats = _stat(statistic, ra, rb)
    q = (1.0 - CONFIDENCE) / 2.0
    if np.isnan(stats).any():
        return est, float("nan"), float("nan"), unit
    lo, hi = np.quantile(stats, [q, 1.0 - q])
    return est, float(lo), float(hi), unit


def above(lo: float, hi: float, margin: float) -> str:
    """holds if the CI is above margin, does not hold if it is at or below it."""
    if math.isnan(lo) or math.isnan(hi):
        return INCONCLUSIVE
    if lo > margin:
        return HOLDS
    if hi <= margin:
        return FAILS
    return INCONCLUSIVE


def below(lo: float, hi: float, margin: float) -> str:
    """holds if the CI is below margin, does not hold if it is at or above it."""
    if math.isnan(lo) or math.isnan(hi):
        return INCONCLUSIVE
    if hi < margin:
        return HOLDS
    if lo >= margin:
        return FAILS
    return INCONCLUSIVE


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


def compare(label: str, a: pd.DataFrame, b: pd.DataFrame | None, statistic: str, test: str, margin: float,
            kind: str) -> Comparison:
    """Bootstrap one statistic and test it against ``margin`` (test = 'above' or 'below')."""
    if b is None:
        x, _ = _aligned(a, a)
        y = None
    else:
        x, y = _aligned(a, b)
    est, lo, hi, unit = paired_bootstrap(x, y, statistic, label)
    verdict = (above if test == "above" else below)(lo, hi, margin)
    word = ">" if test == "above" else "<"
    bound = "lower" if test == "above" else "upper"
    criterion = f"CI {bound} bound {word} {margin:g}"
    return Comparison(label, statistic, est, lo, hi, criterion, verdict, unit, kind)


# --- the experiments' systems ------------------------------------------------------------------

def sins_points(df: pd.DataFrame) -> list[str]:
    """The SINS grid points of an experiment, ordered by (max_cases, max_size, control_interval)."""
    pts = [p for p in df["point"].unique() if SINS_POINT.match(str(p)) and
           SINS_POINT.match(str(p)).group("name") == SINS_NAME]
    return sorted(pts, key=lambda p: tuple(int(SINS_POINT.match(p).group(g)) for g in ("mc", "ms", "ci")))


def sins_grid(df: pd.DataFrame) -> dict:
    """point -> (max_cases, max_size, control_interval)."""
    return {p: tuple(int(SINS_POINT.match(p).group(g)) for g in ("mc", "ms", "ci")) for p in sins_points(df)}


def frozen_points(df: pd.DataFrame) -> list[str]:
    """The frozen learner's points (SINS with sins.learning=false, set 2's null control of learning)."""
    return sorted(p for p in df["point"].unique() if SINS_POINT.match(str(p)) and
                  SINS_POINT.match(str(p)).group("name") == FROZEN_NAME)


def _need(data: dict, experiment: str) -> pd.DataFrame:
    df = data.get(experiment)
    if df is None or len(df) == 0:
        raise NotRun(f"{experiment} has no results in this report")
    return df


def _need_points(df: pd.DataFrame, experiment: str, points) -> None:
    have = set(df["point"].unique())
    missing = [p for p in points if p not in have]
    if missing:
        raise NotRun(f"{experiment} lacks {', '.join(missing)}")


def _set1(data: dict) -> tuple[pd.DataFrame, str]:
    df = _need(data, "set1")
    pts = sins_points(df)
    if not pts:
        raise NotRun("set1 has no SINS point")
    _need_points(df, "set1", BASELINES)
    return df, pts[0]


def sequence_of(df: pd.DataFrame, clutter: float) -> str:
    """The sequence whose worlds all have this clutter (c15 / c50)."""
    for seq, g in sorted(df.groupby("sequence")):
        if np.allclose(g["clutter"].to_numpy(float), clutter):
            return str(seq)
    raise NotRun(f"no sequence at {clutter:.0%} clutter")


# --- the claims --------------------------------------------------------------------------------

def claim_c1(data: dict) -> list[Comparison]:
    """C1 (Table 2, section 3.3): at 15% SINS solves as many worlds as static15 with comparable steps."""
    df, sins = _set1(data)
    seq = sequence_of(df, 0.15)
    return [
        compare(f"{seq} solved, sins - static15", world_matrix(df, seq, sins, "solved"),
                world_matrix(df, seq, "static15", "solved"), "difference", "above", -SOLVED_MARGIN_PP, "pp"),
        compare(f"{seq} steps, sins / static15", world_matrix(df, seq, sins, "steps"),
                world_matrix(df, seq, "static15", "steps"), "ratio", "below", 1.0 + STEPS_COMPARABLE, "ratio"),
    ]


def claim_c2(data: dict) -> list[Comparison]:
    """C2 (Table 3): at 50% SINS solves as many worlds as static50 with fewer virtual collisions."""
    df, sins = _set1(data)
    seq = sequence_of(df, 0.5)
    return [
        compare(f"{seq} solved, sins - static50", world_matrix(df, seq, sins, "solved"),
                world_matrix(df, seq, "static50", "solved"), "difference", "above", -SOLVED_MARGIN_PP, "pp"),
        compare(f"{seq} virtual collisions, sins - static50", world_matrix(df, seq, sins, "virtual_collisions"),
                world_matrix(df, seq, "static50", "virtual_collisions"), "difference", "below", 0.0, "n"),
    ]


def claim_c3(data: dict) -> list[Comparison]:
    """C3 (Tables 2-3): SINS has the fewest virtual collisions of all five systems at both clutters."""
    df, sins = _set1(data)
    out = []
    for clutter in (0.15, 0.5):
        seq = sequence_of(df, clutter)
        mine = world_matrix(df, seq, sins, "virtual_collisions")
        for other in BASELINES:
            out.append(compare(f"{seq} virtual collisions, sins - {other}", mine,
                               world_matrix(df, seq, other, "virtual_collisions"), "difference", "below", 0.0, "n"))
    return out


def claim_c4(data: dict) -> list[Comparison]:
    """C4 (section 3.3): random solves more worlds than staticH but travels farther than SINS.

    Both set-1 sequences pooled (the paper states it for the experiments as a whole).
    """
    df, sins = _set1(data)
    seqs = [sequence_of(df, 0.15), sequence_of(df, 0.5)]
    both = "+".join(seqs)
    return [
        compare(f"{both} solved, random - staticH", world_matrix(df, seqs, "random", "solved"),
                world_matrix(df, seqs, "staticH", "solved"), "difference", "above", 0.0, "pp"),
        compare(f"{both} distance, random - sins", world_matrix(df, seqs, "random", "distance"),
                world_matrix(df, seqs, sins, "distance"), "difference", "above", 0.0, "n"),
    ]


def claim_c5(data: dict) -> list[Comparison]:
    """C5 (section 3.3): SINS, starting from staticH's parameters, does far better than staticH.

    At each clutter: solved more than 5 points higher, or steps at least 20% fewer.
    Returned as (per clutter) pairs; the verdict combines each pair with any_of.
    """
    df, sins = _set1(data)
    out = []
    for clutter in (0.15, 0.5):
        seq = sequence_of(df, clutter)
        out.append(compare(f"{seq} solved, sins - staticH", world_matrix(df, seq, sins, "solved"),
                           world_matrix(df, seq, "staticH", "solved"), "difference", "above", FAR_BETTER_SOLVED_PP,
                           "pp"))
        out.append(compare(f"{seq} steps, sins / staticH", world_matrix(df, seq, sins, "steps"),
                           world_matrix(df, seq, "staticH", "steps"), "ratio", "below", FAR_BETTER_STEPS_RATIO,
                           "ratio"))
    return out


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


def replication_compare(label: str, values, statistic: str, test: str, margin: float, kind: str) -> Comparison:
    """Bootstrap the mean over replications of a per-replication statistic of a learning curve and test it
    against margin. World order matters here, so worlds cannot be resampled: one replication is inconclusive."""
    v = np.asarray(values, dtype=float)
    n = len(v)
    est = float(v.mean())
    if n < 2:
        lo = hi = float("nan")
        unit = "needs >= 2 replications (world order cannot be resampled)"
    else:
        idx = _rng(label).integers(0, n, size=(BOOTSTRAP_RESAMPLES, n))
        q = (1.0 - CONFIDENCE) / 2.0
        lo, hi = (float(x) for x in np.quantile(v[idx].mean(axis=1), [q, 1.0 - q]))
        unit = f"replications (n={n})"
    verdict = (above if test == "above" else below)(lo, hi, margin)
    criterion = f"CI {'lower' if test == 'above' else 'upper'} bound {'>' if test == 'above' else '<'} {margin:g}"
    return Comparison(label, statistic, est, lo, hi, criterion, verdict, unit, kind)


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
    df = _need(data, "set2")
    fast, slow = c6_groups(df)
    out = []
    for clutter in (0.15, 0.5):
        seq = sequence_of(df, clutter)
        a, b = _aligned(world_matrix(df, seq, fast, "steps"), world_matrix(df, seq, slow, "steps"))
        out += [check_learns(f"{seq} 10-20 cases", a), check_settled(f"{seq} 10-20 cases", a),
                check_slower(seq, b, a), check_no_later_gain(seq, b, a)]
    return out


def claim_c7(data: dict) -> list[Comparison]:
    """C7 (set 2, Figs 7-8): max-size 5 is best at 15%, max-size 15 best at 50% (lowest average steps,
    averaged over max_cases): the target size has fewer steps than every other size."""
    df = _need(data, "set2")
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


def claim_c8(data: dict) -> list[Comparison]:
    """C8 (set 3, Fig 9): control-interval 4 is best and 8 worst in percentage of worlds solved."""
    df = _need(data, "set3")
    grid = sins_grid(df)
    by_ci = {g[2]: p for p, g in grid.items()}
    if 4 not in by_ci or 8 not in by_ci or len(by_ci) < 3:
        raise NotRun("set3 lacks control_interval 4, 8 or a third value")
    seq = sequence_of(df, 0.5)
    mats = {ci: world_matrix(df, seq, p, "solved") for ci, p in sorted(by_ci.items())}
    out = []
    for ci in sorted(mats):
        if ci != 4:
            out.append(compare(f"{seq} solved, ci4 - ci{ci}", mats[4], mats[ci], "difference", "above", 0.0, "pp"))
    for ci in sorted(mats):
        if ci not in (4, 8):
            out.append(compare(f"{seq} solved, ci8 - ci{ci}", mats[8], mats[ci], "difference", "below", 0.0, "pp"))
    return out


def switch_index(df: pd.DataFrame) -> int:
    """The first world index whose clutter differs from world 0's (set 4's switch)."""
    g = df.drop_duplicates("world_index").sort_values("world_index")
    first = float(g["clutter"].iloc[0])
    changed = g[~np.isclose(g["clutter"].to_numpy(float), first)]
    if changed.empty:
        raise NotRun("set4 has no clutter switch")
    return int(changed["world_index"].iloc[0])


def claim_c9(data: dict) -> list[Comparison]:
    """C9 (set 4, Fig 10): after the switch every SINS configuration keeps solving >= 97% of the worlds,
    as many as static15 before the switch and static50 after it."""
    df = _need(data, "set4")
    _need_points(df, "set4", ("static15", "static50"))
    pts = sins_points(df)
    if not pts:
        raise NotRun("set4 has no SINS point")
    seq = sorted(df["sequence"].unique())[0]
    sw = switch_index(df[df["sequence"] == seq])
    before = lambda w: w < sw  # noqa: E731
    after = lambda w: w >= sw  # noqa: E731
    s15 = world_matrix(df, seq, "static15", "solved", before)
    s50 = world_matrix(df, seq, "static50", "solved", after)
    out = []
    for p in pts:
        mine_after = world_matrix(df, seq, p, "solved", after)
        out.append(compare(f"{p} solved after world {sw}", mine_after, None, "mean", "above", SWITCH_SOLVED_PCT,
                           "pct"))
        out.append(compare(f"{p} - static15 solved before world {sw}", world_matrix(df, seq, p, "solved", before),
                           s15, "difference", "above", -SOLVED_MARGIN_PP, "pp"))
        out.append(compare(f"{p} - static50 solved after world {sw}", mine_after, s50, "difference", "above",
                           -SOLVED_MARGIN_PP, "pp"))
    return out


def claim_c10(data: dict) -> list[Comparison]:
    """C10 (Tables 2-3, section 3.3): SINS takes more time per world than each static system."""
    df, sins = _set1(data)
    out = []
    for clutter in (0.15, 0.5):
        seq = sequence_of(df, clutter)
        mine = world_matrix(df, seq, sins, "time_ms")
        for other in STATICS:
            out.append(compare(f"{seq} time, sins / {other}", mine, world_matrix(df, seq, other, "time_ms"), "ratio",
                               "above", 1.0, "ratio"))
    return out


def claim_c11(data: dict) -> list[Comparison]:
    """C11 (section 3.3): SINS does better than random (its consistent changes beat random ones).

    At each clutter: SINS solves as many worlds as random (CI lower bound > -2 pp) and
    either takes fewer steps (ratio CI upper bound < 1) or has fewer virtual collisions
    (difference CI upper bound < 0). Returned as (per clutter) triples.
    """
    df, sins = _set1(data)
    out = []
    for clutter in (0.15, 0.5):
        seq = sequence_of(df, clutter)
        out += [compare(f"{seq} solved, sins - random", world_matrix(df, seq, sins, "solved"),
                        world_matrix(df, seq, "random", "solved"), "difference", "above", -SOLVED_MARGIN_PP, "pp"),
                compare(f"{seq} steps, sins / random", world_matrix(df, seq, sins, "steps"),
                        world_matrix(df, seq, "random", "steps"), "ratio", "below", 1.0, "ratio"),
                compare(f"{seq} virtual collisions, sins - random", world_matrix(df, seq, sins, "virtual_collisions"),
                        world_matrix(df, seq, "random", "virtual_collisions"), "difference", "below", 0.0, "n")]
    return out


def _c11_verdict(verdicts) -> str:
    v = list(verdicts)
    return all_of(all_of([v[i], any_of(v[i + 1:i + 3])]) for i in range(0, len(v), 3))


# C12's six estimators (section 3.1) as per-world columns; the "as good or better" test of each
C12_ESTIMATORS = (("percent solved", "solved"), ("steps", "steps"), ("distance", "distance"),
                  ("actual/optimal distance", "actual_optimal_ratio"), ("virtual collisions", "virtual_collisions"),
                  ("time", "time_ms"))
C12_AT_LEAST = 5
C12_GROUP = 2 * len(BASELINES)  # comparisons per estimator: two clutters x four other systems


def as_good(seq: str, name: str, column: str, other: str, mine: pd.DataFrame, theirs: pd.DataFrame) -> Comparison:
    """SINS as good as or better than another system in one estimator, with the file's tolerances:
    solved at most 2 points fewer; collisions at most 10% more plus 0.1 per world; every other
    estimator (lower is better) a ratio at most 1.1."""
    if column == "solved":
        return compare(f"{seq} {name}, sins - {other}", mine, theirs, "difference", "above", -SOLVED_MARGIN_PP, "pp")
    if column == "virtual_collisions":
        return compare(f"{seq} {name}, sins - {1 + STEPS_COMPARABLE:g} x {other}", mine,
                       theirs * (1.0 + STEPS_COMPARABLE), "difference", "below", COLLISION_SLACK, "n")
    return compare(f"{seq} {name}, sins / {other}", mine, theirs, "ratio", "below", 1.0 + STEPS_COMPARABLE, "ratio")


def claim_c12(data: dict) -> list[Comparison]:
    """C12 (section 3.2, Fig 6): SINS performs as well as or better than the other systems in five of the
    six estimators: an estimator counts when SINS is as good as every other system at both clutters.
    Returned in estimator order, C12_GROUP comparisons per estimator."""
    df, sins = _set1(data)
    out = []
    for name, column in C12_ESTIMATORS:
        for clutter in (0.15, 0.5):
            seq = sequence_of(df, clutter)
            mine = world_matrix(df, seq, sins, column)
            for other in BASELINES:
                out.append(as_good(seq, name, column, other, mine, world_matrix(df, seq, other, column)))
    return out


def c12_estimator_verdicts(verdicts) -> list[str]:
    """One verdict per estimator (all of its comparisons)."""
    v = list(verdicts)
    return [all_of(v[i:i + C12_GROUP]) for i in range(0, len(v), C12_GROUP)]


def _c12_verdict(verdicts) -> str:
    per = c12_estimator_verdicts(verdicts)
    if sum(x == HOLDS for x in per) >= C12_AT_LEAST:
        return HOLDS
    if sum(x == FAILS for x in per) > len(per) - C12_AT_LEAST:
        return FAILS
    return INCONCLUSIVE


def _c5_verdict(parts: list[Comparison]) -> str:
    return all_of(any_of(parts[i:i + 2]) for i in range(0, len(parts), 2))


# id, experiment, claim text, quantity, test, function, how to combine the comparisons
CLAIMS = (
    ("C1", "set1", "At 15% clutter SINS solves as many worlds as static15 with comparable steps.",
     "percent solved (difference), average steps (ratio), c15",
     f"solved: CI lower bound > -{SOLVED_MARGIN_PP:g} pp; steps: ratio CI upper bound < {1 + STEPS_COMPARABLE:g}",
     claim_c1, all_of),
    ("C2", "set1", "At 50% clutter SINS solves as many worlds as static50 with fewer virtual collisions.",
     "percent solved, virtual collisions (differences), c50",
     f"solved: CI lower bound > -{SOLVED_MARGIN_PP:g} pp; collisions: CI upper bound < 0",
     claim_c2, all_of),
    ("C3", "set1", "SINS has the fewest virtual collisions of all systems at both clutters.",
     "virtual collisions, sins minus each baseline, c15 and c50",
     "every difference: CI upper bound < 0", claim_c3, all_of),
    ("C4", "set1", "Random solves more worlds than staticH but travels farther than SINS.",
     "percent solved (random - staticH), distance (random - sins), both clutters pooled",
     "both differences: CI lower bound > 0", claim_c4, all_of),
    ("C5", "set1", "SINS, starting from staticH's parameters, does far better than staticH.",
     "percent solved (difference), average steps (ratio), per clutter",
     f"per clutter: solved CI lower bound > {FAR_BETTER_SOLVED_PP:g} pp or steps ratio CI upper bound < "
     f"{FAR_BETTER_STEPS_RATIO:g}; both clutters", claim_c5, _c5_verdict),
    ("C6", "set2", "With 10-20 cases SINS learns within about 40 worlds; 30-40 cases learn slower with no later "
     "gain.",
     f"ratios of median steps per replication: start (worlds 0-{LEARN_EARLY - 1}) / settled (world "
     f"{LEARN_ABOUT_WORLDS} on); worlds {LEARN_ABOUT_WORLDS}-119 / 120-199; excess of the first "
     f"{LEARN_ABOUT_WORLDS} worlds and final level, (30-40) / (10-20) cases",
     f"10-20 cases learn: CI lower bound > {1 + LEARN_GAIN:g}; settled: CI upper bound < {1 + LEARN_TOLERANCE:g}; "
     f"30-40 slower: CI lower bound > 1; final level ratio CI lower bound > {1 - NO_LATER_GAIN:g}; both clutters",
     claim_c6, all_of),
    ("C7", "set2", "Max-size 5 is best at 15% clutter, max-size 15 best at 50%.",
     "average steps per max_size (averaged over max_cases), target minus each other size",
     "every difference: CI upper bound < 0", claim_c7, all_of),
    ("C8", "set3", "Control-interval 4 is best and 8 worst in percentage of worlds solved.",
     "percent solved, ci4 minus each other ci, ci8 minus each other ci, c50",
     "ci4 differences: CI lower bound > 0; ci8 differences: CI upper bound < 0", claim_c8, all_of),
    ("C9", "set4", "After the switch to 50% clutter SINS keeps solving ~100% of the worlds, like static15 before "
     "and static50 after.",
     "percent solved of each SINS config after the switch; difference to static15 before and static50 after",
     f"after: CI lower bound > {SWITCH_SOLVED_PCT:g}%; differences: CI lower bound > -{SOLVED_MARGIN_PP:g} pp",
     claim_c9, all_of),
    ("C10", "set1", "SINS costs more time per world than the static systems.",
     "average time per world, sins / each static system, c15 and c50",
     "every ratio: CI lower bound > 1", claim_c10, all_of),
    ("C11", "set1", "SINS does better than the random system (consistent changes beat random ones).",
     "percent solved (difference), steps (ratio), virtual collisions (difference), sins vs random, per clutter",
     f"per clutter: solved CI lower bound > -{SOLVED_MARGIN_PP:g} pp and (steps ratio CI upper bound < 1 or "
     "collisions CI upper bound < 0); both clutters", claim_c11, _c11_verdict),
    ("C12", "set1", "SINS performs as well as or better than the other systems in five of the six estimators.",
     "each estimator, sins vs each other system, c15 and c50",
     f"an estimator counts when every comparison holds: solved CI lower bound > -{SOLVED_MARGIN_PP:g} pp; "
     f"collisions sins - {1 + STEPS_COMPARABLE:g} x other CI upper bound < {COLLISION_SLACK:g}; other estimators "
     f"ratio CI upper bound < {1 + STEPS_COMPARABLE:g}; holds when at least {C12_AT_LEAST} of 6 count",
     claim_c12, _c12_verdict),
)


def evaluate_claim(cid: str, data: dict) -> Claim:
    """One claim (by id), tested on ``data``."""
    for entry in CLAIMS:
        if entry[0] == cid:
            return _evaluate(entry, data)
    raise KeyError(cid)


def _evaluate(entry, data: dict) -> Claim:
    cid, exp, text, quantity, test, fn, combine = entry
    claim = Claim(cid, text, exp, quantity, test)
    try:
        parts = fn(data)
    except NotRun as exc:
        claim.verdict = NOT_RUN
        claim.note = str(exc)
        return claim
    claim.comparisons = parts
    claim.verdict = combine([c.verdict for c in parts])
    claim.ours = "; ".join(describe(c) for c in parts)
    units = sorted({c.unit for c in parts})
    claim.note = "bootstrap over " + ", ".join(units)
    if cid == "C12":
        per = c12_estimator_verdicts([c.verdict for c in parts])
        claim.note += "; per estimator: " + ", ".join(f"{n} {v}" for (n, _), v in zip(C12_ESTIMATORS, per))
    if cid == "C7":
        notes = []
        for clutter in (0.15, 0.5):
            seq = sequence_of(data["set2"], clutter)
            best, _ = best_max_size(data["set2"], seq)
            notes.append(f"{seq}: lowest steps at ms{best}")
        claim.note += "; " + ", ".join(notes)
    return claim


def evaluate(data: dict) -> list[Claim]:
    """Every claim, tested on ``data`` (experiment name -> result rows; missing or empty = not run)."""
    return [_evaluate(entry, data) for entry in CLAIMS]


def verdict_counts(claims: list[Claim]) -> dict:
    return {v: sum(1 for c in claims if c.verdict == v) for v in VERDICTS}
