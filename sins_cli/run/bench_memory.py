"""The cost of a case library's size, flat memory against indexed, approximate and columnar (section 4's utility
problem; D91, D94, D97, D99, D100).

``memory_curve`` runs SINS at each library size (``sins.max_cases``) with each memory: first a fill
sequence of worlds, from an empty library, long enough to fill it (the library then stays full:
``sins.replacement=none``), then, with the library it learned, ``worlds`` more worlds whose kernel time is
measured (``time_ms``, D21; the fastest of ``repeats`` runs from the same library). Every size and memory is
filled first, and the repeats run in rounds that time each once, in turn (``timed_rounds``, D101), so that the
two terms of a ratio are timed in the same round, about a second apart, not a fill or more apart. The exact memories
(flat, indexed, columnar) retrieve the same cases (D91, D97), so their rows must be identical but for the
time: ``same_rows`` says whether they were. ``retrieval_us`` times one retrieval alone on the filled library, each after a new
association near one the library holds (a random case's random association with Gaussian noise of
``NOISE`` on each value, clipped to [0, 1], seeded), as a library in use sees. For the indexed memory the
row also gives the leaves and cases its searches visited. For the approximate memory (``sins.memory_leaves``
at its default unless ``extra`` sets it) the row gives its error: on the same retrievals as ``retrieval_us``,
the fraction that returned another case than the flat scan on the same library (the one the approximate memory
learned) and the SM's mean relative excess; over the timed
worlds, its runs' mean steps, solved fraction and virtual collisions (every memory's row has them) beside the
flat memory's; and the matches computed and tree nodes visited per retrieval.
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit

from sins_cli.kernels.memory import new_walk, note_change, prepare_index, retrieve_indexed
from sins_cli.kernels.memory_columns import new_column_sums, prepare_columns, retrieve_columns
from sins_cli.kernels.memory_near import retrieve_near
from sins_cli.kernels.memory_tree import prepare_near
from sins_cli.kernels.retrieval import new_retrieval_state, retrieve_best_case

SIZES = (20, 50, 100, 200, 500, 1000)
NOISE = 0.05  # the spread of a new association around one the library holds (normalised units)


@njit(cache=True)
def _retrieval_loop(hist, hist_meta, ct, lengths, meta, index, rows, mode, changed_every, error, record):
    """One retrieval per row of ``rows`` (each the newest association in turn), flat (mode 0), indexed (1),
    approximate (2, with ``sins.memory_leaves`` ``error``) or columnar (3); every ``changed_every`` calls one case counts as
    changed, as learning leaves one most intervals. ``record`` (float64[rows, 2]: the case and SM of each,
    or of shape (0, 2)) keeps the results."""
    indexed = mode == 1
    cap = hist.shape[0]
    sums, clock, scratch = new_retrieval_state(1 if mode in (1, 3) else ct.shape[0], ct.shape[2])
    fresh = np.ones(ct.shape[0], dtype=np.bool_)
    walk = new_walk(index[2].shape[0], ct.shape[2])
    column_sums = new_column_sums(ct.shape[0] if mode == 3 else 1, ct.shape[2])
    found = np.zeros(4)
    out = np.zeros(2, dtype=np.int64)
    total = 0
    for k in range(rows.shape[0]):
        head = hist_meta[0] + 1
        if head == cap:
            head = 0
        hist_meta[0] = head
        if hist_meta[1] < cap:
            hist_meta[1] += 1
        for d in range(hist.shape[1]):
            hist[head, d] = rows[k, d]
        n = k % meta[0]
        if k % changed_every == 0:
            fresh[n] = False
            if mode > 0:
                note_change(index, n)
        if indexed:
            sm = retrieve_indexed(hist, hist_meta, ct, lengths, meta, index, walk, clock, found, out)
        elif mode == 2:
            sm = retrieve_near(hist, hist_meta, ct, lengths, meta, index, error, found, out)
        elif mode == 3:
            sm = retrieve_columns(hist, hist_meta, ct, lengths, meta, index[-3], index[-1], column_sums, clock,
                                  scratch[1], out)
        else:
            sm = retrieve_best_case(hist, hist_meta, ct, lengths, meta, fresh, True, sums, clock, scratch, out)
        if record.shape[0] > k:
            record[k, 0] = out[0]
            record[k, 1] = sm
        total += out[0]
    return total


def _near_rows(library, calls: int, seed: int = 1993) -> np.ndarray:
    rng = np.random.default_rng(seed)
    n = library.n_cases
    cases = rng.integers(0, n, calls)
    pos = (rng.random(calls) * library.lengths[cases]).astype(np.int64)
    rows = library.cases[cases, pos] + rng.normal(0.0, NOISE, (calls, library.cases.shape[2]))
    return np.clip(rows, 0.0, 1.0)


MODES = {"flat": 0, "indexed": 1, "approximate": 2, "columnar": 3}
EXACT = ("indexed", "columnar")  # the memories that must give the flat memory's rows


def retrieval_us(library, memory: str, calls: int, repeats: int = 3, error: int = 32,
                 record: np.ndarray | None = None) -> float:
    """Microseconds per retrieval on ``library`` (the fastest of ``repeats`` runs of the same seeded calls);
    ``record`` (float64[calls, 2]) receives each call's case and SM."""
    rows = _near_rows(library, calls)
    mode = MODES[memory]
    best = None
    for _ in range(repeats):
        hist = np.zeros_like(library.hist)
        hist_meta = np.array([hist.shape[0] - 1, 0], dtype=np.int64)
        if mode == 1:
            prepare_index(library.index, library.ct, library.lengths, library.meta)
        if mode == 3:
            prepare_columns(library.index[-3], library.ct, library.lengths, library.meta)
        if mode == 2:
            prepare_near(library.index[-2], library.index[-1], library.ct, library.lengths, library.meta)
        args = (hist, hist_meta, library.ct, library.lengths, library.meta, library.index)
        _retrieval_loop(*args, rows[:10], mode, 1, error, np.zeros((0, 2)))
        hist[:] = 0.0  # the timed calls are one world's: its history starts with them, as its sums do
        hist_meta[:] = (hist.shape[0] - 1, 0)
        t0 = time.perf_counter()
        _retrieval_loop(*args, rows, mode, 1, error, record if record is not None else np.zeros((0, 2)))
        us = (time.perf_counter() - t0) / calls * 1e6
        best = us if best is None else min(best, us)
    return best


