"""The claims of experiment set 1 (Tables 2-3, Figure 6, sections 3.2-3.3): C1-C5 and C10-C12.

C10 (time per world) reads the timing run (experiment ``timing``, D65) when the report has it.

Each ``claim_cN(data)`` returns the claim's comparisons (``sins_cli.analysis.comparisons``)
on set 1's rows; its combining rule (``all_of`` unless stated) is in the registry,
``sins_cli.analysis.claims``. The margins are in ``sins_cli.analysis.tolerances``.
"""

from __future__ import annotations

import pandas as pd

from sins_cli.analysis.comparisons import Comparison, compare
from sins_cli.analysis.estimators import cpu_times, fastest_repeat  # noqa: F401  (fastest_repeat: public here too)
from sins_cli.analysis.tolerances import (COLLISION_SLACK, FAR_BETTER_SOLVED_PP, FAR_BETTER_STEPS_RATIO,
                                          SOLVED_MARGIN_PP, STEPS_COMPARABLE)
from sins_cli.analysis.verdicts import FAILS, HOLDS, INCONCLUSIVE, all_of, any_of
from sins_cli.analysis.worlds import (BASELINES, STATICS, NotRun, need_points, sequence_of, set1, sins_points,
                                      world_matrix)


def claim_c1(data: dict) -> list[Comparison]:
    """C1 (Table 2, section 3.3): at 15% SINS solves as many worlds as static15 with comparable steps."""
    df, sins = set1(data)
    seq = sequence_of(df, 0.15)
    return [
        compare(f"{seq} solved, sins - static15", world_matrix(df, seq, sins, "solved"),
                world_matrix(df, seq, "static15", "solved"), "difference", "above", -SOLVED_MARGIN_PP, "pp"),
        compare(f"{seq} steps, sins / static15", world_matrix(df, seq, sins, "steps"),
                world_matrix(df, seq, "static15", "steps"), "ratio", "below", 1.0 + STEPS_COMPARABLE, "ratio"),
    ]


def claim_c2(data: dict) -> list[Comparison]:
    """C2 (Table 3): at 50% SINS solves as many worlds as static50 with fewer virtual collisions."""
    df, sins = set1(data)
    seq = sequence_of(df, 0.5)
    return [
        compare(f"{seq} solved, sins - static50", world_matrix(df, seq, sins, "solved"),
                world_matrix(df, seq, "static50", "solved"), "difference", "above", -SOLVED_MARGIN_PP, "pp"),
        compare(f"{seq} virtual collisions, sins - static50", world_matrix(df, seq, sins, "virtual_collisions"),
                world_matrix(df, seq, "static50", "virtual_collisions"), "difference", "below", 0.0, "n"),
    ]


def claim_c3(data: dict) -> list[Comparison]:
    """C3 (Tables 2-3): SINS has the fewest virtual collisions of all five systems at both clutters."""
    df, sins = set1(data)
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
    df, sins = set1(data)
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
    df, sins = set1(data)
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


# C10 reads the timing run (experiment ``timing``, D65): the CPU time of each world's control loop, every
# set-1 system in one process, each world run several times (run.timing.REPEATS); a world's time is its fastest repeat
TIMING_ROLE = "timing"
TIMING_COLUMN = "cpu_ms"
WALL_COLUMN = "time_ms"


def c10_rows(data: dict) -> tuple[str, pd.DataFrame, str, str]:
    """(role, rows, SINS point, time column) of C10: the timing run's rows and CPU time when the report
    has them, else set 1's rows and their wall time (D65). The controls substitute in these rows."""
    df = data.get(TIMING_ROLE)
    if df is not None and len(df) > 0:
        pts = sins_points(df)
        if not pts:
            raise NotRun("the timing run has no SINS point")
        need_points(df, TIMING_ROLE, STATICS)
        return TIMING_ROLE, df, pts[0], TIMING_COLUMN
    df, sins = set1(data)
    return "set1", df, sins, WALL_COLUMN


