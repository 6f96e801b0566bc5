"""Controls of the claim tests: each claim's test applied where its true verdict is known by construction.

A statistical test is itself tested: before a claim's test decides anything, it must
give the known answer on controls. Every control is built from the real result rows
by substitution or relabelling (a system's rows replaced by a copy of another
system's rows, or by the same rows with a known change), so the controls run on
every report, on the very worlds and noise the claims are tested on. The tests are
the claim tests themselves (``sins_cli.analysis.claims`` and its families, the single home of
the tests); this module only
builds the data and compares the verdict with the expected one.

Expected values: ``holds``, ``does not hold``, or ``not holds`` (does not hold or
inconclusive: the test must not say "holds"). A control whose rows are missing is
``not run``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from sins_cli.analysis import claims as C
from sins_cli.analysis import worlds as W
from sins_cli.analysis.claims_set1 import c10_rows
from sins_cli.analysis.claims_set2 import c6_groups, c6_reference
from sins_cli.analysis.verdicts import FAILS, HOLDS, INCONCLUSIVE, NOT_RUN, all_of

NOT_HOLDS = "not holds"
DETECT_AT_LEAST = 0.90  # D64: a 3-SE shift is detected in at least 90% of redrawn replications
FALSE_AT_MOST = 0.075   # D64 (D56's bound): a zero shift says holds in at most 7.5% of them
EXPECTED = (HOLDS, FAILS, NOT_HOLDS)


@dataclass
class Control:
    claim: str
    control: str
    expected: str
    verdict: str = NOT_RUN
    shift_se: float = float("nan")        # noisy shifted controls (D63): the shift, in standard errors
    detection_rate: float = float("nan")  # and the share of redrawn replications whose test says holds (D64)
    gated: bool = True                    # whether the rate must meet its bound (D64), or is only reported

    @property
    def passed(self) -> str:
        if self.verdict == NOT_RUN:
            return "not run"
        ok = (self.verdict in (FAILS, INCONCLUSIVE)) if self.expected == NOT_HOLDS else \
            self.verdict == self.expected
        if self.gated and self.detection_rate == self.detection_rate:  # a gated rate must meet its bound (D64)
            ok = ok and (self.detection_rate >= DETECT_AT_LEAST if self.expected == HOLDS else
                         self.detection_rate <= FALSE_AT_MOST)
        return "yes" if ok else "no"


# --- substitutions -----------------------------------------------------------------------------------

def _rows(df: pd.DataFrame, point: str) -> pd.DataFrame:
    rows = df.iloc[W.point_rows(df, point)]  # what df[df["point"] == point] selects, by the frame's row index
    if rows.empty:
        raise W.NotRun(f"no rows for {point}")
    return rows


def replace(df: pd.DataFrame, target: str, rows: pd.DataFrame) -> pd.DataFrame:
    """df with target's rows replaced by ``rows`` relabelled as target (its system name kept)."""
    return replace_all(df, {target: rows})


def replace_all(df: pd.DataFrame, new: dict) -> pd.DataFrame:
    """df with each target point's rows replaced by new[target] relabelled as it (its system name kept),
    in one copy of the frame."""
    keep = np.ones(len(df), dtype=bool)
    keep[W.point_rows(df, list(new))] = False
    parts = [df[keep]]
    for target, rows in new.items():
        rows = rows.assign(point=target)
        if "system" in df.columns:
            own = W.point_rows(df, target)
            rows["system"] = df["system"].iat[int(own[0])] if len(own) else target
        parts.append(rows)
    return pd.concat(parts, ignore_index=True)


def scale(column: str, factor: float):
    return lambda r: r.assign(**{column: r[column].astype(float) * factor})


def add(column: str, value: float):
    return lambda r: r.assign(**{column: r[column].astype(float) + value})


def setv(column: str, value):
    return lambda r: r.assign(**{column: value})


def fail_every(n: int, after: int = 0):
    """Worlds with index >= after and index % n == 0 become unsolved."""
    return lambda r: r.assign(solved=r["solved"].astype(bool) & ~((r["world_index"] >= after)
                                                                  & (r["world_index"] % n == 0)))