def _fill(size: int, memory: str, fill: int, extra: list[str]):
    """The settings of one (size, memory) and the library its fill sequence learned (as arrays)."""
    from sins_cli.config import compose_config, settings_of
    from sins_cli.model.library import library_arrays
    from sins_cli.model.simulate import run_columns

    settings = settings_of(compose_config(["experiment=single", "system=sins", "world.shortest_path=false",
                                           f"sins.max_cases={size}", f"sins.memory={memory}", *extra]))
    _, library, _ = run_columns(settings, "bench-memory", "fill", [{"clutter": 0.15, "worlds": fill}], 0, "sins")
    return settings, library_arrays(library)


def _timed(settings, saved: dict, worlds: int):
    """One repeat of the timed worlds from the filled library: (ms per world, the run's columns, its library)."""
    from sins_cli.model.library import library_of_arrays
    from sins_cli.model.simulate import run_columns

    lib = library_of_arrays(saved, copy=True)
    cols, lib, _ = run_columns(settings, "bench-memory", "timed", [{"clutter": 0.15, "worlds": worlds}], 0, "sins",
                               library=lib)
    return float(cols["time_ms"].mean()), cols, lib


def _row(memory: str, settings, saved: dict, best, calls: int) -> dict:
    from sins_cli.model.library import library_of_arrays
    from sins_cli.model.simulate import sins_settings

    ms, cols, lib = best
    library = library_of_arrays(saved)
    record = np.zeros((calls, 2))
    error = int(sins_settings(settings)["memory_leaves"])
    row = {"ms_per_world": ms, "cases": int(library.n_cases), "steps_per_world": float(cols["steps"].mean()),
           "solved": float(np.mean(cols["solved"])), "collisions_per_world": float(cols["virtual_collisions"].mean()),
           "retrieval_us": retrieval_us(library_of_arrays(saved, copy=True), memory, calls, error=error,
                                        record=record)}
    if memory == "approximate":  # its error: the flat scan's retrievals on the same library and rows
        flat = np.zeros((calls, 2))
        retrieval_us(library_of_arrays(saved, copy=True), "flat", calls, repeats=1, record=flat)
        row["other_case"] = float(np.mean(flat[:, 0] != record[:, 0]))
        row["sm_excess"] = float(np.mean((record[:, 1] - flat[:, 1]) / np.maximum(flat[:, 1], 1e-12)))
    meta = lib.index[0]
    if memory == "indexed" and meta[4]:
        row["leaves"] = int(meta[0])
        row["leaves_visited_per_retrieval"] = float(meta[5] / meta[4])
        row["cases_visited_per_retrieval"] = float(meta[7] / meta[4])
    near = lib.index[-2][0]
    if memory == "approximate" and near[5]:
        row["memory_leaves"] = error
        row["matches_computed_per_retrieval"] = float(near[6] / near[5])
        row["nodes_visited_per_retrieval"] = float(near[8] / near[5])
    row["_columns"] = {k: v for k, v in cols.items() if k != "time_ms"}
    return row