def claim_c10(data: dict) -> list[Comparison]:
    """C10 (Tables 2-3, section 3.3): SINS takes more time per world than each static system.

    From the timing run (D65): per clutter, the ratio of mean CPU times per world (each world's fastest
    of its repeats), SINS / each static system, bootstrapped over the timing run's replications. Without
    the timing run: set 1's wall times, labelled so (they move with the machine's load)."""
    role, df, sins, column = c10_rows(data)
    what = "CPU time (timing run)" if role == TIMING_ROLE else "wall time (set 1; no timing run)"
    if role == TIMING_ROLE:
        df = fastest_repeat(df, column)
    out = []
    for clutter in (0.15, 0.5):
        seq = sequence_of(df, clutter)
        mine = world_matrix(df, seq, sins, column)
        for other in STATICS:
            out.append(compare(f"{seq} {what}, sins / {other}", mine, world_matrix(df, seq, other, column), "ratio",
                               "above", 1.0, "ratio"))
    return out


def claim_c11(data: dict) -> list[Comparison]:
    """C11 (section 3.3): SINS does better than random (its consistent changes beat random ones).

    At each clutter: SINS solves as many worlds as random (CI lower bound > -2 pp) and
    either takes fewer steps (ratio CI upper bound < 1) or has fewer virtual collisions
    (difference CI upper bound < 0). Returned as (per clutter) triples.
    """
    df, sins = set1(data)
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


def c11_verdict(verdicts) -> str:
    """C11 holds when, at each clutter, solved holds and (steps or collisions) holds."""
    v = list(verdicts)
    return all_of(all_of([v[i], any_of(v[i + 1:i + 3])]) for i in range(0, len(v), 3))


# C12's six estimators (section 3.1) as per-world columns; the "as good or better" test of each
C12_ESTIMATORS = (("percent solved", "solved"), ("steps", "steps"), ("distance", "distance"),
                  ("actual/optimal distance", "actual_optimal_ratio"), ("virtual collisions", "virtual_collisions"),
                  ("time", "time_ms"))
C12_AT_LEAST = 5
C12_GROUP = 2 * len(BASELINES)  # comparisons per estimator: two clutters x four other systems


def as_good(seq: str, name: str, column: str, other: str, mine: pd.DataFrame, theirs: pd.DataFrame) -> Comparison:
    """SINS as good as or better than another system in one estimator, with the margins of
    ``tolerances``:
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
    df, sins = set1(data)
    out = []
    for name, column in C12_ESTIMATORS:
        rows, point = df, sins
        if column == "time_ms" and len(data.get(TIMING_ROLE, ())) and sins_points(data[TIMING_ROLE]):
            # the time per world: the timing run's CPU time, each world's fastest repeat (D65), as C10 reads it
            rows, name = cpu_times(data[TIMING_ROLE]), "time (CPU, timing run)"
            point = sins_points(rows)[0]
        for clutter in (0.15, 0.5):
            seq = sequence_of(rows, clutter)
            mine = world_matrix(rows, seq, point, column)
            for other in BASELINES:
                out.append(as_good(seq, name, column, other, mine, world_matrix(rows, seq, other, column)))
    return out


def c12_estimator_verdicts(verdicts) -> list[str]:
    """One verdict per estimator (all of its comparisons)."""
    v = list(verdicts)
    return [all_of(v[i:i + C12_GROUP]) for i in range(0, len(v), C12_GROUP)]


def c12_verdict(verdicts) -> str:
    """C12 holds when at least C12_AT_LEAST of the six estimators count."""
    per = c12_estimator_verdicts(verdicts)
    if sum(x == HOLDS for x in per) >= C12_AT_LEAST:
        return HOLDS
    if sum(x == FAILS for x in per) > len(per) - C12_AT_LEAST:
        return FAILS
    return INCONCLUSIVE


def c5_verdict(verdicts) -> str:
    """C5 holds when, at each clutter, solved or steps holds."""
    v = list(verdicts)
    return all_of(any_of(v[i:i + 2]) for i in range(0, len(v), 2))
