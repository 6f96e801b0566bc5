"""The batched paths give the numbers of the one-world-at-a-time paths, bit for bit.

numpy's SeedSequence / PCG64 re-done in numba (kernels.seeds), the world generator in numba
(kernels.worldgen), the packed worlds (model.packed) and the batched control loop
(kernels.batch) against numpy, ``world.generate_world``, ``math.hypot`` and a row-by-row loop
over ``control.navigate``.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from sins_cli.config import compose_config, settings_of
from sins_cli.kernels import control as S
from sins_cli.kernels import seeds as K
from sins_cli.kernels import worldgen as G
from sins_cli.kernels.clock import monotonic_ns
from sins_cli.kernels.records import OUTCOME, new_record
from sins_cli.kernels.rng import seed_state
from sins_cli.kernels.shortest import shortest_of_world
from sins_cli.model import packed as P
from sins_cli.model.library import new_library
from sins_cli.model.names import AttrDict
from sins_cli.model.seeding import label_key, system_seed, world_seed, world_seed_sequence
from sins_cli.model.simulate import build_kernel, iter_worlds, new_bandit, run_columns, run_sequence, scene_of
from sins_cli.model.world import generate_world


def settings_for(system: str, *extra: str) -> dict:
    return settings_of(compose_config(["experiment=single", f"system={system}", *extra]))


@pytest.mark.parametrize("root", [0, 7, 2 ** 40 + 3, 2 ** 63 - 1])
def test_seeds_are_numpys(root):
    n = 30
    seeds = np.zeros(n, dtype=np.int64)
    states = np.zeros((n, 4), dtype=np.uint64)
    K.sequence_seeds(root, label_key("set1"), label_key("c15"), 3, n, seeds, states)
    systems = np.zeros(n, dtype=np.int64)
    K.system_states(seeds, label_key("static15"), systems)
    for i in range(n):
        ws = world_seed(root, "set1", "c15", 3, i)
        assert seeds[i] == ws
        assert systems[i] == seed_state(system_seed(ws, "static15"))[0]
        rng = np.random.Generator(np.random.PCG64(world_seed_sequence(ws)))
        state = states[i].copy()
        assert np.array_equal(rng.random(50), [K.next_double(state) for _ in range(50)])


def test_pythons_hypot():
    rng = np.random.default_rng(5)
    a = rng.uniform(-60.0, 60.0, 20000)
    b = rng.uniform(-60.0, 60.0, 20000)
    a[:100] *= 1e-310  # subnormal
    b[100:200] = 0.0
    ours = [G.py_hypot(x, y) for x, y in zip(a, b)]
    assert ours == [math.hypot(x, y) for x, y in zip(a, b)]
    # the C library's hypot rounds otherwise now and then: the port is needed
    assert any(np.hypot(x, y) != math.hypot(x, y) for x, y in zip(a, b))
    assert G.py_hypot.py_func(3.0, 4.0) == 5.0 and math.isinf(G.py_hypot(math.inf, 1.0))


@pytest.mark.parametrize("n", [0, 1, 2, 19, 20, 21, 64, 1000])
def test_stable_order_is_a_stable_argsort(n):
    """``arrays.stable_order`` (the shortest path's sort) is numpy's and numba's stable argsort,
    ties and NaNs (last) included, jitted and as Python."""
    from sins_cli.kernels.arrays import stable_order

    rng = np.random.default_rng(n)
    key = rng.integers(-3, 4, n) * 8.0 + rng.choice([-1.0, 0.0, 0.5, -0.0], n)
    key[rng.random(n) < 0.1] = np.nan
    want = np.argsort(key, kind="mergesort")
    assert np.array_equal(stable_order(key), want)
    assert np.array_equal(stable_order.py_func(key), want)


@pytest.mark.parametrize("clutter,overlap", [(0.15, True), (0.5, True), (0.5, False), (0.0, True)])
def test_packed_worlds_are_generate_worlds(clutter, overlap):
    settings = settings_for("static15", f"world.allow_overlap={str(overlap).lower()}")
    segments = [{"clutter": clutter, "worlds": 25}, {"clutter": 0.3, "worlds": 5}]
    P.clear_cache()
    packed = P.random_worlds(settings, "test-fast", "c", segments, 2)
    again = P.random_worlds(settings, "test-fast", "c", segments, 2)
    assert again is packed  # kept: the next system of the replication reuses it
    for index, ws, world in iter_worlds(settings, "test-fast", "c", segments, 2):
        k = packed.which[index]
        sl = slice(packed.offsets[k], packed.offsets[k + 1])
        assert packed.world_seeds[index] == ws
        assert np.array_equal(packed.obs_x[sl], world.obs_x) and np.array_equal(packed.obs_y[sl], world.obs_y)
        assert np.array_equal(packed.obs_r[sl], world.obs_r)
        assert np.array_equal(packed.scenes[k]["start"], world.start)
        assert np.array_equal(packed.scenes[k]["goal"], world.goal)
        assert packed.achieved[k] == world.achieved_clutter and packed.clutter[k] == world.clutter
        assert packed.optimal[k] == world.optimal_distance


def test_the_slow_generator_gives_the_same_packed_worlds():
    settings = settings_for("static15")
    wcfg = {k: settings["world"][k] for k in P.GENERATION_KEYS}
    segments = [{"clutter": 0.5, "worlds": 6}]
    fast = P._generated(wcfg, 3, "s", "q", 1, segments)
    slow = P._generated_slowly(wcfg, 3, "s", "q", 1, segments)
    for name in ("offsets", "obs_x", "obs_y", "obs_r", "clutter", "achieved", "optimal", "which", "world_seeds"):
        assert np.array_equal(getattr(fast, name), getattr(slow, name)), name
    assert fast.scenes.tobytes() == slow.scenes.tobytes()


def rows_one_by_one(settings, experiment, sequence, segments, replication, label):
    """The row-by-row reference: each world generated by numpy, run by ``control.navigate``, one dict."""
    kernel = build_kernel(settings)
    library = new_library(int(settings["sins"]["max_cases"]), int(settings["sins"]["max_size"]))
    peer = new_bandit(settings) if settings["system"]["kind"] == "bandit" else S.no_peer()
    rows = []
    for index, ws, world in iter_worlds(settings, experiment, sequence, segments, replication):
        out = new_record(OUTCOME)
        S.navigate((world.obs_x, world.obs_y, world.obs_r), scene_of(world), kernel, library.arrays(), peer,
                   seed_state(system_seed(ws, label)), np.zeros((1, 6)), out)
        out = out[0]
        shortest = shortest_of_world(world)
        rows.append({
            "clutter": float(world.clutter), "achieved_clutter": float(world.achieved_clutter),
            "n_obstacles": int(world.obs_x.shape[0]), "world_index": index, "world_seed": ws,
            "solved": bool(out.solved), "steps": int(out.steps), "distance": float(out.distance),
            "optimal_distance": world.optimal_distance,
            "actual_optimal_ratio": float(out.distance) / world.optimal_distance,
            "shortest_distance": shortest,
            "actual_shortest_ratio": float(out.distance) / shortest if 0.0 < shortest < math.inf else math.nan,
            "virtual_collisions": int(out.collisions), "time_ms": 0.0, "retrievals": int(out.retrievals),
            "created": int(out.created), "reinforced": int(out.reinforced), "explored": int(out.explored),
            "extended": int(out.extended), "n_cases": int(library.meta[0]),
            "mean_case_length": float(library.lengths[: library.meta[0]].mean()) if library.meta[0] else 0.0,
        })
    return rows


def same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a):
        return math.isnan(b)
    return type(a) is type(b) and a == b


@pytest.mark.parametrize("system", ["static15", "random", "sins", "lm", "bandit"])
def test_array_built_rows_are_the_dict_built_rows(system):
    settings = settings_for(system, "sins.max_cases=5", "sins.max_size=4")
    segments = [{"clutter": 0.5, "worlds": 6}, {"clutter": 0.15, "worlds": 4}]
    expected = rows_one_by_one(settings, "test-fast", "rows", segments, 1, system)
    rows, _, traces = run_sequence(settings, "test-fast", "rows", segments, 1, system, trace_worlds=(2, 9))
    assert len(rows) == len(expected) and sorted(traces) == [2, 9]
    for got, want in zip(rows, expected):
        assert list(got) == list(want)
        for key in want:
            assert key == "time_ms" or same(got[key], want[key]), (key, got[key], want[key])
    columns, _, _ = run_columns(settings, "test-fast", "rows", segments, 1, system)
    assert all(isinstance(v, np.ndarray) for v in columns.values())
    assert columns["steps"].dtype == np.int64 and columns["solved"].dtype == np.bool_


def test_a_traced_world_is_the_untraced_world():
    settings = settings_for("sins")
    segments = [{"clutter": 0.5, "worlds": 5}]
    plain, _, _ = run_columns(settings, "test-fast", "trace", segments, 0, "sins")
    traced, _, traces = run_columns(settings, "test-fast", "trace", segments, 0, "sins", trace_worlds=(0, 3, 4))
    for key in plain:
        if key != "time_ms":
            assert np.array_equal(plain[key], traced[key], equal_nan=True), key
    assert traces[3].shape == (traced["steps"][3] + 1, 8)


def test_the_clock_is_perf_counter():
    from numba import njit

    @njit
    def now():
        return monotonic_ns()

    a = time.perf_counter_ns()
    b = now()
    c = time.perf_counter_ns()
    assert a <= b <= c


def test_rows_table_is_from_pandas():
    from sins_cli.run import store
    from sins_cli.run.tasks import plan_tasks, run_task

    overrides = ["experiment=set1", "worlds=6", "replications=1"]
    cfg = compose_config(overrides)
    results = [run_task(t) for t in plan_tasks(cfg, overrides)[:6]]
    store._SCHEMAS.clear()
    for r in results:
        r.rows.loc[2, "shortest_distance"] = math.nan  # a NaN becomes a null, as pandas' conversion makes it
        fast = store.rows_table(r.rows, {"k": 1})
        slow = store._pandas_table(r.rows)
        assert fast.equals(slow) and fast.column("shortest_distance").null_count >= 1
        assert fast.schema.metadata[b"pandas"] == slow.schema.metadata[b"pandas"]
    assert len(store._SCHEMAS) >= 1
