"""The paper's claims C1-C12, each tested on the results (C11 and C12 read two more of its statements).

Every claim is a function of the per-world result rows (``sins_cli.run.store.read_metrics``)
and returns a :class:`Claim` whose verdict is one of ``holds``, ``does not hold``,
``inconclusive`` or ``not run``; nothing here is typed in by hand. This module is the
registry (statement, quantity, test and combining rule of each claim); the tests live by
experiment set: ``claims_set1`` (Tables 2-3, Figure 6: C1-C5, C10-C12), ``claims_set2``
(Figures 7-8: C6, C7) and ``claims_set3_set4`` (Figures 9-10: C8, C9).

Method
------
A claim is made of comparisons (``sins_cli.analysis.comparisons``). Each comparison is a
statistic of two systems run on the same worlds (a difference or a ratio of means), or of
one system (a mean), with a seeded percentile bootstrap 95% confidence interval
(``sins_cli.analysis.bootstrap``): over replications when there are two or more (within one
replication all systems see the same worlds, so resampling replications keeps the pairing),
else a paired bootstrap over the worlds of the single replication.

The CI is then compared with a margin (``sins_cli.analysis.tolerances``, each with its
reason) by ``sins_cli.analysis.verdicts.verdict``: 'above m' holds when the whole CI is
above m, does not hold when the whole CI is at or below m, and is inconclusive when the CI
straddles m; 'below m' mirrors it. A claim of several comparisons is decided by the family-wise
rule of D118 (``sins_cli.analysis.familywise``): it holds when all of them hold (an intersection-union
test), and does not hold when one fails after Holm's adjustment over the claim's comparisons; its
combining rule (``all_of``, C5's and C11's any-of groups, C12's five of six) reads those verdicts. A claim
whose experiment (or one of whose systems) is missing is ``not run``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from sins_cli.analysis.claims_set1 import (C12_AT_LEAST, C12_ESTIMATORS, c5_verdict, c11_verdict,
                                           c12_estimator_verdicts, c12_verdict, claim_c1, claim_c2, claim_c3,
                                           claim_c4, claim_c5, claim_c10, claim_c11, claim_c12)
from sins_cli.analysis.claims_set2 import best_max_size, c6_reference, claim_c6, claim_c7
from sins_cli.analysis.claims_set3_set4 import claim_c8, claim_c9
from sins_cli.analysis.comparisons import decided_by, describe
from sins_cli.analysis.familywise import familywise
from sins_cli.analysis.tolerances import (COLLISION_SLACK, FAR_BETTER_SOLVED_PP, FAR_BETTER_STEPS_RATIO,
                                          LEARN_ABOUT_WORLDS, LEARN_EARLY, LEARN_FIRST, LEARN_GAIN, LEARN_TOLERANCE,
                                          NO_LATER_GAIN, SOLVED_MARGIN_PP, STEPS_COMPARABLE, SWITCH_SOLVED_PCT)
from sins_cli.analysis.verdicts import NOT_RUN, all_of
from sins_cli.analysis.worlds import NotRun, sequence_of


# how a claim's note names the interval that decided it (D56)
OVER = {"percentile": "bootstrap over", "bca": "BCa bootstrap over", "t": "Student's t over"}


@dataclass
class Claim:
    """One claim of the paper, its test and its verdict on the results."""

    id: str
    text: str
    experiment: str
    quantity: str
    test: str
    verdict: str = NOT_RUN
    ours: str = ""
    note: str = ""
    comparisons: list = field(default_factory=list)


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
     f"{FAR_BETTER_STEPS_RATIO:g}; both clutters", claim_c5, c5_verdict),
    ("C6", "set2", "With 10-20 cases SINS learns within about 40 worlds; 30-40 cases learn slower with no later "
     "gain.",
     f"gain over the learner that forgets between worlds (its steps / the group's, per world; the median of a window) "
     f"per replication: "
     f"worlds {LEARN_ABOUT_WORLDS} on; their last / first half; early share of the settled gain, worlds "
     f"0-{LEARN_FIRST - 1}, {LEARN_FIRST}-{LEARN_EARLY - 1}, {LEARN_EARLY}-{LEARN_ABOUT_WORLDS - 1}; final gain, "
     f"(30-40) / (10-20) cases",
     f"10-20 cases learn: CI lower bound > {1 + LEARN_GAIN:g}; settled: CI upper bound < {1 + LEARN_TOLERANCE:g}; "
     f"30-40 slower: early share ratio CI upper bound < 1; no later gain: final gain ratio CI upper bound < "
     f"{1 + NO_LATER_GAIN:g}; both clutters",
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
    ("C10", "timing", "SINS costs more time per world than the static systems.",
     "CPU time per world in the timing run (each world's fastest of 5 repeats), sins / each static system, c15 "
     "and c50 (set 1's wall time, labelled, without the timing run)",
     "every ratio: CI lower bound > 1", claim_c10, all_of),
    ("C11", "set1", "SINS does better than the random system (consistent changes beat random ones).",
     "percent solved (difference), steps (ratio), virtual collisions (difference), sins vs random, per clutter",
     f"per clutter: solved CI lower bound > -{SOLVED_MARGIN_PP:g} pp and (steps ratio CI upper bound < 1 or "
     "collisions CI upper bound < 0); both clutters", claim_c11, c11_verdict),
    ("C12", "set1", "SINS performs as well as or better than the other systems in five of the six estimators.",
     "each estimator, sins vs each other system, c15 and c50",
     f"an estimator counts when every comparison holds: solved CI lower bound > -{SOLVED_MARGIN_PP:g} pp; "
     f"collisions sins - {1 + STEPS_COMPARABLE:g} x other CI upper bound < {COLLISION_SLACK:g}; other estimators "
     f"ratio CI upper bound < {1 + STEPS_COMPARABLE:g}; holds when at least {C12_AT_LEAST} of 6 count",
     claim_c12, c12_verdict),
)


def evaluate_claim(cid: str, data: dict, method: str = "percentile") -> Claim:
    """One claim (by id), tested on ``data``, its verdicts from ``method``'s intervals (D56)."""
    for entry in CLAIMS:
        if entry[0] == cid:
            return _evaluate(entry, data, method)
    raise KeyError(cid)


