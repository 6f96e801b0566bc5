"""The columnar case memory (sins_cli/kernels/memory_columns.py, D97, D99): the flat scan laid out position by
position, its sums in float32 choosing the cases computed exactly. It retrieves exactly the flat scan's (SM, n, p),
ties included, on random libraries whose cases change, grow, shrink and appear between searches, with values
that float32 cannot tell apart; its float32 sums stay within their proved bound of the flat scan's, which is
not loose; its slots stay ordered by length; a run gives the flat memory's rows, with the paper's selection and
with goal-directed selection."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sins_cli.kernels import memory as M
from sins_cli.kernels import memory_columns as C
from sins_cli.kernels import retrieval as R

from helpers import make_history, make_library, push_association, random_library, random_values, settings_for
from test_memory_index import scan_oracle


def near_values(rng):
    """values(shape): quarters moved by at most 1e-9, kept in [0, 1]."""
    coarse = random_values(rng, True)

    def values(shape):
        return np.clip(coarse(shape) + rng.uniform(-1e-9, 1e-9, size=shape), 0.0, 1.0)
    return values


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
        self.last = sm, (int(out[0]), int(out[1]))
        return self.last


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
@given(seed=st.integers(0, 10**6), max_cases=st.integers(1, 200), max_size=st.integers(1, 17),
       intervals=st.integers(1, 30), kind=st.sampled_from(["uniform", "coarse", "near"]), burst=st.booleans())
def test_the_columns_retrieve_the_flat_scans_case_ties_included(seed, max_cases, max_size, intervals, kind, burst):
    """Random libraries, partly filled, histories from one association up, cases changed, extended, shortened
    and created between searches (with ``burst``, sometimes more changes than the list holds, which rebuilds the
    layout): (SM, n, p) is the scan's over similarity_metric and the flat memory's, bit for bit, and the layout
    stays ordered. Coarse values (quarters) make ties common; near ones (quarters moved by 1e-9 at most) make
    matches that only float64 tells apart, so that the float32 sums cannot choose alone."""
    rng = np.random.default_rng(seed)
    values = near_values(rng) if kind == "near" else random_values(rng, kind == "coarse")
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


def _world(lib, rows):
    """A world's searches over ``rows`` (one per interval), through the columnar memory and the flat scan;
    yields after each (the columnar state, the flat scan's sums of that search)."""
    max_cases = lib.cases.shape[0]
    hist, meta = make_history(np.zeros((0, 8)), capacity=lib.cases.shape[1])
    columns = Columnar(lib)
    sums, clock, scratch = R.new_retrieval_state(max_cases, lib.ct.shape[2])
    fresh = np.ones(max_cases, dtype=np.bool_)
    for row in rows:
        push_association(hist, meta, row)
        flat_out = np.zeros(2, dtype=np.int64)
        flat = R.retrieve_best_case(hist, meta, lib.ct, lib.lengths, lib.meta, fresh, True, sums, clock, scratch,
                                    flat_out)
        assert columns(hist, meta) == (flat, (int(flat_out[0]), int(flat_out[1])))
        yield columns, sums[(clock[0] - 1) & 1]


@pytest.mark.parametrize("scale", [1.0, 3.0])
def test_the_float32_sums_stay_within_their_bound(scale):
    """After every search, each case's float32 sum at each p is at most ``filter_bound`` of the flat scan's
    (float64) sum: the one fact the exact choice rests on. Controls: the float32 sums do err (some is above the
    flat scan's, so a bound of no error fails), and the bound is not loose (the worst error seen is at least a
    thousandth of the room it allows)."""
    rng = np.random.default_rng(5)
    n = 150
    lib = make_library([rng.uniform(size=(rng.integers(1, 9), 8)) * scale for _ in range(n)], max_cases=n,
                       max_size=8)
    worst, above = 0.0, 0
    for columns, flat in _world(lib, rng.uniform(size=(40, 8)) * scale):
        cols = columns.cols
        f32 = columns.sums[(columns.clock[0] - 1) & 1]
        for c in range(n):
            slot = cols[1][c]
            for p in range(int(lib.lengths[c])):
                exact, got = flat[c, p + 1], float(f32[p + 1, slot])
                bound = C.filter_bound(exact, p + 1.0, cols[9][1])
                assert got <= bound, (c, p, exact, got, bound)
                above += got > exact
                worst = max(worst, (got - exact) / (bound - exact))
    assert above > 0
    assert worst > 1e-3


@pytest.mark.parametrize("order", [0, 1])
def test_matches_float32_cannot_tell_apart_are_chosen_exactly(order):
    """Two cases whose values differ by 1e-9, the same in float32: their float32 sums tie, and the exact
    refinement still returns the flat scan's case (the exact match), whichever slot comes first."""
    base = np.full((1, 8), 0.3)
    near = base.copy()
    near[0, 3] += 1e-9
    lib = make_library([near, base] if order == 0 else [base, near], max_cases=2, max_size=1)
    (columns, flat), = _world(lib, base)
    f32 = columns.sums[0]
    assert f32[1, 0] == f32[1, 1] and flat[order, 1] > 0.0  # float32 cannot choose; float64 can
    sm, where = columns.last
    assert sm == 0.0 and where == (1 - order, 0)


def test_values_beyond_the_float32_scale_are_searched_exactly():
    """Values far outside [0, 1] (beyond ``SCALE_MAX``): every case is a candidate, and the choice stays the
    flat scan's."""
    rng = np.random.default_rng(8)
    lib = make_library([rng.uniform(size=(rng.integers(1, 5), 8)) * 1e7 for _ in range(30)], max_cases=30,
                       max_size=5)
    for columns, _ in _world(lib, rng.uniform(size=(12, 8)) * 1e7):
        assert columns.cols[9][1] > C.SCALE_MAX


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


def _newest_first(hist, meta, cases, n, p):
    """(p + 1) SM of case n at p with its pairs summed newest first: the same terms in the other order."""
    total = 0.0
    for i in range(min(p, int(meta[1]) - 1) + 1):
        total += float(((hist[(meta[0] - i) % hist.shape[0]] - cases[n, p - i]) ** 2).sum())
    return total


def test_exact_sum_is_the_flat_scans_value_at_one_position():
    """``exact_sum`` (n, p) is bit for bit recompute_row's row[p] and similarity_sum's, for every case and position
    of random libraries, with histories shorter and longer than the cases. Control: the same pairs summed
    newest first differ from it in the last bits on some of the same inputs, so the equality is not the
    values' accident."""
    rng = np.random.default_rng(5)
    differ = checked = 0
    for _ in range(30):
        lib = random_library(rng, random_values(rng, False), 12, 9)
        hist, meta = make_history(np.zeros((0, 8)), capacity=9)
        for _ in range(int(rng.integers(1, 12))):
            push_association(hist, meta, rng.uniform(size=8))
        row = np.zeros(lib.ct.shape[2] + 4)
        for n in range(lib.n_cases):
            R.recompute_row(hist, meta, lib.ct, n, lib.lengths[n], row)
            for p in range(lib.lengths[n]):
                got = R.exact_sum(hist, meta, lib.ct, n, p)
                assert got == row[p] == R.similarity_sum(hist, meta, lib.cases, n, p)
                differ += _newest_first(hist, meta, lib.cases, n, p) != got
                checked += 1
    assert checked > 200 and differ > 0


@pytest.mark.parametrize("slots", [1, 20, 33, 1000])
def test_the_float32_rows_start_on_cache_lines(slots):
    """Every row of the values and of a world's sums starts on a 64-byte boundary, the slots padded to 16.
    Control: numpy's own array of 20 slots (rows of 80 bytes) has rows that do not."""
    V = C.new_columns(slots, 8)[5]
    sums = C.new_column_sums(slots, 8)
    for a in (V, sums):
        assert a.shape[2] >= slots and a.shape[2] % 16 == 0
        assert all(a[i, j].ctypes.data % 64 == 0 for i in range(a.shape[0]) for j in range(a.shape[1]))
    plain = np.zeros((8, 8, 20), dtype=np.float32)
    assert any(plain[i, j].ctypes.data % 64 for i in range(8) for j in range(8))


def test_a_least_sum_its_case_no_longer_holds_is_taken_again():
    """The least sum of a position can be one its case stops holding: the case changed, the shift added the new
    pair to the sum the old values gave, and the case's sums recomputed exactly replaced it. 160 cases of two
    associations fill the library (more than ``TAIL_SLOTS``: each position's shift vectorised); case 7 matches
    E exactly at p = 1 unless its first association is moved far from E between the two searches. Then the
    second search is still the scan's over similarity_metric, and the least it keeps for p = 1 is the least sum
    the slots hold, not the stale 0. Control: the same library left unchanged matches case 7 at p = 1, with SM 0."""
    rng = np.random.default_rng(3)
    a, b = np.full(8, 0.2), np.full(8, 0.7)
    cases = [rng.uniform(0.4, 1.0, size=(2, 8)) for _ in range(160)]
    cases[7] = np.array([a, b])
    assert len(cases) > C.TAIL_SLOTS
    for change in (False, True):
        lib = make_library(cases, max_cases=160, max_size=2)
        hist, meta = make_history(np.zeros((0, 8)), capacity=2)
        columns = Columnar(lib)
        push_association(hist, meta, a)
        columns(hist, meta)
        if change:
            lib.cases[7, 0] = np.full(8, 1.0)
            M.note_change(lib.index, 7)
        push_association(hist, meta, b)
        got = columns(hist, meta)
        assert got == scan_oracle(hist, meta, lib)
        assert (got == (0.0, (7, 1))) != change
    held = columns.sums[1][2, :160]
    assert held.min() > 0.0 and columns.cols[7][1] == held.view(np.int32).min()