def chain(*fns):
    def f(r):
        for fn in fns:
            r = fn(r)
        return r
    return f


def copy_to(df: pd.DataFrame, targets, source: str, fn=None) -> pd.DataFrame:
    """Every target point := the source point's rows (transformed by fn)."""
    src = _rows(df, source)
    src = fn(src) if fn else src
    return replace_all(df, {t: src for t in ([targets] if isinstance(targets, str) else targets)})


def _with(data: dict, role: str, df: pd.DataFrame) -> dict:
    out = dict(data)
    out[role] = df
    return out


# --- verdicts --------------------------------------------------------------------------------------------

def claim_verdict(cid: str):
    return lambda claim: claim.verdict


def part_verdict(cid: str, *words):
    """The verdict of the claim's comparisons whose label contains every word (all of them must hold)."""
    def f(claim):
        if claim.verdict == NOT_RUN:
            return NOT_RUN
        parts = [c.verdict for c in claim.comparisons if all(w in c.label for w in words)]
        return all_of(parts) if parts else NOT_RUN
    return f


# --- the controls ---------------------------------------------------------------------------------------

def _sins1(fn):
    """set 1 with its SINS point := fn(set-1 rows)."""
    def build(data):
        df, sins = W.set1(data)
        return _with(data, "set1", fn(df, sins))
    return build


def _every_baseline(df: pd.DataFrame, fn) -> pd.DataFrame:
    for b in W.BASELINES:
        df = copy_to(df, b, b, fn)
    return df


def _every_system_static15(extra=None):
    def build(data):
        df, sins = W.set1(data)
        df = copy_to(df, [p for p in W.BASELINES if p != "static15"], "static15")
        return _with(data, "set1", copy_to(df, sins, "static15", extra))
    return build


def _c10(fn):
    """C10's rows (the timing run's, else set 1's: ``claims_set1.c10_rows``) with fn(rows, sins, column)."""
    def build(data):
        role, df, sins, column = c10_rows(data)
        return _with(data, role, fn(df, sins, column))
    return build


def _time_twice_slowest(df, sins, column):
    """SINS := static15's rows with time 2 x the slowest static system's on each world (every repeat)."""
    keys = ["sequence", "replication", "world_index"]
    slowest = pd.concat([_rows(df, s)[keys + [column]] for s in W.STATICS]).groupby(keys)[column].max()
    src = _rows(df, "static15").copy()
    src[column] = 2.0 * slowest.reindex(pd.MultiIndex.from_frame(src[keys])).to_numpy()
    return replace(df, sins, src)


def _c6(fn):
    def build(data):
        df = W.need(data, "set2")
        fast, slow = c6_groups(df)
        return _with(data, "set2", fn(df, fast, slow))
    return build


# C6's known learners (D62): staticH's rows (the frozen learner's parameters, D38) with steps x m(world)
LEARNED = 0.7  # the settled level: 30% fewer steps than staticH, a gain of 1 / 0.7 = 1.43 over it
LEARNERS = {
    "settles at world 2": lambda w, n: np.where(w < 2, 1.0, LEARNED),
    "settles at world 30": lambda w, n: np.where(w < 30, 1.0, LEARNED),
    "never learns": lambda w, n: np.ones_like(w),
    "keeps improving to the last world": lambda w, n: 1.0 - 0.5 * w / np.maximum(n - 1, 1),
}


def learner(rows: pd.DataFrame, name: str) -> pd.DataFrame:
    """A known learning curve built on real rows: their steps x m(world index within its sequence)."""
    w = rows["world_index"].to_numpy(float)
    n = rows.groupby("sequence")["world_index"].transform("max").to_numpy(float) + 1
    return rows.assign(steps=rows["steps"].astype(float) * LEARNERS[name](w, n))


def _c6_pair(fast_name: str, slow_name: str):
    """10-20 cases := a known learner on staticH's rows, 30-40 cases := another, against the frozen learner (the
    learner that forgets is left out: D140, the windows and the rule are what these controls check)."""
    def f(df, fast, slow):
        base = _rows(df, "staticH")
        rows = {k: learner(base, k) for k in {fast_name, slow_name}}
        df = df[~df["point"].isin(W.forget_points(df))]
        return replace_all(df, {**{p: rows[fast_name] for p in fast}, **{p: rows[slow_name] for p in slow}})
    return _c6(f)


