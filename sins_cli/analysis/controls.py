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
from sins_cli.analysis.claims_set2 import c6_groups
from sins_cli.analysis.tolerances import LEARN_EARLY
from sins_cli.analysis.verdicts import FAILS, HOLDS, INCONCLUSIVE, NOT_RUN, all_of

NOT_HOLDS = "not holds"
EXPECTED = (HOLDS, FAILS, NOT_HOLDS)


@dataclass
class Control:
    claim: str
    control: str
    expected: str
    verdict: str = NOT_RUN

    @property
    def passed(self) -> str:
        if self.verdict == NOT_RUN:
            return "not run"
        ok = (self.verdict in (FAILS, INCONCLUSIVE)) if self.expected == NOT_HOLDS else \
            self.verdict == self.expected
        return "yes" if ok else "no"


# --- substitutions -----------------------------------------------------------------------------------

def _rows(df: pd.DataFrame, point: str) -> pd.DataFrame:
    rows = df[df["point"] == point]
    if rows.empty:
        raise W.NotRun(f"no rows for {point}")
    return rows


def replace(df: pd.DataFrame, target: str, rows: pd.DataFrame) -> pd.DataFrame:
    """df with target's rows replaced by ``rows`` relabelled as target (its system name kept)."""
    rows = rows.copy()
    rows["point"] = target
    if "system" in df.columns:
        own = df.loc[df["point"] == target, "system"]
        rows["system"] = own.iloc[0] if len(own) else target
    return pd.concat([df[df["point"] != target], rows], ignore_index=True)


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
    for t in ([targets] if isinstance(targets, str) else targets):
        df = replace(df, t, fn(src) if fn else src)
    return df


def _with(data: dict, role: str, df: pd.DataFrame) -> dict:
    out = dict(data)
    out[role] = df
    return out


# --- verdicts --------------------------------------------------------------------------------------------

def claim_verdict(cid: str):
    return lambda data: C.evaluate_claim(cid, data).verdict


def part_verdict(cid: str, *words):
    """The verdict of the claim's comparisons whose label contains every word (all of them must hold)."""
    def f(data):
        claim = C.evaluate_claim(cid, data)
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


def _set1_time_twice_slowest(data):
    """SINS := static15's rows with time 2 x the slowest static system's on each world."""
    df, sins = W.set1(data)
    keys = ["sequence", "replication", "world_index"]
    slowest = pd.concat([_rows(df, s)[keys + ["time_ms"]] for s in W.STATICS]).groupby(keys)["time_ms"].max()
    src = _rows(df, "static15").copy()
    src["time_ms"] = 2.0 * slowest.reindex(pd.MultiIndex.from_frame(src[keys])).to_numpy()
    return _with(data, "set1", replace(df, sins, src))


def _c6(fn):
    def build(data):
        df = W.need(data, "set2")
        fast, slow = c6_groups(df)
        return _with(data, "set2", fn(df, fast, slow))
    return build


def _spliced(df, fast, slow):
    """A known learner: staticH's rows for worlds 0-19 (SINS's starting parameters), then static15's."""
    early = LEARN_EARLY
    h, s15 = _rows(df, "staticH"), _rows(df, "static15")
    rows = pd.concat([h[h["world_index"] < early], s15[s15["world_index"] >= early]], ignore_index=True)
    for p in fast:
        df = replace(df, p, rows)
    return df


def _decaying(r):
    """static15's steps with a known decaying excess: x(1 + 2 exp(-world / 10)), +4% at world 40."""
    return r.assign(steps=r["steps"].astype(float) * (1.0 + 2.0 * np.exp(-r["world_index"].to_numpy(float) / 10.0)))


def _slow_from_fast(fn=None):
    """Each 30-40-cases point := the 10-20-cases point of the same max_size and rank (fn applied)."""
    def f(df, fast, slow):
        grid = W.sins_grid(df)
        for s in slow:
            mc, ms, ci = grid[s]
            twin = next(p for p in fast if grid[p][1:] == (ms, ci) and (grid[p][0] == 10) == (mc == 30))
            df = replace(df, s, fn(_rows(df, twin)) if fn else _rows(df, twin))
        return df
    return f


