"""The approximate case memory (sins_cli/kernels/memory_near.py, D94): every search returns a real match with
its exact SM, never better than the flat scan's; with every leaf and no more positions than it takes as
neighbours it is the flat scan, ties included, on random libraries that change between searches; its key
enters a hash only with memory=approximate."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sins_cli.kernels import memory as M
from sins_cli.kernels import memory_near as N
from sins_cli.kernels import memory_tree as T
from sins_cli.kernels import retrieval as R

from helpers import make_history, make_library, push_association, random_library, random_values, settings_for


def _searches(seed, max_cases, max_size, intervals, coarse, leaves):
    """(flat (SM, n, p), approximate (SM, n, p), the approximate match's SM by similarity_metric) at each
    interval of a random library, partly filled, changed and grown between searches."""
    rng = np.random.default_rng(seed)
    values = random_values(rng, coarse)
    lib = random_library(rng, values, max_cases, max_size)
    hist, meta = make_history(np.zeros((0, 8)), capacity=max_size)
    T.prepare_near(lib.index[-2], lib.index[-1], lib.ct, lib.lengths, lib.meta)
    sums, clock, scratch = R.new_retrieval_state(max_cases, lib.ct.shape[2])
    fresh = np.ones(max_cases, dtype=np.bool_)
    found = np.zeros(4)
    for _ in range(intervals):
        push_association(hist, meta, values(8))
        flat_out, near_out = np.zeros(2, dtype=np.int64), np.zeros(2, dtype=np.int64)
        flat = R.retrieve_best_case(hist, meta, lib.ct, lib.lengths, lib.meta, fresh, True, sums, clock, scratch,
                                    flat_out)
        near = N.retrieve_near(hist, meta, lib.ct, lib.lengths, lib.meta, lib.index, leaves, found, near_out)
        n, p = int(near_out[0]), int(near_out[1])
        exact = R.similarity_metric(hist, meta, lib.cases, n, p) if n >= 0 else math.inf
        yield (flat, int(flat_out[0]), int(flat_out[1])), (near, n, p), exact
        n = lib.n_cases
        if n and rng.random() < 0.8:
            c = int(rng.integers(0, n))
            length = int(lib.lengths[c])
            if length < max_size and rng.random() < 0.3:
                lib.cases[c, length] = lib.cases[c, length - 1]
                lib.lengths[c] = length + 1
            else:
                lib.cases[c, int(rng.integers(0, length))] = values(8)
            fresh[c] = False
            M.note_change(lib.index, c)
        if n < max_cases and rng.random() < 0.4:
            lib.cases[n, 0] = hist[meta[0]]
            lib.lengths[n] = 1
            lib.meta[0] = n + 1
            fresh[n] = False
            M.note_change(lib.index, n)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10**6), max_cases=st.integers(1, 8), max_size=st.integers(1, 4),
       intervals=st.integers(1, 30), coarse=st.booleans())
def test_with_every_leaf_and_few_positions_it_is_the_flat_scan(seed, max_cases, max_size, intervals, coarse):
    """At most 8 x 4 = 32 positions, the neighbours it takes (NEIGHBOURS_TAKEN): every match is computed."""
    assert max_cases * max_size <= N.NEIGHBOURS_TAKEN
    for flat, near, _ in _searches(seed, max_cases, max_size, intervals, coarse, leaves=10**5):
        assert near == flat


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10**6), max_cases=st.integers(1, 200), max_size=st.integers(1, 15),
       intervals=st.integers(1, 30), coarse=st.booleans(), leaves=st.integers(1, 6))
def test_a_few_leaves_give_a_real_match_never_better_than_the_flat_scans(seed, max_cases, max_size, intervals,
                                                                        coarse, leaves):
    for flat, near, exact in _searches(seed, max_cases, max_size, intervals, coarse, leaves):
        if flat[1] < 0:
            assert near[1] < 0
            continue
        assert near[0] == exact  # the SM of the match it names, computed as the flat scan computes it
        assert near[0] >= flat[0]


def test_larger_libraries_with_a_few_leaves_do_retrieve_other_cases():
    """The approximation is real (so the curve's error is not zero by construction): 300 random cases of 3."""
    others = sum(near[1] != flat[1] for flat, near, _ in _searches(5, 300, 3, 60, False, leaves=1))
    assert others > 0


@pytest.mark.parametrize("selection", ["similar", "goal"])
def test_a_run_with_the_approximate_memory(selection):
    """A run completes with the approximate memory; with every leaf and a library of at most 32 positions
    (8 cases of 4) it gives the flat memory's rows, with either selection (goal-directed selection then
    considers every case)."""
    from sins_cli.model.simulate import run_columns

    got = {}
    for memory in ("flat", "approximate"):
        s = settings_for("sins", "sins.max_cases=8", "sins.max_size=4", f"sins.memory={memory}",
                         "sins.memory_leaves=100000", f"sins.selection={selection}", "world.shortest_path=false")
        cols, lib, _ = run_columns(s, "memory", "c15", [{"clutter": 0.15, "worlds": 20}], 0, "sins")
        got[memory] = cols
    assert got["flat"]["n_cases"][-1] == 8
    for k in got["flat"]:
        if k != "time_ms":
            assert np.array_equal(got["flat"][k], got["approximate"][k], equal_nan=True), k


def test_memory_leaves_enters_a_hash_only_with_the_approximate_memory():
    from sins_cli.config import compose_config
    from sins_cli.run.tasks import plan_tasks, task_hash

    def first(*extra):
        ov = ["experiment=single", "system=sins", *extra]
        t = plan_tasks(compose_config(ov), ov)[0]
        return task_hash(t.settings, t.segments, t.replication, t.sequence, t.stream, t.trace_worlds)

    assert first() == first("sins.memory_leaves=4") == first("sins.memory=flat", "sins.memory_leaves=4")
    assert first("sins.memory=indexed") == first("sins.memory=indexed", "sins.memory_leaves=4")
    assert first("sins.memory=approximate") != first("sins.memory=approximate", "sins.memory_leaves=4")
    assert first("sins.memory=approximate") != first()