# C6's parts (label words) and the known learner pairings: (10-20, 30-40) -> expected per part
C6_PARTS = (("learns", ("10-20 cases learns",)), ("settled by world 40", ("settled by world",)),
            ("30-40 learn slower", ("learn slower",)), ("no later gain", ("no later gain",)))
C6_PAIRS = (
    ("settles at world 2", "settles at world 30", (HOLDS, HOLDS, HOLDS, HOLDS)),
    ("settles at world 30", "settles at world 2", (HOLDS, HOLDS, FAILS, HOLDS)),
    ("never learns", "never learns", (FAILS, HOLDS, FAILS, HOLDS)),
    ("keeps improving to the last world", "settles at world 2", (HOLDS, FAILS, FAILS, HOLDS)),
    ("settles at world 2", "keeps improving to the last world", (HOLDS, HOLDS, HOLDS, FAILS)),
)


def _c6_controls():
    out = []
    for fast_name, slow_name, expected in C6_PAIRS:
        build = _c6_pair(fast_name, slow_name)
        for (part, words), exp in zip(C6_PARTS, expected):
            out.append(("C6", f"{part}: 10-20 cases {fast_name}, 30-40 cases {slow_name} (staticH's rows x a known "
                        "curve)", exp, build, part_verdict("C6", *words)))
    return tuple(out)


def _c7(target_factor=None):
    """Every max-size := the rows of the smallest max-size (same max_cases); optionally the target size
    (5 at 15%, 15 at 50%) then takes target_factor x the steps."""
    def build(data):
        df = W.need(data, "set2")
        grid = W.sins_grid(df)
        smallest = min(g[1] for g in grid.values())
        df = replace_all(df, {p: _rows(df, next(q for q, g in grid.items() if g == (mc, smallest, ci)))
                              for p, (mc, ms, ci) in grid.items() if ms != smallest})
        if target_factor is not None:
            for clutter, target in ((0.15, 5), (0.5, 15)):
                seq = W.sequence_of(df, clutter)
                sel = df["point"].isin([p for p, g in grid.items() if g[1] == target]) & (df["sequence"] == seq)
                df = df.assign(steps=df["steps"].astype(float))
                df.loc[sel, "steps"] = df.loc[sel, "steps"].astype(float) * target_factor
        return _with(data, "set2", df)
    return build


def _c8(separate: bool):
    """Every control interval := ci4's rows; separate: all solved, then ci2 and ci6 fail every 10th world
    and ci8 every 5th."""
    def build(data):
        df = W.need(data, "set3")
        by_ci = {g[2]: p for p, g in W.sins_grid(df).items()}
        if 4 not in by_ci:
            raise W.NotRun("set3 lacks control_interval 4")
        src = _rows(df, by_ci[4])
        for ci, p in by_ci.items():
            if not separate:
                fn = None
            elif ci == 4:
                fn = setv("solved", True)
            else:
                fn = chain(setv("solved", True), fail_every(5 if ci == 8 else 10))
            df = replace(df, p, fn(src) if fn else src)
        return _with(data, "set3", df)
    return build


def _c9(fn):
    def build(data):
        df = W.need(data, "set4")
        sw = W.switch_index(df[df["sequence"] == sorted(df["sequence"].unique())[0]])
        return _with(data, "set4", copy_to(df, W.sins_points(df), "static50", fn(sw)))
    return build


