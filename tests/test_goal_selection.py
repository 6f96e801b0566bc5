"""Goal-directed selection (sins_cli/kernels/selection.py, D90): among the matches the poor-match criterion
accepts, the one whose next situation is nearest sins.goal_target; hand-built libraries whose answer is
known, the indexed memory's choice against the flat one's, a run, and the config hash."""

import numpy as np
import pytest

from sins_cli.config import ConfigError, compose_config
from sins_cli.kernels import control as C
from sins_cli.kernels import learning as L
from sins_cli.kernels import memory as M
from sins_cli.kernels import memory_columns as MC
from sins_cli.kernels import retrieval as R
from sins_cli.kernels import selection as S
from sins_cli.kernels.records import OUTCOME, new_record
from sins_cli.model.simulate import build_kernel, param_ranges

from helpers import make_history, make_library, push_association, settings_for

A = [0.5] * 8
DENSE = [1.0, 0.0, 0.0, 0.0, 0.1, 0.1, 0.1, 0.1]   # next: crowded, not moving; outputs all 0.1
OPEN = [0.0, 1.0, 1.0, 1.0, 0.9, 0.9, 0.9, 0.9]    # next: the default goal_target exactly; outputs all 0.9


def one_interval(selection, cases, used, sm_stats, memory="flat"):
    """Table 1's end-of-interval block once (``sins_interval``'s Python twin), after an interval whose
    association is A = 0.5 everywhere, with no previous case; returns (the schema parameters adopted,
    normalised, the case and position in use, the OUTCOME record)."""
    settings = settings_for("sins", f"sins.selection={selection}", f"sins.memory={memory}")
    cfg = build_kernel(settings)
    lib = make_library(cases, max_cases=len(cases) + 1, max_size=3)
    for n, (u, (mean, var)) in enumerate(zip(used, sm_stats)):
        lib.used[n, 0] = u
        lib.stats[n, 0], lib.stats[n, 1] = mean, var
    lo, hi = param_ranges(settings)
    params = lo + 0.5 * (hi - lo)
    hist, hist_meta = make_history(np.zeros((0, 8)), capacity=3)
    sums, clock, scratch = R.new_retrieval_state(lib.max_cases, lib.ct.shape[2])
    if memory == "indexed":
        M.prepare_index(lib.index, lib.ct, lib.lengths, lib.meta)
    retrieval = (sums, clock, scratch, np.ones(lib.max_cases, dtype=np.bool_), np.zeros(2, dtype=np.int64),
                 M.new_walk(lib.index[2].shape[0], lib.ct.shape[2]), np.zeros(4),
                 MC.new_column_sums(1, lib.ct.shape[2]))
    out = new_record(OUTCOME)
    # 4 steps of 1 u: density 0.5, motion 0.5, net 2 u (0.5), no progress (0.5)
    interval = (2.0, 2.0, 2.0, 0.0, 4, 0)
    n, p = C.sins_interval.py_func(cfg[0], lib.arrays(), (hist, hist_meta), retrieval, np.int64(-1), np.int64(-1),
                                   interval, lo, hi, params, np.array([12345], dtype=np.int64), out[0])
    return (params - lo) / (hi - lo), (int(n), int(p)), out[0]


def test_goal_takes_the_equally_matching_case_heading_for_the_target():
    """Two cases match E(0) = A equally (SM ~ 0 at p = 0); the first predicts a crowded standstill, the
    second open, fast motion towards the goal: the paper's choice is the first (ties to the lowest n),
    goal's the second, and the schema parameters are that case's next outputs."""
    cases = [[A, DENSE], [A, OPEN]]
    stats = [(1.0, 0.0), (1.0, 0.0)]  # both used once with a past SM of 1: SM <= 1 is accepted
    params, where, out = one_interval("similar", cases, [1, 1], stats)
    assert where == (0, 0) and params == pytest.approx([0.1] * 4)
    params, where, out = one_interval("goal", cases, [1, 1], stats)
    assert where == (1, 0) and params == pytest.approx([0.9] * 4)
    assert out.created == 0 and out.retrievals == 1


def test_the_indexed_memory_makes_the_same_choice():
    cases = [[A, DENSE], [A, OPEN]] + [[[0.0] * 8]] * 20
    stats = [(1.0, 0.0)] * 22
    assert one_interval("goal", cases, [1] * 22, stats, memory="indexed")[1] == (1, 0)
    assert one_interval("similar", cases, [1] * 22, stats, memory="indexed")[1] == (0, 0)


