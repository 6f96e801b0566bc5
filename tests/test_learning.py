"""The adaptation and learning module (section 2.4): hand-computed numbers and the
independent test vectors of ../shared/test-vectors (copied to tests/data)."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sins_cli.kernels import learning as L
from sins_cli.kernels import retrieval as R
from sins_cli.kernels.perception import perceive

from helpers import make_history, make_library, settings_for

VECTORS = json.loads((Path(__file__).parent / "data" / "formulas.json").read_text())


# --- SM(E, C, p) ------------------------------------------------------------------------------

def test_sm_by_hand_including_p_beyond_the_history():
    # E has two associations (E(0) newest), C three; all values zero except one dimension
    E = np.zeros((2, 8))
    E[0, 0], E[1, 0] = 1.0, 0.5
    C = np.zeros((3, 8))
    C[:, 0] = [0.5, 1.0, 0.0]
    hist, meta = make_history(E, capacity=5)
    lib = make_library([C])
    sm = [R.similarity_metric(hist, meta, lib.cases, 0, p) for p in range(3)]
    # p = 0: (E0 - C0)^2 / 1 = (1 - 0.5)^2
    assert sm[0] == pytest.approx(0.25)
    # p = 1: ((E0 - C1)^2 + (E1 - C0)^2) / 2 = (0 + 0) / 2
    assert sm[1] == pytest.approx(0.0)
    # p = 2: the history has only 2 associations: ((E0 - C2)^2 + (E1 - C1)^2) / 3 = (1 + 0.25) / 3
    assert sm[2] == pytest.approx(1.25 / 3)


@pytest.mark.parametrize("k", range(len(VECTORS["sm"])))
def test_sm_matches_the_independent_vectors(k):
    v = VECTORS["sm"][k]
    hist, meta = make_history(v["E"], capacity=max(len(v["E"]), len(v["C"])))
    lib = make_library([v["C"]])
    got = [R.similarity_metric(hist, meta, lib.cases, 0, p) for p in range(len(v["C"]))]
    assert got == pytest.approx(v["sm_by_p"], rel=1e-9)


def test_best_match_matches_the_independent_vectors():
    v = VECTORS["best_match"][0]
    ms = max(len(c) for c in v["cases"])
    hist, meta = make_history(v["E"], capacity=max(ms, len(v["E"])))
    lib = make_library(v["cases"])
    best, out = retrieve(hist, meta, lib)
    assert (out[0], out[1]) == (v["n_best"], v["p_best"])
    assert best == pytest.approx(v["sm"], rel=1e-9)


def test_retrieval_picks_the_known_best_case_and_position():
    E = np.array([[0.1] * 8, [0.2] * 8, [0.3] * 8])   # E(0), E(1), E(2)
    hist, meta = make_history(E, capacity=4)
    far = np.zeros((4, 8))
    near = np.array([[0.3] * 8, [0.2] * 8, [0.1] * 8, [0.9] * 8])   # reversed in time: perfect at p = 2
    lib = make_library([far, near])
    sm, out = retrieve(hist, meta, lib)
    assert (out[0], out[1]) == (1, 2)
    assert sm == 0.0


def test_empty_library_retrieves_nothing():
    hist, meta = make_history(np.zeros((1, 8)), capacity=3)
    lib = make_library([], max_cases=3, max_size=3)
    sm, out = retrieve(hist, meta, lib, incremental=True)
    assert out[0] == -1 and math.isinf(sm)


def retrieve(hist, meta, lib, incremental=False, state=None, fresh=None):
    """One call of retrieve_best_case; returns (best SM, (n_best, p_best))."""
    state = state or R.new_retrieval_state(lib.max_cases, lib.ct.shape[2])
    fresh = fresh if fresh is not None else np.zeros(lib.max_cases, dtype=np.bool_)
    out = np.zeros(2, dtype=np.int64)
    best = R.retrieve_best_case(hist, meta, lib.ct, lib.lengths, lib.meta, fresh, incremental, *state, out)
    return best, (int(out[0]), int(out[1]))


def scan_oracle(hist, meta, lib):
    """The paper's search written out: every SM by similarity_metric, scanned in (n, p) order
    with a strict <, so ties go to the lowest n, then the lowest p."""
    best, where = math.inf, (-1, -1)
    for n in range(lib.n_cases):
        for p in range(int(lib.lengths[n])):
            sm = R.similarity_metric(hist, meta, lib.cases, n, p)
            if sm < best:
                best, where = sm, (n, p)
    return best, where


def test_ties_go_to_the_lowest_case_then_the_lowest_position():
    E = np.array([[0.5] * 8, [0.5] * 8])
    hist, meta = make_history(E, capacity=4)
    same = np.full((3, 8), 0.5)           # SM = 0 at every position
    lib = make_library([np.zeros((2, 8)), same, same])
    assert retrieve(hist, meta, lib) == (0.0, (1, 0))
    assert retrieve(hist, meta, lib) == scan_oracle(hist, meta, lib)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10**6), n_cases=st.integers(1, 6), max_size=st.integers(1, 17),
       intervals=st.integers(1, 25), coarse=st.booleans())
def test_incremental_retrieval_equals_the_scan_bit_for_bit(seed, n_cases, max_size, intervals, coarse):
    """The incremental search gives exactly the SM and the (n, p) of the scan over
    similarity_metric, interval after interval, while cases change (marked not fresh) between
    intervals; coarse values (multiples of 1/4) make ties common."""
    rng = np.random.default_rng(seed)

    def values(shape):
        v = rng.uniform(size=shape)
        return np.round(v * 4) / 4 if coarse else v

    lib = make_library([values((rng.integers(1, max_size + 1), 8)) for _ in range(n_cases)], max_size=max_size)
    hist = np.zeros((max_size, 8))
    meta = np.array([max_size - 1, 0], dtype=np.int64)
    state = R.new_retrieval_state(lib.max_cases, lib.ct.shape[2])
    fresh = np.ones(n_cases, dtype=np.bool_)
    params = np.zeros(4)
    lo, hi = np.zeros(4), np.ones(4)
    for _ in range(intervals):
        params[:] = values(4)
        perceive(hist, meta, rng.uniform() * 4, rng.uniform() * 4, rng.uniform() * 4, rng.uniform(-4, 4), 4, 1.0,
                 params, lo, hi)
        if coarse:
            hist[meta[0]] = values(8)
        if rng.uniform() < 0.4:
            n = rng.integers(n_cases)
            lib.cases[n, : lib.lengths[n]] = values((lib.lengths[n], 8))
            fresh[n] = False
        expected = scan_oracle(hist, meta, lib)
        assert retrieve(hist, meta, lib, incremental=True, state=state, fresh=fresh) == expected
        assert retrieve(hist, meta, lib) == expected


# --- statistics ---------------------------------------------------------------------------------

def test_running_mean_and_variance_match_numpy():
    xs = np.random.default_rng(4).uniform(size=40)
    mean = var = 0.0
    for used, x in enumerate(xs):
        mean, var = R.update_match_stats(mean, var, used, x)
        seen = xs[: used + 1]
        assert mean == pytest.approx(seen.mean(), rel=1e-12)
        assert var == pytest.approx(seen.var(ddof=1) if used else 0.0, rel=1e-9, abs=1e-15)


def test_running_stats_match_the_independent_vectors():
    mean = var = 0.0
    for used, step in enumerate(VECTORS["stats"][0]["sequence"]):
        mean, var = R.update_match_stats(mean, var, used, step["x"])
        assert mean == pytest.approx(step["mean"], rel=1e-12)
        assert var == pytest.approx(step["var"], rel=1e-9, abs=1e-15)


# --- reinforce, explore, extend, create -----------------------------------------------------------

@pytest.mark.parametrize("k", range(len(VECTORS["reinforce"])))
def test_reinforce_printed_matches_the_independent_vectors(k):
    v = VECTORS["reinforce"][k]
    hist, meta = make_history(v["E"], capacity=max(len(v["E"]), len(v["C"])))
    lib = make_library([v["C"]])
    L.reinforce_schemas(lib.cases, lib.lengths, 0, v["p"], hist, meta, v["lambda"], L.WEIGHTS_PRINTED,
                        L.ALIGN_PRINTED)
    assert lib.cases[0, : len(v["C"])] == pytest.approx(np.array(v["C_after"]), rel=1e-9)


def _reinforce_setup():
    E = np.zeros((3, 8))
    E[:, 0] = [1.0, 0.0, 1.0]  # E(0), E(1), E(2)
    C = np.zeros((4, 8))
    hist, meta = make_history(E, capacity=4)
    return hist, meta, make_library([C])


def test_reinforce_by_hand_printed_alignment_and_weights():
    hist, meta, lib = _reinforce_setup()
    # p_best = 1, printed: C(i) += 0.9/(i+1) (E(1 - i) - C(i)), i = 0, 1
    L.reinforce_schemas(lib.cases, lib.lengths, 0, 1, hist, meta, 0.9, L.WEIGHTS_PRINTED, L.ALIGN_PRINTED)
    assert lib.cases[0, :4, 0] == pytest.approx([0.9 * 0.0, 0.45 * 1.0, 0.0, 0.0])


def test_reinforce_by_hand_next_alignment_and_recency_weights():
    hist, meta, lib = _reinforce_setup()
    # p_best = 1, next: case position q pairs with E(2 - q), q = 0..2; recency weight 0.9/(age + 1)
    L.reinforce_schemas(lib.cases, lib.lengths, 0, 1, hist, meta, 0.9, L.WEIGHTS_RECENCY, L.ALIGN_NEXT)
    # q = 0 <- E(2) = 1, age 2: 0.3; q = 1 <- E(1) = 0; q = 2 <- E(0) = 1, age 0: 0.9
    assert lib.cases[0, :4, 0] == pytest.approx([0.3, 0.0, 0.9, 0.0])


def test_reinforce_skips_associations_older_than_the_history():
    hist, meta = make_history(np.ones((1, 8)), capacity=4)
    lib = make_library([np.zeros((3, 8))])
    L.reinforce_schemas(lib.cases, lib.lengths, 0, 2, hist, meta, 0.9, L.WEIGHTS_PRINTED, L.ALIGN_PRINTED)
    # only i = 2 pairs with E(0); E(1), E(2) do not exist
    assert lib.cases[0, :, 0] == pytest.approx([0.0, 0.0, 0.3])


@pytest.mark.parametrize("case", VECTORS["rho"])
def test_rho_both_readings_match_the_vectors(case):
    args = (case["collisions"], case["velocity"], case["max_velocity"], case["alpha"], case["beta"])
    assert L.reject_value(*args, L.RHO_TEXT) == pytest.approx(case["text"])
    assert L.reject_value(*args, L.RHO_LITERAL) == pytest.approx(case["literal"])


def test_rho_by_hand():
    # one collision while moving at 0.2 of max speed: text 0.5 + 0.8 -> 1; literal 0.5 + 0.2
    assert L.reject_value(1, 0.2, 1.0, 0.5, 1.0, L.RHO_TEXT) == 1.0
    assert L.reject_value(1, 0.2, 1.0, 0.5, 1.0, L.RHO_LITERAL) == pytest.approx(0.7)
    # no collision, slow (0.6 of 2.0): text 1 - 0.3 = 0.7; literal 0.3
    assert L.reject_value(0, 0.6, 2.0, 0.5, 1.0, L.RHO_TEXT) == pytest.approx(0.7)
    assert L.reject_value(0, 0.6, 2.0, 0.5, 1.0, L.RHO_LITERAL) == pytest.approx(0.3)


def test_explore_moves_the_next_outputs_towards_random_values():
    from sins_cli.kernels.rng import next_uniform

    C = np.full((3, 8), 0.5)
    lib = make_library([C])
    state = np.array([99], dtype=np.int64)
    probe = np.array([99], dtype=np.int64)
    draws = [next_uniform.py_func(probe) for _ in range(4)]
    L.explore_schemas(lib.cases, lib.lengths, 0, 0, 0.25, state, False)
    # position p_best + 1 = 1, outputs only
    assert lib.cases[0, 1, 4:] == pytest.approx([0.75 * 0.5 + 0.25 * r for r in draws])
    assert np.all(lib.cases[0, 1, :4] == 0.5) and np.all(lib.cases[0, 0] == 0.5) and np.all(lib.cases[0, 2] == 0.5)
    # rho = 0 leaves the case alone
    L.explore_schemas(lib.cases, lib.lengths, 0, 1, 0.0, state, False)
    assert np.all(lib.cases[0, 2] == 0.5)


def test_extend_duplicates_the_last_association():
    C = np.arange(16, dtype=float).reshape(2, 8) / 16
    lib = make_library([C], max_size=4)
    L.extend_case(lib.cases, lib.lengths, 0)
    assert lib.lengths[0] == 3
    assert np.array_equal(lib.cases[0, 2], lib.cases[0, 1])


def test_create_case_copies_the_current_association():
    E = np.random.default_rng(1).uniform(size=(3, 8))
    hist, meta = make_history(E, capacity=3)
    lib = make_library([np.zeros((2, 8))], max_cases=3, max_size=3)
    n = L.create_case(lib.cases, lib.lengths, lib.meta, lib.stats, lib.used, hist, meta)
    assert n == 1 and lib.meta[0] == 2 and lib.lengths[1] == 1
    assert np.array_equal(lib.cases[1, 0], E[0])


def test_create_trigger_is_mean_plus_one_std():
    stats = np.zeros((1, 4))
    used = np.zeros((1, 2), dtype=np.int64)
    assert not L.is_poor_match(stats, used, 0, 100.0, 1)  # never retrieved: nothing to compare with
    stats[0, 0], stats[0, 1], used[0, 0] = 0.2, 0.01, 5   # mean 0.2, std 0.1
    assert not L.is_poor_match(stats, used, 0, 0.3, 1)
    assert L.is_poor_match(stats, used, 0, 0.3001, 1)


def test_extend_trigger_is_within_one_std_of_the_mean_prediction():
    stats = np.zeros((1, 4))
    used = np.zeros((1, 2), dtype=np.int64)
    assert L.is_good_prediction(stats, used, 0, 5.0)  # a first prediction counts as good
    stats[0, 2], stats[0, 3], used[0, 1] = 0.5, 0.04, 3   # mean 0.5, std 0.2
    assert L.is_good_prediction(stats, used, 0, 0.7)
    assert not L.is_good_prediction(stats, used, 0, 0.71)


def test_adapt_uses_the_outputs_after_the_best_position():
    C = np.zeros((3, 8))
    C[1, 4:] = [0.0, 0.5, 1.0, 0.25]
    C[2, 4:] = [1.0, 1.0, 1.0, 1.0]
    lib = make_library([C])
    lo = np.array([0.5, 0.1, 0.0, 1.0])
    hi = np.array([5.0, 2.0, 2.0, 15.0])
    params = np.zeros(4)
    L.adapt_schemas(lib.cases, lib.lengths, 0, 0, lo, hi, params)
    assert params == pytest.approx([0.5, 1.05, 2.0, 4.5])
    # at the end of the case the last association is used
    L.adapt_schemas(lib.cases, lib.lengths, 0, 2, lo, hi, params)
    assert params == pytest.approx(hi)


@pytest.mark.parametrize("fn_name", ["similarity_sum", "prediction_similarity"])
def test_learning_kernels_agree_with_py_func(fn_name):
    rng = np.random.default_rng(2)
    hist, meta = make_history(rng.uniform(size=(4, 8)), capacity=6)
    lib = make_library([rng.uniform(size=(5, 8))], max_size=6)
    fn = getattr(R if fn_name == "similarity_sum" else L, fn_name)
    for p in range(5):
        if fn_name == "similarity_sum":
            assert fn(hist, meta, lib.cases, 0, p) == fn.py_func(hist, meta, lib.cases, 0, p)
        else:
            assert fn(hist, meta, lib.cases, lib.lengths, 0, p) == fn.py_func(hist, meta, lib.cases, lib.lengths, 0, p)


# --- the whole learner --------------------------------------------------------------------------

def test_perceive_writes_normalised_inputs_and_outputs():
    hist = np.zeros((3, 8))
    meta = np.array([2, 0], dtype=np.int64)
    lo, hi = np.array([0.5, 0.1, 0.0, 1.0]), np.array([5.0, 2.0, 2.0, 15.0])
    # 4 steps: density sum 2 -> 0.5; motion sum 3 -> 0.75; net 2 of 4 -> 0.5; progress -2 of 4 -> 0.25
    perceive(hist, meta, 2.0, 3.0, 2.0, -2.0, 4, 1.0, np.array([0.5, 2.0, 1.0, 8.0]), lo, hi)
    assert meta[1] == 1
    assert hist[meta[0]] == pytest.approx([0.5, 0.75, 0.5, 0.25, 0.0, 1.0, 0.5, 0.5])


def test_sins_learns_cases_and_records_them_per_world():
    from sins_cli.model.simulate import run_sequence

    rows, lib, _ = run_sequence(settings_for("sins", "sins.max_cases=5", "sins.max_size=4"), "t", "c50",
                                [{"clutter": 0.5, "worlds": 10}], 0, "sins")
    assert rows[0]["n_cases"] >= 1 and rows[-1]["n_cases"] <= 5
    assert lib.lengths[: lib.n_cases].max() <= 4
    assert sum(r["created"] for r in rows) == lib.n_cases
    assert sum(r["reinforced"] + r["explored"] for r in rows) > 0
    frozen, lib2, _ = run_sequence(settings_for("sins", "sins.learning=false"), "t", "c50",
                                   [{"clutter": 0.5, "worlds": 3}], 0, "sins")
    assert lib2.n_cases == 0 and all(r["created"] == 0 for r in frozen)


def test_sins_collides_less_than_the_same_robot_without_learning_at_50_percent():
    """Learning must matter: the same SINS on the same 60 worlds of 50% clutter, with and without
    learning (sins.learning=false keeps staticH's starting parameters), fixed seed."""
    from sins_cli.model.simulate import run_sequence

    seg = [{"clutter": 0.5, "worlds": 60}]
    rows, _, _ = run_sequence(settings_for("sins", "seed=0"), "learning-test", "c50", seg, 0, "sins")
    frozen, _, _ = run_sequence(settings_for("sins", "seed=0", "sins.learning=false"), "learning-test", "c50", seg,
                                0, "sins")
    assert [r["world_seed"] for r in rows] == [r["world_seed"] for r in frozen]
    coll = np.array([r["virtual_collisions"] for r in rows], dtype=float)
    coll_frozen = np.array([r["virtual_collisions"] for r in frozen], dtype=float)
    assert coll.mean() < 0.5 * coll_frozen.mean()
    assert sum(r["solved"] for r in rows) >= sum(r["solved"] for r in frozen)


def test_explore_and_extend_switches_turn_the_rules_off():
    from sins_cli.model.simulate import run_sequence

    seg = [{"clutter": 0.5, "worlds": 8}]
    base, _, _ = run_sequence(settings_for("sins"), "t", "c50", seg, 0, "sins")
    assert sum(r["explored"] for r in base) > 0 and sum(r["extended"] for r in base) > 0
    no_explore, _, _ = run_sequence(settings_for("sins", "sins.explore=false"), "t", "c50", seg, 0, "sins")
    assert sum(r["explored"] for r in no_explore) == 0
    no_extend, lib, _ = run_sequence(settings_for("sins", "sins.extend=false"), "t", "c50", seg, 0, "sins")
    assert sum(r["extended"] for r in no_extend) == 0
    assert lib.lengths[: lib.n_cases].max() == 1


def test_explore_case_range_draws_between_the_cases_own_outputs():
    # outputs of the two positions: 0.2 and 0.6 for every k; the case range is [0.2, 0.6]
    C = np.zeros((2, 8))
    C[0, 4:] = 0.2
    C[1, 4:] = 0.6
    lib = make_library([C])
    lib.cases[0, 1, 4:] = 0.6
    state = np.array([7], dtype=np.int64)
    from sins_cli.kernels.rng import next_uniform

    probe = np.array([7], dtype=np.int64)
    draws = [next_uniform.py_func(probe) for _ in range(4)]
    L.explore_schemas(lib.cases, lib.lengths, 0, 0, 1.0, state, True)
    assert lib.cases[0, 1, 4:] == pytest.approx([0.2 + 0.4 * r for r in draws])
    # a one-association case has an empty range: explore leaves it where it is
    one = make_library([np.full((1, 8), 0.3)])
    L.explore_schemas(one.cases, one.lengths, 0, 0, 1.0, state, True)
    assert np.all(one.cases[0, 0] == 0.3)


def test_create_min_uses_keeps_young_cases():
    stats = np.zeros((1, 4))
    used = np.zeros((1, 2), dtype=np.int64)
    stats[0, 0], stats[0, 1], used[0, 0] = 0.2, 0.0, 2
    assert L.is_poor_match(stats, used, 0, 0.25, 1)
    assert L.is_poor_match(stats, used, 0, 0.25, 2)
    assert not L.is_poor_match(stats, used, 0, 0.25, 3)


def test_replacement_overwrites_the_least_used_case():
    E = np.random.default_rng(2).uniform(size=(3, 8))
    hist, meta = make_history(E, capacity=3)
    lib = make_library([np.zeros((2, 8)), np.ones((3, 8)), np.zeros((1, 8))], max_cases=3, max_size=3)
    lib.used[:, 0] = [4, 1, 1]
    lib.stats[1] = 0.5
    n = L.least_used_case(lib.used, lib.meta)
    assert n == 1  # fewest uses, the lowest index among ties
    L.replace_case(lib.cases, lib.lengths, lib.stats, lib.used, hist, meta, n)
    assert lib.lengths[1] == 1 and lib.meta[0] == 3
    assert np.array_equal(lib.cases[1, 0], E[0]) and np.all(lib.stats[1] == 0) and np.all(lib.used[1] == 0)
