"""The indexed case memory (sins_cli/kernels/memory.py, D91): it retrieves exactly the flat scan's case,
ties included, on random libraries that change between searches; a run gives the flat memory's rows; the
key reaches 1,000 cases and, at its paper reading, no config hash."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sins_cli.config import ConfigError, compose_config
from sins_cli.kernels import memory as M
from sins_cli.kernels import retrieval as R

from helpers import make_history, make_library, push_association, random_library, random_values, settings_for


def scan_oracle(hist, meta, lib):
    """The paper's search written out: every SM by similarity_metric, in (n, p) order with a strict <."""
    best, where = math.inf, (-1, -1)
    for n in range(lib.n_cases):
        for p in range(int(lib.lengths[n])):
            sm = R.similarity_metric(hist, meta, lib.cases, n, p)
            if sm < best:
                best, where = sm, (n, p)
    return best, where


class Indexed:
    """One world's searches through the index of ``lib``, as the control loop makes them."""

    def __init__(self, lib, fn=None):
        self.lib = lib
        M.prepare_index(lib.index, lib.ct, lib.lengths, lib.meta)
        self.walk = M.new_walk(lib.index[2].shape[0], lib.ct.shape[2])
        self.clock = np.zeros(1, dtype=np.int64)
        self.found = np.zeros(4)
        self.fn = fn or M.retrieve_indexed

    def __call__(self, hist, meta):
        out = np.zeros(2, dtype=np.int64)
        lib = self.lib
        sm = self.fn(hist, meta, lib.ct, lib.lengths, lib.meta, lib.index, self.walk, self.clock, self.found, out)
        return sm, (int(out[0]), int(out[1]))


def test_a_hand_built_library_by_the_index():
    # E(0) = 0.5 everywhere, E(1) = 0.2: case 2 matches perfectly at p = 1, case 0 never
    hist, meta = make_history([[0.5] * 8, [0.2] * 8], capacity=4)
    cases = [np.zeros((2, 8)), np.full((1, 8), 0.6), np.array([[0.2] * 8, [0.5] * 8, [0.9] * 8])]
    lib = make_library(cases + [np.ones((3, 8))] * 40, max_cases=60, max_size=4)
    sm, where = Indexed(lib)(hist, meta)
    assert (sm, where) == (0.0, (2, 1))
    # with the perfect case gone, case 1's (0.5 - 0.6)^2 x 8 = 0.08 at p = 0 is the best
    lib.cases[2] = 1.0
    M.note_change(lib.index, 2)
    sm, where = Indexed(lib)(hist, meta)
    assert where == (1, 0) and sm == pytest.approx(0.08)


def test_an_empty_library_retrieves_nothing():
    hist, meta = make_history(np.zeros((1, 8)), capacity=3)
    lib = make_library([], max_cases=5, max_size=3)
    sm, where = Indexed(lib)(hist, meta)
    assert where == (-1, -1) and math.isinf(sm)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10**6), max_cases=st.integers(1, 90), max_size=st.integers(1, 17),
       intervals=st.integers(1, 30), coarse=st.booleans())
def test_the_index_retrieves_the_flat_scans_case_ties_included(seed, max_cases, max_size, intervals, coarse):
    """Random libraries, partly filled, with histories from one association up (so SM is taken past the
    history), cases reinforced, extended and created between searches: the index's (SM, n, p) is the scan's
    over similarity_metric and the flat memory's, bit for bit. Coarse values (quarters) make ties common."""
    rng = np.random.default_rng(seed)
    values = random_values(rng, coarse)
    lib = random_library(rng, values, max_cases, max_size)
    hist, meta = make_history(np.zeros((0, 8)), capacity=max_size)
    index = Indexed(lib)
    sums, clock, scratch = R.new_retrieval_state(max_cases, lib.ct.shape[2])
    fresh = np.ones(max_cases, dtype=np.bool_)
    for _ in range(intervals):
        push_association(hist, meta, values(8))
        flat_out = np.zeros(2, dtype=np.int64)
        flat = R.retrieve_best_case(hist, meta, lib.ct, lib.lengths, lib.meta, fresh, True, sums, clock, scratch,
                                    flat_out)
        got = index(hist, meta)
        assert got == scan_oracle(hist, meta, lib) == (flat, (int(flat_out[0]), int(flat_out[1])))
        # learning between two searches: one case moved (or extended), now and then a new one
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


def test_a_leafs_bound_is_below_every_case_it_holds():
    rng = np.random.default_rng(7)
    lib = make_library([rng.uniform(size=(rng.integers(1, 6), 8)) for _ in range(50)], max_cases=50, max_size=5)
    hist, meta = make_history(rng.uniform(size=(3, 8)), capacity=5)
    index = Indexed(lib)
    index(hist, meta)
    members, count, least = lib.index[2], lib.index[3], index.walk[2]
    assert lib.index[0][0] > 1  # more than one leaf, so something can be pruned
    for leaf in range(lib.index[0][0]):
        sms = [R.similarity_metric(hist, meta, lib.cases, n, p) for n in members[leaf, :count[leaf]]
               for p in range(int(lib.lengths[n]))]
        assert least[leaf] <= min(sms)


def test_the_jitted_index_and_its_python_twin_agree():
    rng = np.random.default_rng(3)
    cases = [np.round(rng.uniform(size=(rng.integers(1, 4), 8)) * 4) / 4 for _ in range(30)]
    hist, meta = make_history(np.round(rng.uniform(size=(2, 8)) * 4) / 4, capacity=4)
    jit = Indexed(make_library(cases, max_size=4))(hist, meta)
    twin = Indexed(make_library(cases, max_size=4), fn=M.retrieve_indexed.py_func)(hist, meta)
    assert jit == twin


def test_a_run_with_the_indexed_memory_gives_the_flat_memorys_rows():
    """Exact retrieval means the same run: every column but the kernel's time, world after world, with a
    library that fills (60 cases: several leaves, new cases placed and leaves rebuilt)."""
    from sins_cli.model.simulate import run_columns

    got = {}
    for memory in ("flat", "indexed"):
        s = settings_for("sins", "sins.max_cases=60", f"sins.memory={memory}", "world.shortest_path=false")
        cols, lib, _ = run_columns(s, "memory", "c15", [{"clutter": 0.15, "worlds": 40}], 0, "sins")
        got[memory] = cols
    assert got["flat"]["n_cases"][-1] == 60
    for k in got["flat"]:
        if k != "time_ms":
            assert np.array_equal(got["flat"][k], got["indexed"][k], equal_nan=True), k


def test_max_cases_reaches_1000():
    assert compose_config(["experiment=single", "sins.max_cases=1000", "sins.memory=indexed"]).sins.max_cases == 1000
    with pytest.raises(ConfigError, match="sins.max_cases"):
        compose_config(["experiment=single", "sins.max_cases=1001"])
    with pytest.raises(ConfigError, match="sins.memory"):
        compose_config(["experiment=single", "sins.memory=tree"])


def test_the_memory_enters_a_hash_only_away_from_the_flat_memory():
    from sins_cli.run.tasks import task_hash

    def first(*extra):
        from sins_cli.run.tasks import plan_tasks

        ov = ["experiment=single", "system=sins", *extra]
        t = plan_tasks(compose_config(ov), ov)[0]
        return task_hash(t.settings, t.segments, t.replication, t.sequence, t.stream, t.trace_worlds)

    assert first() == first("sins.memory=flat")
    assert first() != first("sins.memory=indexed")