def test_a_case_with_no_past_is_taken_only_at_a_tie_with_the_best():
    near = [0.55] * 8  # SM 8 x 0.05^2 = 0.02 at p = 0, worse than the best's ~0
    _, where, _ = one_interval("goal", [[A, DENSE], [near, OPEN]], [1, 0], [(1.0, 0.0), (0.0, 0.0)])
    assert where == (0, 0)
    _, where, _ = one_interval("goal", [[A, DENSE], [A, OPEN]], [1, 0], [(1.0, 0.0), (0.0, 0.0)])
    assert where == (1, 0)


def test_a_match_beyond_the_best_cases_bound_is_not_taken():
    """Case 1 matches with SM 0.02, within its own past (mean 1) but not within the best case's: mean 0.01 +
    std 0.001 = 0.011 refuses it; a best case with std 0.1 (bound 0.11) accepts it."""
    near = [0.55] * 8
    cases = [[A, DENSE], [near, OPEN]]
    _, where, _ = one_interval("goal", cases, [5, 5], [(0.01, 1e-6), (1.0, 0.0)])
    assert where == (0, 0)
    _, where, _ = one_interval("goal", cases, [5, 5], [(0.01, 0.01), (1.0, 0.0)])
    assert where == (1, 0)


def test_a_poor_best_match_creates_a_case_as_in_the_paper():
    # the best case's past SMs are all 0 (mean 0, var 0) and this SM is 0.02: a poor match, so no choice
    near = [0.55] * 8
    _, where, out = one_interval("goal", [[near, DENSE], [near, OPEN]], [3, 3], [(0.0, 0.0), (0.0, 0.0)])
    assert out.created == 1 and where == (2, 0)


def test_goal_distance_by_hand():
    lib = make_library([[A, OPEN, DENSE]], max_size=3)
    target = np.array([0.0, 1.0, 1.0, 1.0])
    # a match at p = 0 recommends position 1 (OPEN: on target), at p = 1 position 2 (DENSE: 1 + 1 + 1 + 1),
    # and at the last position its last association (D9)
    assert S.goal_distance(lib.ct, lib.lengths, 0, 0, target) == 0.0
    assert S.goal_distance(lib.ct, lib.lengths, 0, 1, target) == 4.0
    assert S.goal_distance(lib.ct, lib.lengths, 0, 2, target) == 4.0


def _columnar_choice(lib, E, capacity, sm, reach, target):
    """The goal-directed choice through the columnar memory (D99) after a world's searches over E, oldest
    first (its float32 sums follow the intervals one by one); its last search must find ``sm``."""
    cols = lib.index[-3]
    MC.prepare_columns(cols, lib.ct, lib.lengths, lib.meta)
    sums = MC.new_column_sums(lib.cases.shape[0], lib.ct.shape[2])
    clock, row, out = np.zeros(1, dtype=np.int64), np.zeros(lib.ct.shape[2] + 4), np.zeros(2, dtype=np.int64)
    hist, meta = make_history(np.zeros((0, 8)), capacity=capacity)
    for association in E[::-1]:
        push_association(hist, meta, association)
        found = MC.retrieve_columns(hist, meta, lib.ct, lib.lengths, lib.meta, cols, lib.index[-1], sums, clock, row,
                                   out)
    assert found == sm
    pick = np.zeros(4)
    S.goal_case_columns(hist, meta, cols, sums, clock, lib.ct, lib.lengths, lib.meta, row, lib.stats, lib.used, 1,
                        sm, reach, target, pick)
    return pick