# claim, control, expected, build(data) -> data, verdict(data)
CONTROLS = (
    ("C1", "sins := static15 (a system against itself)", HOLDS,
     _sins1(lambda df, s: copy_to(df, s, "static15")), claim_verdict("C1")),
    ("C1", "sins := static15 with 1.2x steps", FAILS,
     _sins1(lambda df, s: copy_to(df, s, "static15", scale("steps", 1.2))), claim_verdict("C1")),
    ("C2", "sins := static50 (same collisions)", FAILS,
     _sins1(lambda df, s: copy_to(df, s, "static50")), claim_verdict("C2")),
    ("C2", "sins := static50; static50 := itself + 1 collision per world", HOLDS,
     _sins1(lambda df, s: copy_to(copy_to(df, s, "static50"), "static50", "static50",
                                  add("virtual_collisions", 1))), claim_verdict("C2")),
    ("C3", "sins := static15 + 1 collision per world", FAILS,
     _sins1(lambda df, s: copy_to(df, s, "static15", add("virtual_collisions", 1))), claim_verdict("C3")),
    ("C3", "sins := staticH", FAILS, _sins1(lambda df, s: copy_to(df, s, "staticH")), claim_verdict("C3")),
    ("C3", "sins := static15 with no collisions; every baseline + 1 collision per world", HOLDS,
     _sins1(lambda df, s: copy_to(_every_baseline(df, add("virtual_collisions", 1)), s, "static15",
                                  setv("virtual_collisions", 0))), claim_verdict("C3")),
    ("C4", "random := staticH", FAILS, _sins1(lambda df, s: copy_to(df, "random", "staticH")),
     claim_verdict("C4")),
    ("C4", "sins := random", FAILS, _sins1(lambda df, s: copy_to(df, s, "random")), claim_verdict("C4")),
    ("C4", "sins := staticH; random := staticH with every world solved and 1.2x distance", HOLDS,
     _sins1(lambda df, s: copy_to(copy_to(df, s, "staticH"), "random", "staticH",
                                  chain(setv("solved", True), scale("distance", 1.2)))), claim_verdict("C4")),
    ("C5", "sins := staticH", FAILS, _sins1(lambda df, s: copy_to(df, s, "staticH")), claim_verdict("C5")),
    ("C5", "sins := staticH with 0.5x steps", HOLDS,
     _sins1(lambda df, s: copy_to(df, s, "staticH", scale("steps", 0.5))), claim_verdict("C5")),
    ("C6", "learns, 10-20 cases := C6's reference (its gain is exactly 1)", FAILS,
     _c6(lambda df, f, s: copy_to(df, f, c6_reference(df))), part_verdict("C6", "learns")),
    ("C7", "every max-size := the smallest max-size's rows", FAILS, _c7(), claim_verdict("C7")),
    ("C7", "every max-size := the smallest's rows; the target size with 0.8x steps", HOLDS, _c7(0.8),
     claim_verdict("C7")),
    ("C8", "every control interval := ci4's rows", FAILS, _c8(False), claim_verdict("C8")),
    ("C8", "every ci := ci4's rows all solved; ci2, ci6 fail every 10th world, ci8 every 5th", HOLDS, _c8(True),
     claim_verdict("C8")),
    ("C9", "every sins config := static50, failing every 10th world after the switch", FAILS,
     _c9(lambda sw: fail_every(10, sw)), claim_verdict("C9")),
    ("C9", "every sins config := static50 with every world solved", HOLDS,
     _c9(lambda sw: setv("solved", True)), claim_verdict("C9")),
    ("C10", "sins := static15", FAILS, _c10(lambda df, s, col: copy_to(df, s, "static15")), claim_verdict("C10")),
    ("C10", "sins := static15 with time 2x the slowest static's on each world", HOLDS, _c10(_time_twice_slowest),
     claim_verdict("C10")),
    ("C11", "sins := random", FAILS, _sins1(lambda df, s: copy_to(df, s, "random")), claim_verdict("C11")),
    ("C11", "sins := random with 0.8x steps", HOLDS,
     _sins1(lambda df, s: copy_to(df, s, "random", scale("steps", 0.8))), claim_verdict("C11")),
    ("C12", "every system := static15 (all six estimators equal)", HOLDS, _every_system_static15(),
     claim_verdict("C12")),
    ("C12", "every system := static15; sins with 1.5x time (five of six)", HOLDS,
     _every_system_static15(scale("time_ms", 1.5)), claim_verdict("C12")),
    ("C12", "every system := static15; sins with 1.5x steps and distance (four of six)", FAILS,
     _every_system_static15(chain(scale("steps", 1.5), scale("distance", 1.5))), claim_verdict("C12")),
) + _c6_controls()