def timed_rounds(points: list, filled: dict, worlds: int, repeats: int) -> dict:
    """Each point's fastest of ``repeats`` rounds, a round timing every point once, in turn (D101): the terms of a
    ratio are timed about a second apart in every round, not a fill or more apart, on a host whose speed drifts."""
    best: dict = {}
    for _ in range(repeats):
        for key in points:
            got = _timed(*filled[key], worlds)
            if key not in best or got[0] < best[key][0]:
                best[key] = got
    return best


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(np.asarray(a[k]), np.asarray(b[k]), equal_nan=True)
                                        for k in a)


def memory_curve(quick: bool = False, extra: list[str] | None = None, sizes=SIZES,
                 memories=("flat", "indexed", "approximate", "columnar")) -> dict:
    """One flat mapping (a row each in the bench's table): for each library size and memory,
    ``<size>_<memory>_ms_per_world``, ``_retrieval_us``, ``_over_smallest_flat`` (its time per world over the smallest
    library's in the flat memory), the runs' steps, solved fraction and collisions, the indexed memory's leaves and
    cases visited per retrieval and the approximate memory's error (``_other_case``: the fraction of the timed
    retrievals that returned another case than the flat scan on the same library; ``_sm_excess``: their SM's mean
    relative excess);
    ``<size>_same_rows`` whether the exact memories (indexed, columnar) gave the flat memory's rows; and the
    settings used (15% clutter)."""
    fill, worlds, repeats, calls = (600, 100, 1, 500) if quick else (600, 500, 3, 5000)
    out: dict = {"fill_worlds": fill, "timed_worlds": worlds}
    points = [(size, m) for size in sizes for m in memories]
    filled = {key: _fill(*key, fill, list(extra or [])) for key in points}
    best = timed_rounds(points, filled, worlds, repeats)
    base = None
    for size in sizes:
        point = {m: _row(m, *filled[(size, m)], best[(size, m)], calls) for m in memories}
        columns = {m: row.pop("_columns") for m, row in point.items()}
        exact = [m for m in EXACT if m in point]
        if exact:
            out[f"{size}_same_rows"] = all(_same(columns["flat"], columns[m]) for m in exact)
        base = point["flat"]["ms_per_world"] if base is None else base
        for m, row in point.items():
            row["over_smallest_flat"] = row["ms_per_world"] / base
            out.update({f"{size}_{m}_{k}": v for k, v in row.items()})
    return out