def test_the_indexed_and_columnar_choices_are_the_flat_choice_on_random_libraries():
    rng = np.random.default_rng(11)
    target = np.array([0.0, 1.0, 1.0, 1.0])
    chosen = 0
    for trial in range(60):
        n = int(rng.integers(1, 70))
        ms = int(rng.integers(1, 6))
        cases = [np.round(rng.uniform(size=(rng.integers(1, ms + 1), 8)) * 4) / 4 for _ in range(n)]
        lib = make_library(cases, max_cases=n, max_size=ms)
        lib.used[:, 0] = rng.integers(0, 3, n)
        lib.stats[:, 0] = rng.uniform(0, 1, n)
        lib.stats[:, 1] = rng.uniform(0, 0.1, n)
        E = np.round(rng.uniform(size=(int(rng.integers(1, ms + 1)), 8)) * 4) / 4
        if trial % 2:
            E = np.clip(E + rng.uniform(-1e-9, 1e-9, size=E.shape), 0.0, 1.0)  # matches only float64 tells apart
        hist, meta = make_history(E, capacity=ms)
        sums, clock, scratch = R.new_retrieval_state(n, lib.ct.shape[2])
        out = np.zeros(2, dtype=np.int64)
        sm = R.retrieve_best_case(hist, meta, lib.ct, lib.lengths, lib.meta, np.zeros(n, dtype=np.bool_), True,
                                  sums, clock, scratch, out)
        if L.is_poor_match(lib.stats, lib.used, out[0], sm, 1):
            continue  # a poor best match creates a case: no choice is made
        reach = S.acceptance_bound(lib.stats, lib.used, out[0], sm, 1)
        flat = np.zeros(4)
        S.goal_case_flat(sums[(clock[0] - 1) & 1], lib.ct, lib.lengths, lib.meta, lib.stats, lib.used, 1, sm, reach,
                         target, flat)
        M.prepare_index(lib.index, lib.ct, lib.lengths, lib.meta)
        walk = M.new_walk(lib.index[2].shape[0], lib.ct.shape[2])
        row, found, out2 = np.zeros(lib.ct.shape[2] + 4), np.zeros(4), np.zeros(2, dtype=np.int64)
        clock2 = np.zeros(1, dtype=np.int64)
        assert M.retrieve_indexed(hist, meta, lib.ct, lib.lengths, lib.meta, lib.index, walk, clock2, found,
                                  out2) == sm
        indexed = np.zeros(4)
        S.goal_case_indexed(hist, meta, lib.ct, lib.lengths, lib.index, walk, row, lib.stats, lib.used, 1, sm, reach,
                            target, indexed)
        assert list(indexed) == list(flat), trial
        assert list(_columnar_choice(lib, E, ms, sm, reach, target)) == list(flat), trial
        assert flat[0] <= S.goal_distance(lib.ct, lib.lengths, out[0], out[1], target)  # the best is a candidate
        chosen += (int(flat[2]), int(flat[3])) != (int(out[0]), int(out[1]))
    assert chosen > 0  # some choices were not the most similar match


def test_a_run_with_goal_selection():
    """The switch acts (the rows differ from the paper's SINS) and gives the same rows with either memory."""
    from sins_cli.model.simulate import run_columns

    got = {}
    for selection, memory in (("similar", "flat"), ("goal", "flat"), ("goal", "indexed")):
        s = settings_for("sins", f"sins.selection={selection}", f"sins.memory={memory}", "sins.max_cases=40",
                         "world.shortest_path=false")
        got[selection, memory], _, _ = run_columns(s, "goal", "c15", [{"clutter": 0.15, "worlds": 30}], 0, "sins")
    assert not np.array_equal(got["similar", "flat"]["steps"], got["goal", "flat"]["steps"])
    for k in got["goal", "flat"]:
        if k != "time_ms":
            assert np.array_equal(got["goal", "flat"][k], got["goal", "indexed"][k], equal_nan=True), k


def test_the_target_is_one_value_per_perceived_input():
    cfg = build_kernel(settings_for("sins", "sins.goal_target=[0.0,1.0,0.25,1.0]"))
    assert list(cfg[0].goal_target) == [0.0, 1.0, 0.25, 1.0]
    with pytest.raises(ConfigError, match=r"sins.goal_target: must be a list of the four inputs \(4 values\)"):
        compose_config(["experiment=single", "sins.goal_target=[0.0,1.0]"])
    with pytest.raises(ConfigError, match=r"sins.goal_target\[2\]"):
        compose_config(["experiment=single", "sins.goal_target=[0.0,1.0,1.5,1.0]"])


def _first_hash(*extra):
    from sins_cli.run.tasks import plan_tasks, task_hash

    ov = ["experiment=single", "system=sins", *extra]
    t = plan_tasks(compose_config(ov), ov)[0]
    return task_hash(t.settings, t.segments, t.replication, t.sequence, t.stream, t.trace_worlds), t


def test_the_selection_enters_a_hash_only_away_from_the_papers():
    base, t = _first_hash()
    assert base == _first_hash("sins.selection=similar", "sins.goal_target=[0.5,1.0,1.0,1.0]")[0]
    assert base != _first_hash("sins.selection=goal")[0]
    # the system that pins the future work is in its own hash only
    from sins_cli.run.tasks import task_hash

    settings = dict(t.settings, systems={k: v for k, v in t.settings["systems"].items() if k != "sins_plus"})
    assert "sins_plus" in t.settings["systems"]
    assert task_hash(settings, t.segments, t.replication, t.sequence, t.stream, t.trace_worlds) == base
    assert _first_hash("system=sins_plus")[0] != base
