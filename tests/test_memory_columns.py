"""The columnar case memory (sins_cli/kernels/memory_columns.py, D97): the flat scan laid out position by position.
It retrieves exactly the flat scan's (SM, n, p), ties included, on random libraries whose cases change, grow,
shrink and appear between searches; its slots stay ordered by length; a run gives the flat memory's rows, with
the paper's selection and with goal-directed selection."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sins_cli.kernels import memory as M
from sins_cli.kernels import memory_columns as C
from sins_cli.kernels import retrieval as R

from helpers import make_history, make_library, push_association, random_library, random_values, settings_for
from test_memory_index import scan_oracle


class Columnar:
    """One world's searches through the columnar layout of ``lib``, as the control loop makes them."""

    def __init__(self, lib):
        self.lib = lib
        self.cols = lib.index[-3]
        C.prepare_columns(self.cols, lib.ct, lib.lengths, lib.meta)
        self.sums = C.new_column_sums(lib.cases.shape[0], lib.ct.shape[2])
        self.clock = np.zeros(1, dtype=np.int64)
        self.row = np.zeros(lib.ct.shape[2] + 4)

    def __call__(self, hist, meta):
        out = np.zeros(2, dtype=np.int64)
        lib = self.lib
        sm = C.retrieve_columns(hist, meta, lib.ct, lib.lengths, lib.meta, self.cols, lib.index[-1], self.sums,
                                self.clock, self.row, out)
        return sm, (int(out[0]), int(out[1]))


def layout_holds(lib) -> bool:
    """Every case in one slot, the slots ordered by length (longest first) and ``count`` their tally."""
    meta, slot_of, case_at, slen, count = lib.index[-3][:5]
    n = lib.n_cases
    slots = int(meta[1])
    lengths = lib.lengths[:n]
    return (slots == n and sorted(slot_of[:n].tolist()) == list(range(n))
            and all(case_at[slot_of[k]] == k for k in range(n))
            and np.array_equal(slen[:slots], lengths[case_at[:slots]])
            and all(slen[k] >= slen[k + 1] for k in range(slots - 1))
            and all(count[q] == int((lengths > q).sum()) for q in range(len(count))))


def test_the_changes_limit_is_the_indexs():
    assert C.CHANGED_MAX == M.CHANGED


def test_an_empty_library_retrieves_nothing():
    hist, meta = make_history(np.zeros((1, 8)), capacity=3)
    lib = make_library([], max_cases=5, max_size=3)
    sm, where = Columnar(lib)(hist, meta)
    assert where == (-1, -1) and sm == np.inf


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10**6), max_cases=st.integers(1, 90), max_size=st.integers(1, 17),
       intervals=st.integers(1, 30), coarse=st.booleans(), burst=st.booleans())
def test_the_columns_retrieve_the_flat_scans_case_ties_included(seed, max_cases, max_size, intervals, coarse, burst):
    """Random libraries, partly filled, histories from one association up, cases changed, extended, shortened
    and created between searches (with ``burst``, sometimes more changes than the list holds, which rebuilds the
    layout): (SM, n, p) is the scan's over similarity_metric and the flat memory's, bit for bit, and the layout
    stays ordered. Coarse values (quarters) make ties common."""
    rng = np.random.default_rng(seed)
    values = random_values(rng, coarse)
    lib = random_library(rng, values, max_cases, max_size)
    hist, meta = make_history(np.zeros((0, 8)), capacity=max_size)
    columns = Columnar(lib)
    sums, clock, scratch = R.new_retrieval_state(max_cases, lib.ct.shape[2])
    fresh = np.ones(max_cases, dtype=np.bool_)
    for _ in range(intervals):
        push_association(hist, meta, values(8))
        flat_out = np.zeros(2, dtype=np.int64)
        flat = R.retrieve_best_case(hist, meta, lib.ct, lib.lengths, lib.meta, fresh, True, sums, clock, scratch,
                                    flat_out)
        got = columns(hist, meta)
        assert got == scan_oracle(hist, meta, lib) == (flat, (int(flat_out[0]), int(flat_out[1])))
        assert layout_holds(lib)
        n = lib.n_cases
        for _ in range(int(rng.integers(9, 14)) if burst and rng.random() < 0.2 else 1):
            if n and rng.random() < 0.8:
                c = int(rng.integers(0, n))
                length = int(lib.lengths[c])
                r = rng.random()
                if length < max_size and r < 0.3:
                    lib.cases[c, length] = lib.cases[c, length - 1]
                    lib.lengths[c] = length + 1
                elif length > 1 and r < 0.45:  # a case made shorter (a replacement reuses its slot)
                    lib.lengths[c] = int(rng.integers(1, length))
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


def test_goal_selection_reads_the_flat_scans_sums():
    """``column_row`` gives every case's sums of the last search as the flat memory's buffer holds them."""
    rng = np.random.default_rng(3)
    lib = make_library([rng.uniform(size=(rng.integers(1, 7), 8)) for _ in range(40)], max_cases=50, max_size=6)
    hist, meta = make_history(np.zeros((0, 8)), capacity=6)
    columns = Columnar(lib)
    for _ in range(4):  # a world's first four intervals, one search each
        meta[0] = (meta[0] + 1) % 6
        meta[1] = min(meta[1] + 1, 6)
        hist[meta[0]] = rng.uniform(size=8)
        columns(hist, meta)
    sums, clock, scratch = R.new_retrieval_state(50, lib.ct.shape[2])
    R.retrieve_best_case(hist, meta, lib.ct, lib.lengths, lib.meta, np.zeros(50, dtype=np.bool_), True, sums, clock,
                         scratch, np.zeros(2, dtype=np.int64))
    row = np.zeros(lib.ct.shape[2] + 4)
    for n in range(40):
        length = int(lib.lengths[n])
        C.column_row(columns.cols, columns.sums, columns.clock, n, length, row)
        assert np.array_equal(row[:length], sums[0, n, 1:length + 1])


@pytest.mark.parametrize("extra", [[], ["sins.selection=goal"]])
def test_a_run_with_the_columnar_memory_gives_the_flat_memorys_rows(extra):
    """Exact retrieval means the same run: every column but the kernel's time, with a library that fills."""
    from sins_cli.model.simulate import run_columns

    got = {}
    for memory in ("flat", "columnar"):
        s = settings_for("sins", "sins.max_cases=60", f"sins.memory={memory}", "world.shortest_path=false", *extra)
        got[memory], _, _ = run_columns(s, "memory", "c50", [{"clutter": 0.5, "worlds": 30}], 0, "sins")
    assert got["flat"]["n_cases"][-1] == 60
    for k in got["flat"]:
        if k != "time_ms":
            assert np.array_equal(got["flat"][k], got["columnar"][k], equal_nan=True), k


def test_the_benchmarks_retrievals_are_the_flat_scans():
    """``sins bench``'s retrieval timing, columnar, retrieves what the flat scan does on the same calls."""
    from sins_cli.run.bench_memory import retrieval_us

    rng = np.random.default_rng(11)
    lib = make_library([rng.uniform(size=(rng.integers(1, 5), 8)) for _ in range(60)], max_cases=80, max_size=6)
    records = {}
    for memory in ("flat", "columnar"):
        records[memory] = np.zeros((200, 2))
        retrieval_us(lib, memory, 200, repeats=1, record=records[memory])
    assert np.array_equal(records["flat"], records["columnar"]) and len(set(records["flat"][:, 0])) > 5