def _c7(target_factor=None):
    """Every max-size := the rows of the smallest max-size (same max_cases); optionally the target size
    (5 at 15%, 15 at 50%) then takes target_factor x the steps."""
    def build(data):
        df = W.need(data, "set2")
        grid = W.sins_grid(df)
        smallest = min(g[1] for g in grid.values())
        for p, (mc, ms, ci) in grid.items():
            if ms != smallest:
                df = replace(df, p, _rows(df, next(q for q, g in grid.items() if g == (mc, smallest, ci))))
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
    ("C5", "sins := staticH", FAILS, _sins1(lambda df, s: copy_to(df, s, "staticH")), claim_verdict("C5")),
    ("C5", "sins := staticH with 0.5x steps", HOLDS,
     _sins1(lambda df, s: copy_to(df, s, "staticH", scale("steps", 0.5))), claim_verdict("C5")),
    ("C6", "learning test, 10-20 cases := static15", NOT_HOLDS,
     _c6(lambda df, f, s: copy_to(df, f, "static15")), part_verdict("C6", "10-20 cases learns")),
    ("C6", "learning test, 10-20 cases := static50", NOT_HOLDS,
     _c6(lambda df, f, s: copy_to(df, f, "static50")), part_verdict("C6", "10-20 cases learns")),
    ("C6", "learning test, 10-20 cases := sins_frozen (sins.learning=false)", NOT_HOLDS,
     _c6(lambda df, f, s: copy_to(df, f, (W.frozen_points(df) or ["sins_frozen (missing)"])[0])),
     part_verdict("C6", "10-20 cases learns")),
    ("C6", "learns and settled by 40, 10-20 cases := staticH worlds 0-19 then static15", HOLDS,
     _c6(_spliced), part_verdict("C6", "10-20 cases")),
    ("C6", "learns and settled by 40, 10-20 cases := static15 x (1 + 2 exp(-world/10))", HOLDS,
     _c6(lambda df, f, s: copy_to(df, f, "static15", _decaying)), part_verdict("C6", "10-20 cases")),
    ("C6", "learn slower, 30-40 cases := the 10-20 cases' rows", FAILS,
     _c6(_slow_from_fast()), part_verdict("C6", "learn slower")),
    ("C6", "no later gain, 30-40 cases := the 10-20 cases' rows", HOLDS,
     _c6(_slow_from_fast()), part_verdict("C6", "final median steps")),
    ("C6", "no later gain, 30-40 cases := the 10-20 cases' rows with 0.8x steps", FAILS,
     _c6(_slow_from_fast(scale("steps", 0.8))), part_verdict("C6", "final median steps")),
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
    ("C10", "sins := static15", FAILS, _sins1(lambda df, s: copy_to(df, s, "static15")), claim_verdict("C10")),
    ("C10", "sins := static15 with time 2x the slowest static's on each world", HOLDS, _set1_time_twice_slowest,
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
)


def run_controls(data: dict, claims=None) -> list[Control]:
    """Every control (or those of the given claim ids), on ``data`` (role -> result rows, as for
    ``claims.evaluate``)."""
    out = []
    for cid, text, expected, build, verdict in CONTROLS:
        if claims is not None and cid not in claims:
            continue
        c = Control(cid, text, expected)
        try:
            c.verdict = verdict(build(data))
        except W.NotRun:
            c.verdict = NOT_RUN
        out.append(c)
    return out


def table(controls: list[Control]) -> pd.DataFrame:
    return pd.DataFrame([{"claim": c.claim, "control": c.control, "expected": c.expected, "verdict": c.verdict,
                          "passed": c.passed} for c in controls], columns=["claim", "control", "expected", "verdict",
                                                                            "passed"])


def summary(controls: list[Control]) -> str:
    """One sentence: which claims' tests passed all their controls, which failed one, which were not run."""
    ids = [c.claim for c in controls]
    order = list(dict.fromkeys(ids))
    failed = [k for k in order if any(c.passed == "no" for c in controls if c.claim == k)]
    unrun = [k for k in order if k not in failed and any(c.passed == "not run" for c in controls if c.claim == k)]
    passed = [k for k in order if k not in failed and k not in unrun]
    text = f"The tests of {', '.join(passed) or 'no claim'} passed all their controls"
    text += f"; {', '.join(failed)} failed at least one" if failed else "; none failed a control"
    if unrun:
        text += f"; {', '.join(unrun)} had controls that could not run (missing results)"
    return text + "."