def run_controls(data: dict, claims=None, method: str = "percentile", evaluated=None) -> list[Control]:
    """Every control (or those of the given claim ids), on ``data`` (role -> result rows, as for
    ``claims.evaluate``), the verdicts from ``method``'s intervals; then the noisy shifted controls
    (``controls_noisy``; ``evaluated``: the claims already tested on ``data`` with ``method``, by id).
    Each built data set is tested once, however many of its parts are read."""
    from sins_cli.analysis import controls_noisy

    data = {role: plain(df, role) for role, df in data.items()}
    out, built, tested = [], {}, {}
    for cid, text, expected, build, verdict in CONTROLS:
        if claims is not None and cid not in claims:
            continue
        c = Control(cid, text, expected)
        try:
            if id(build) not in built:
                built[id(build)] = build(data)
            got = built[id(build)]
            key = (id(build), cid)
            if key not in tested:
                tested[key] = C.evaluate_claim(cid, got, method)
            c.verdict = verdict(tested[key])
        except W.NotRun:
            c.verdict = NOT_RUN
        out.append(c)
    return out + controls_noisy.shifted_controls(data, claims, method, evaluated)


# the columns the claims of sets 1-4 read (the controls copy only these)
READ = ("experiment", "system", "point", "sequence", "replication", "clutter", "world_index", "solved", "steps",
        "distance", "actual_optimal_ratio", "virtual_collisions", "time_ms", "max_cases", "max_size",
        "control_interval")


def plain(df: pd.DataFrame, role: str = "") -> pd.DataFrame:
    """The same rows, sets 1-4 cut to the columns their claims read, text columns as plain objects: the
    controls copy and re-read a frame hundreds of times, and Arrow-backed text makes that many times slower."""
    if df is None:
        return df
    if role in ("set1", "set2", "set3", "set4"):
        df = df[[c for c in df.columns if c in READ]]
    text = [c for c in df.columns if isinstance(df[c].dtype, pd.StringDtype)]
    return df.astype({c: object for c in text}) if text else df


COLUMNS = ["claim", "control", "expected", "verdict", "passed", "shift_se", "detection_rate"]


def table(controls: list[Control]) -> pd.DataFrame:
    return pd.DataFrame([{"claim": c.claim, "control": c.control, "expected": c.expected, "verdict": c.verdict,
                          "passed": c.passed, "shift_se": c.shift_se, "detection_rate": c.detection_rate}
                         for c in controls], columns=COLUMNS)


def summary(controls: list[Control]) -> str:
    """Which claims' tests passed all their controls, which failed one, which were not run; then the
    pooled detection rates of the shifted controls (D64)."""
    pool = [c for c in controls if c.claim == "pooled"]
    controls = [c for c in controls if c.claim != "pooled"]
    ids = [c.claim for c in controls]
    order = list(dict.fromkeys(ids))
    failed = [k for k in order if any(c.passed == "no" for c in controls if c.claim == k)]
    unrun = [k for k in order if k not in failed and any(c.passed == "not run" for c in controls if c.claim == k)]
    passed = [k for k in order if k not in failed and k not in unrun]
    text = f"The tests of {', '.join(passed) or 'no claim'} passed all their controls"
    text += f"; {', '.join(failed)} failed at least one" if failed else "; none failed a control"
    if unrun:
        text += f"; {', '.join(unrun)} had controls that could not run (missing results, or no noise to size a shift)"
    text += "."
    for c in pool:
        bound = f"at least {DETECT_AT_LEAST:.0%}" if c.expected == HOLDS else f"at most {FALSE_AT_MOST:.1%}"
        text += (f" Shifted {c.shift_se:+g} SE from their margins, the tests said holds in {c.detection_rate:.1%} of "
                 "redrawn replication sets" + (f" (bound: {bound}; {'met' if c.passed == 'yes' else 'not met'})."
                                               if c.gated else " (reported, no bound: D64)."))
    return text