def decided(claims: list, method: str, data: dict) -> list:
    """The claims with every comparison's interval and verdict from ``method`` (their bootstrap is not
    recomputed: every comparison carries all methods' intervals)."""
    entries = {e[0]: e for e in CLAIMS}
    out = []
    for c in claims:
        if not c.comparisons:
            out.append(c)
            continue
        fresh = Claim(c.id, c.text, c.experiment, c.quantity, c.test)
        out.append(_finish(entries[c.id], fresh, c.comparisons, method, data))
    return out


def _evaluate(entry, data: dict, method: str = "percentile") -> Claim:
    cid, exp, text, quantity, test, fn, combine = entry
    claim = Claim(cid, text, exp, quantity, test)
    try:
        parts = fn(data)
    except NotRun as exc:
        claim.verdict = NOT_RUN
        claim.note = str(exc)
        return claim
    return _finish(entry, claim, parts, method, data)


def _finish(entry, claim: Claim, parts: list, method: str, data: dict) -> Claim:
    cid, combine = entry[0], entry[6]
    parts = [decided_by(c, method) for c in parts]
    claim.verdict, fw, ph, pf, adj = familywise(cid, parts, combine)  # D118
    parts = [replace(c, p_hold=a, p_fail=b, p_fail_holm=h, familywise=v) for c, v, a, b, h in zip(parts, fw, ph, pf, adj)]
    claim.comparisons = parts
    claim.ours = "; ".join(describe(c) for c in parts)
    units = sorted({c.unit for c in parts})
    claim.note = OVER.get(method, "bootstrap over") + " " + ", ".join(units)
    if cid == "C12":
        per = c12_estimator_verdicts([c.verdict for c in parts])
        claim.note += "; per estimator: " + ", ".join(f"{n} {v}" for (n, _), v in zip(C12_ESTIMATORS, per))
    if cid == "C6":
        ref = c6_reference(data["set2"])
        claim.note += f"; reference: {ref}" + ("" if ref.startswith("sins_forget") else
                                                " (no sins_forget point: it stands in, D140)")
    if cid == "C7":
        notes = []
        for clutter in (0.15, 0.5):
            seq = sequence_of(data["set2"], clutter)
            best, _ = best_max_size(data["set2"], seq)
            notes.append(f"{seq}: lowest steps at ms{best}")
        claim.note += "; " + ", ".join(notes)
    return claim


def evaluate(data: dict, method: str = "percentile") -> list[Claim]:
    """Every claim, tested on ``data`` (experiment name -> result rows; missing or empty = not run), its
    verdicts from ``method``'s intervals (D56: ``sins_cli.analysis.deciding`` picks it)."""
    return [_evaluate(entry, data, method) for entry in CLAIMS]


