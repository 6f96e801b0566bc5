"""The navigation module (section 2.2): motor schemas, the step, worlds, estimators."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sins_cli.kernels import navigation as nav
from sins_cli.kernels import control as S
from sins_cli.kernels.records import OUTCOME, new_record
from sins_cli.model.library import new_library
from sins_cli.kernels.rng import next_uniform, seed_state
from sins_cli.model.simulate import build_kernel, run_sequence, scene_of, simulate_world
from sins_cli.model.world import World, generate_world

from helpers import settings_for


def one_obstacle():
    return np.array([0.0]), np.array([0.0]), np.array([1.0])


@pytest.mark.parametrize("fn", [nav.avoid_static_obstacle, nav.avoid_static_obstacle.py_func])
def test_repulsion_inside_margin_inside_sphere_and_beyond(fn):
    ox, oy, orad = one_obstacle()
    out = np.zeros(2)
    # r = 1, margin 0.5, sphere 2: inside the margin the repulsion is "infinite"
    fn(1.2, 0.0, ox, oy, orad, 0.5, 2.0, out)
    assert out[0] == nav.INFINITE_REPULSION and out[1] == 0.0
    # inside the sphere: (S - (d - r - m)) / S = (2 - (2.5 - 1.5)) / 2 = 0.5, away from the centre
    fn(2.5, 0.0, ox, oy, orad, 0.5, 2.0, out)
    assert out == pytest.approx([0.5, 0.0])
    fn(0.0, -2.0, ox, oy, orad, 0.5, 2.0, out)
    assert out == pytest.approx([0.0, -0.75])
    # beyond r + m + S = 3.5: nothing
    fn(3.6, 0.0, ox, oy, orad, 0.5, 2.0, out)
    assert out[0] == 0.0 and out[1] == 0.0


def test_repulsions_of_two_obstacles_add():
    out = np.zeros(2)
    nav.avoid_static_obstacle(0.0, 0.0, np.array([2.5, -2.5]), np.array([0.0, 0.0]), np.array([1.0, 1.0]), 0.5,
                              2.0, out)
    assert out == pytest.approx([0.0, 0.0], abs=1e-12)
    nav.avoid_static_obstacle(0.0, 0.0, np.array([2.5, 0.0]), np.array([0.0, 3.0]), np.array([1.0, 1.0]), 0.5,
                              2.0, out)
    # from (2.5, 0): magnitude 0.5 towards -x; from (0, 3): d = 3, magnitude 0.25 towards -y
    assert out == pytest.approx([-0.5, -0.25])


@pytest.mark.parametrize("fn", [nav.move_to_goal, nav.move_to_goal.py_func])
def test_goal_vector_is_the_unit_vector_to_the_goal(fn):
    out = np.zeros(2)
    fn(1.0, 1.0, 4.0, 5.0, out)
    assert out == pytest.approx([0.6, 0.8])
    fn(2.0, 2.0, 2.0, 2.0, out)
    assert out[0] == 0.0 and out[1] == 0.0


@pytest.mark.parametrize("persistence", [1, 3, 5])
def test_noise_holds_each_direction_for_persistence_steps(persistence):
    rng = np.array([12345], dtype=np.int64)
    state = np.zeros(3)
    out = np.zeros(2)
    dirs = []
    for _ in range(4 * persistence):
        nav.noise(state, float(persistence), rng, out)
        assert math.hypot(*out) == pytest.approx(1.0)
        dirs.append(tuple(out))
    blocks = [dirs[i:i + persistence] for i in range(0, len(dirs), persistence)]
    for b in blocks:
        assert len(set(b)) == 1
    assert len({b[0] for b in blocks}) == 4


def test_noise_direction_comes_from_the_explicit_stream():
    rng = np.array([777], dtype=np.int64)
    expected_u = next_uniform.py_func(np.array([777], dtype=np.int64))
    out = np.zeros(2)
    nav.noise(np.zeros(3), 2.0, rng, out)
    assert out == pytest.approx([math.cos(2 * math.pi * expected_u), math.sin(2 * math.pi * expected_u)])


@pytest.mark.parametrize("fn", [nav.clip_to_max_step, nav.clip_to_max_step.py_func])
def test_clip_to_max_step(fn):
    out = np.zeros(2)
    fn(3.0, 4.0, 1.0, out)
    assert out == pytest.approx([0.6, 0.8])
    fn(0.3, 0.4, 1.0, out)
    assert out == pytest.approx([0.3, 0.4])


def test_xorshift32_matches_its_definition():
    state = np.array([1], dtype=np.int64)
    x = 1
    for _ in range(5):
        x ^= (x << 13) & 0xFFFFFFFF
        x ^= x >> 17
        x ^= (x << 5) & 0xFFFFFFFF
        assert next_uniform(state) == x / 2**32
    assert state[0] == x


def empty_world(start=(5.0, 5.0), goal=(15.0, 5.0)):
    e = np.zeros(0)
    return World(40.0, 40.0, np.array(start), np.array(goal), e.copy(), e.copy(), e.copy(), clutter=0.0)


def test_known_world_straight_to_the_goal():
    """No obstacles, no noise, goal 10 away, step 1, goal radius 1: 9 steps of length 1."""
    settings = settings_for("static15", "systems.static15.noise_gain=0.0", "systems.static15.goal_gain=1.0")
    kernel = build_kernel(settings)
    out, _ = simulate_world(empty_world(), kernel, seed_state(np.random.SeedSequence(0)), new_library(1, 1))
    assert out.solved
    assert out.steps == 9
    assert out.distance == pytest.approx(9.0)
    assert out.collisions == 0


def test_enclosed_goal_is_unsolved_after_max_steps():
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ox = 20.0 + 5.0 * np.cos(angles)
    oy = 20.0 + 5.0 * np.sin(angles)
    world = World(40.0, 40.0, np.array([5.0, 5.0]), np.array([20.0, 20.0]), ox, oy, np.full(24, 1.5))
    settings = settings_for("static50", "max_steps=300")
    out, _ = simulate_world(world, build_kernel(settings), seed_state(np.random.SeedSequence(3)), new_library(1, 1))
    assert not out.solved
    assert out.steps == 300


def _trace_run(world, system, seed, max_steps=400, fn=None):
    settings = settings_for(system, f"max_steps={max_steps}")
    kernel = build_kernel(settings, trace=True)
    trace = np.zeros((max_steps + 1, 6))
    outcome = new_record(OUTCOME)
    lib = new_library(5, 5)
    (fn or S.run_world)((world.obs_x, world.obs_y, world.obs_r), scene_of(world), kernel, lib.arrays(),
                        seed_state(np.random.SeedSequence(seed)), trace, outcome)
    out = outcome[0]
    return out, trace[: int(out.steps) + 1], lib


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), clutter=st.sampled_from([0.15, 0.3, 0.5]),
       system=st.sampled_from(["static15", "static50", "staticH", "random", "sins"]))
def test_robot_never_inside_an_obstacle_nor_outside_the_world(seed, clutter, system):
    wcfg = settings_for(system)["world"]
    from sins_cli.model.simulate import world_settings

    world = generate_world(np.random.SeedSequence(seed), world_settings({"world": wcfg}, clutter))
    out, trace, _ = _trace_run(world, system, seed)
    assert 1 <= out.steps <= 400
    x, y = trace[:, 0], trace[:, 1]
    assert np.all((x >= 0) & (x <= world.width) & (y >= 0) & (y <= world.height))
    d2 = (x[:, None] - world.obs_x[None, :]) ** 2 + (y[:, None] - world.obs_y[None, :]) ** 2
    assert np.all(d2 >= world.obs_r[None, :] ** 2)
    # the distance is the path length of the trace
    assert out.distance == pytest.approx(np.hypot(np.diff(x), np.diff(y)).sum())


def _run_world_py(obstacles, scene, settings, library, rng_state, trace, outcome):
    """``run_world`` with its loop (``navigate``) run as Python, not as its compiled kernel."""
    return S.navigate.py_func(obstacles, scene, settings, library, S.no_peer(), rng_state, trace, outcome)


@pytest.mark.parametrize("system", ["static15", "random", "sins"])
def test_run_world_agrees_with_its_py_func(system):
    from sins_cli.model.simulate import world_settings

    world = generate_world(np.random.SeedSequence(11), world_settings(settings_for(system), 0.5))
    out_jit, trace_jit, lib_jit = _trace_run(world, system, 5, max_steps=150)
    out_py, trace_py, lib_py = _trace_run(world, system, 5, max_steps=150, fn=_run_world_py)
    assert out_jit.tolist() == out_py.tolist()
    assert np.array_equal(trace_jit, trace_py)
    # the library may differ in the last bit of a learned value (LLVM's and CPython's float
    # arithmetic: 4e-16 at the calibrated defaults), which the exact outputs and trace above show
    # does not change the run
    assert np.allclose(lib_jit.cases, lib_py.cases, rtol=0.0, atol=1e-12)


@pytest.mark.parametrize("kernel_name", ["avoid_static_obstacle", "sense_obstacles", "inside_any_obstacle"])
def test_leaf_kernels_agree_with_py_func(kernel_name):
    rng = np.random.default_rng(0)
    ox, oy, orad = rng.uniform(0, 20, 12), rng.uniform(0, 20, 12), rng.uniform(1, 3, 12)
    fn = getattr(nav, kernel_name)
    for _ in range(50):
        px, py = rng.uniform(0, 20, 2)
        if kernel_name == "avoid_static_obstacle":
            a, b = np.zeros(2), np.zeros(2)
            fn(px, py, ox, oy, orad, 0.3, 3.0, a)
            fn.py_func(px, py, ox, oy, orad, 0.3, 3.0, b)
            assert np.array_equal(a, b)
        elif kernel_name == "sense_obstacles":
            assert fn(px, py, ox, oy, orad, 0.3, 5.0) == fn.py_func(px, py, ox, oy, orad, 0.3, 5.0)
        else:
            assert fn(px, py, ox, oy, orad) == fn.py_func(px, py, ox, oy, orad)


def test_same_seed_gives_identical_metric_columns():
    settings = settings_for("sins", "seed=3")
    a, _, _ = run_sequence(settings, "t", "c50", [{"clutter": 0.5, "worlds": 8}], 0, "sins")
    b, _, _ = run_sequence(settings, "t", "c50", [{"clutter": 0.5, "worlds": 8}], 0, "sins")
    for ra, rb in zip(a, b):
        ra.pop("time_ms")
        rb.pop("time_ms")
        assert ra == rb
    c, _, _ = run_sequence(settings_for("sins", "seed=4"), "t", "c50", [{"clutter": 0.5, "worlds": 8}], 0, "sins")
    assert [r["world_seed"] for r in c] != [r["world_seed"] for r in a]


def test_all_systems_of_a_replication_see_the_same_worlds():
    seqs = {}
    for system in ("static15", "random", "sins"):
        rows, _, _ = run_sequence(settings_for(system), "t", "c15", [{"clutter": 0.15, "worlds": 5}], 2, system)
        seqs[system] = [(r["world_seed"], r["n_obstacles"]) for r in rows]
    assert seqs["static15"] == seqs["random"] == seqs["sins"]


def test_generated_world_reaches_its_covered_area():
    from sins_cli.model.simulate import world_settings
    from sins_cli.model.world import covered_fraction

    wcfg = world_settings(settings_for("static15"), 0.5)
    w = generate_world(np.random.SeedSequence(1), wcfg)
    area = np.pi * (w.obs_r ** 2).sum()
    target = covered_fraction(0.5, "occupied_over_free") * w.width * w.height
    assert target <= area < target + np.pi * wcfg.radius_max ** 2
    assert w.achieved_clutter == pytest.approx(area / (w.width * w.height - area))
    assert w.optimal_distance == pytest.approx(wcfg.start_goal_distance)
    for p in (w.start, w.goal):
        assert np.all(np.hypot(w.obs_x - p[0], w.obs_y - p[1]) >= w.obs_r + wcfg.start_goal_clearance)
