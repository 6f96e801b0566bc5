"""The peers of SINS in the same harness: Learning Momentum (sins_cli/kernels/momentum.py, D45) and the
contextual bandit (sins_cli/kernels/bandit.py, D46): their rules on hand-made inputs, their jit/py twins,
their runs from the command line."""

import re

import numpy as np
import pytest
from typer.testing import CliRunner

from sins_cli.cli import app
from sins_cli.kernels import bandit as B
from sins_cli.kernels import control as S
from sins_cli.kernels import momentum as M
from sins_cli.kernels.records import OUTCOME, new_record
from sins_cli.kernels.rng import seed_state
from sins_cli.model.library import new_library
from sins_cli.model.simulate import bandit_arms, build_kernel, new_bandit, run_sequence, scene_of, world_settings
from sins_cli.model.world import generate_world

from helpers import settings_for

LINE = re.compile(r"^error: \S.*?: .+$")


def history(motion, goal, affecting):
    """A history of five cycles, oldest first, the newest in slot 4."""
    return np.array([motion, goal, affecting], dtype=float)


def lm_tables(settings):
    rec = build_kernel(settings)[0]
    return rec, rec.lm_change_lo.copy(), rec.lm_change_hi.copy(), rec.lm_bound_lo.copy(), rec.lm_bound_hi.copy()


# --- Learning Momentum: the situation rule ---------------------------------------------------------------

@pytest.mark.parametrize("fn", [M.situation, M.situation.py_func])
def test_each_of_the_four_situations(fn):
    # mean motion 0.01 < 0.02: NO_MOVEMENT, whatever the goal and the obstacles
    assert fn(history([0.01] * 5, [10, 9, 8, 7, 6], [5] * 5), 4, 0.02, 0.025, 1.5) == M.NO_MOVEMENT
    # mean motion 1.0; towards the goal (10 - 6) / 4 = 1.0; ratio 1 > 0.025: PROGRESS, even among obstacles
    assert fn(history([1.0] * 5, [10, 9, 8, 7, 6], [5] * 5), 4, 0.02, 0.025, 1.5) == M.PROGRESS
    # towards the goal (10 - 9.92) / 4 = 0.02, ratio 0.02 <= 0.025; obstacles (1+2+2+2+1)/5 = 1.6 >= 1.5
    assert fn(history([1.0] * 5, [10, 9.98, 9.96, 9.94, 9.92], [1, 2, 2, 2, 1]), 4, 0.02, 0.025, 1.5) == \
        M.NO_PROGRESS_WITH_OBSTACLES
    # the same, obstacles (1+2+1+2+1)/5 = 1.4 < 1.5: in the open
    assert fn(history([1.0] * 5, [10, 9.98, 9.96, 9.94, 9.92], [1, 2, 1, 2, 1]), 4, 0.02, 0.025, 1.5) == \
        M.NO_PROGRESS_WITHOUT_OBSTACLES
    # moving away from the goal is no progress
    assert fn(history([1.0] * 5, [6, 7, 8, 9, 10], [0] * 5), 4, 0.02, 0.025, 1.5) == \
        M.NO_PROGRESS_WITHOUT_OBSTACLES


def test_the_ring_buffer_reads_the_oldest_slot_after_the_newest():
    # cycles 5..9 written into slots 0..4 by record_cycle; the newest is slot (9 % 5) = 4, but a
    # ring whose newest is slot 1 reads slot 2 as the oldest
    h = np.zeros((3, 5))
    for cycle, d in zip(range(7), [20, 19, 18, 17, 16, 10.0, 9.96]):
        M.record_cycle(h, cycle, 1.0, d, 1)
    # slots now hold goal distances [10, 9.96, 18, 17, 16]: oldest 18, newest 9.96 -> (18 - 9.96)/4 > 0.025
    assert M.situation(h, 1, 0.02, 0.025, 1.5) == M.PROGRESS
    # the counts add up in their slots: slots 0 and 1 were written twice
    assert h[M.AFFECTING].tolist() == [2, 2, 1, 1, 1]


def test_affecting_obstacles_are_those_whose_repulsion_is_not_zero():
    # r = 1, margin 0.5, sphere 2: reach 3.5 from the centre
    xs, ys, rs = np.array([3.4, -3.6, 0.0]), np.array([0.0, 0.0, 3.49]), np.array([1.0, 1.0, 1.0])
    for fn in (M.affecting_obstacles, M.affecting_obstacles.py_func):
        assert fn(0.0, 0.0, xs, ys, rs, 0.5, 2.0) == 2


# --- Learning Momentum: the table and the bounds -----------------------------------------------------------

def test_one_adjustment_follows_its_row_of_the_table():
    settings = settings_for("lm")
    _, lo, hi, blo, bhi = lm_tables(settings)
    # PROGRESS: goal +0.5..1.0, obstacle -0.1..0, noise -0.1..0, persistence -1..0
    persistence = set()
    for seed in range(50):
        params = np.array([4.0, 1.0, 0.3, 10.0])
        M.adjust_momentum(M.PROGRESS, lo, hi, blo, bhi, seed_state(np.random.SeedSequence(seed)), params)
        assert 1.5 <= params[1] <= 2.0 and 0.2 <= params[2] <= 0.3 and 3.9 <= params[0] <= 4.0
        persistence.add(params[3])
        # from 1.5 the obstacle gain (1.4..1.5) is raised to goal + noise (at least 1.7)
        params = np.array([1.5, 1.0, 0.3, 10.0])
        M.adjust_momentum(M.PROGRESS, lo, hi, blo, bhi, seed_state(np.random.SeedSequence(seed)), params)
        assert params[0] == params[1] + params[2]
    assert persistence == {9.0, 10.0}


def test_bounds_hold_after_many_adjustments():
    settings = settings_for("lm")
    _, lo, hi, blo, bhi = lm_tables(settings)
    # MissionLab's bounds inside the allowed ranges: noise 0.01..2.0 (params.noise_gain), obstacle 0.2..5.0
    assert blo.tolist() == [0.2, 0.5, 0.01, 1.0] and bhi.tolist() == [5.0, 2.0, 2.0, 15.0]
    rng = seed_state(np.random.SeedSequence(7))
    pick = np.random.default_rng(7)
    params = np.array([1.0, 1.0, 0.0, 10.0])
    seen = set()
    for _ in range(5000):
        case = int(pick.integers(4))
        seen.add(case)
        M.adjust_momentum(case, lo, hi, blo, bhi, rng, params)
        assert 0.5 <= params[1] <= 2.0 and 0.01 <= params[2] <= 2.0
        assert max(params[1] + params[2], 0.2) <= params[0] <= 5.0
        assert 1.0 <= params[3] <= 15.0 and params[3] == int(params[3])
    assert seen == {0, 1, 2, 3}


def test_momentum_interval_waits_for_a_full_window_and_resets_the_counts():
    rec = build_kernel(settings_for("lm"))[0]
    params = np.array([1.0, 1.0, 0.0, 10.0])
    h = np.zeros((3, 5))
    rng = seed_state(np.random.SeedSequence(1))
    for cycle in range(4):
        M.record_cycle(h, cycle, 0.0, 10.0, 3)
    assert M.momentum_interval(rec, h, 4, 1.0, rng, params) == -1
    assert params.tolist() == [1.0, 1.0, 0.0, 10.0]
    M.record_cycle(h, 4, 0.0, 10.0, 3)
    assert M.momentum_interval(rec, h, 5, 1.0, rng, params) == M.NO_MOVEMENT
    # NO_MOVEMENT: the noise gain rises by 0.1..0.5 from 0
    assert 0.1 <= params[2] <= 0.5
    assert h[M.AFFECTING].tolist() == [0.0] * 5


def test_lm_kernel_twins_agree():
    settings = settings_for("lm")
    rec, lo, hi, blo, bhi = lm_tables(settings)
    h = np.array([[0.9, 1.0, 0.8, 1.0, 0.7], [10, 9.99, 9.98, 9.97, 9.96], [1, 2, 3, 2, 1]], dtype=float)
    for case in range(4):
        a, b = np.array([1.0, 1.0, 0.2, 10.0]), np.array([1.0, 1.0, 0.2, 10.0])
        M.adjust_momentum(case, lo, hi, blo, bhi, seed_state(np.random.SeedSequence(case)), a)
        M.adjust_momentum.py_func(case, lo, hi, blo, bhi, seed_state(np.random.SeedSequence(case)), b)
        assert a.tolist() == b.tolist()
    ha, hb = h.copy(), h.copy()
    pa, pb = np.array([1.0, 1.0, 0.2, 10.0]), np.array([1.0, 1.0, 0.2, 10.0])
    ca = M.momentum_interval(rec, ha, 10, 1.0, seed_state(np.random.SeedSequence(3)), pa)
    cb = M.momentum_interval.py_func(rec, hb, 10, 1.0, seed_state(np.random.SeedSequence(3)), pb)
    assert ca == cb == M.NO_PROGRESS_WITH_OBSTACLES and pa.tolist() == pb.tolist()


# --- the bandit -----------------------------------------------------------------------------------------

def test_context_bins_read_as_digits():
    for fn in (B.context_of, B.context_of.py_func):
        assert fn(np.array([0.0, 0.0, 0.0, 0.0]), 3) == 0
        # bins 2, 0, 1, 2 (1.0 falls in the last bin): 2 + 0*3 + 1*9 + 2*27 = 65
        assert fn(np.array([0.9, 0.1, 0.5, 1.0]), 3) == 65
    assert B.n_contexts(3) == 82


def two_arm_toy(seed, rounds=400, p_good=(0.2, 0.8), fn=B):
    """Thompson sampling on two arms in one context; arm k's outcome is good with p_good[k]."""
    posterior = np.ones((1, 2, 2))
    rng = seed_state(np.random.SeedSequence(seed))
    world = np.random.default_rng(seed)
    choices = []
    choose = fn.choose_arm if fn is B else B.choose_arm.py_func
    credit = fn.credit_arm if fn is B else B.credit_arm.py_func
    for _ in range(rounds):
        arm = choose(posterior, 0, rng)
        credit(posterior, 0, arm, bool(world.random() < p_good[arm]))
        choices.append(arm)
    return np.array(choices), posterior


def test_the_bandit_comes_to_prefer_the_good_arm():
    choices, posterior = two_arm_toy(0)
    assert (choices[-200:] == 1).mean() > 0.9
    # the posterior counts every round once
    assert posterior.sum() == 400 + 4
    # and the same with the arms swapped
    choices, _ = two_arm_toy(1, p_good=(0.8, 0.2))
    assert (choices[-200:] == 0).mean() > 0.9


def test_the_bandit_is_deterministic_for_a_seed_and_its_twin_agrees():
    a, pa = two_arm_toy(5)
    b, pb = two_arm_toy(5)
    c, pc = two_arm_toy(5, fn=None)
    assert a.tolist() == b.tolist() == c.tolist() and np.array_equal(pa, pc)
    d, _ = two_arm_toy(6)
    assert a.tolist() != d.tolist()


def test_beta_draws_have_the_beta_mean():
    rng = seed_state(np.random.SeedSequence(2))
    for a, b in ((1.0, 1.0), (2.0, 8.0), (30.0, 10.0), (0.5, 0.5)):
        draws = np.array([B.next_beta(a, b, rng) for _ in range(4000)])
        assert draws.mean() == pytest.approx(a / (a + b), abs=0.02)
        assert 0.0 <= draws.min() and draws.max() <= 1.0


def test_the_arms_are_the_static_systems_then_the_grid():
    settings = settings_for("bandit")
    arms = bandit_arms(settings)
    assert arms.shape == (3 + 16, 4)
    assert arms[0].tolist() == [0.813, 0.892, 0.703, 3.0]
    # grid 0.25 and 0.75 of obstacle [0.2, 5], goal [0.1, 2], noise [0, 2], persistence [1, 15]
    assert arms[3].tolist() == pytest.approx([1.4, 0.575, 0.5, 4.5])
    assert arms[-1].tolist() == pytest.approx([3.8, 1.525, 1.5, 11.5])
    _, posterior = new_bandit(settings)
    assert posterior.shape == (82, 19, 2) and (posterior == 1.0).all()


# --- the peers in the control loop -------------------------------------------------------------------------

def run_one(system, fn, peer=None, seed=5, max_steps=150):
    """One world at clutter 0.5 through ``fn`` (``run_world``, or ``navigate`` with ``peer``)."""
    settings = settings_for(system, f"max_steps={max_steps}")
    world = generate_world(np.random.SeedSequence(11), world_settings(settings, 0.5))
    kernel = build_kernel(settings, trace=True)
    trace = np.zeros((max_steps + 1, 8))
    outcome = new_record(OUTCOME)
    args = ((world.obs_x, world.obs_y, world.obs_r), scene_of(world), kernel, new_library(2, 2).arrays(),
            seed_state(np.random.SeedSequence(seed)), trace, outcome)
    if peer is None:
        fn(*args)
    else:
        fn(*args[:4], peer, *args[4:])
    return outcome[0], trace[: int(outcome[0].steps) + 1]


@pytest.mark.parametrize("system", ["static15", "random", "sins"])
def test_the_loop_agrees_with_its_py_func_for_the_other_kinds(system):
    # run_world is navigate without a bandit; navigate's own twin runs the loop itself in Python
    out_jit, trace_jit = run_one(system, S.navigate, S.no_peer())
    out_py, trace_py = run_one(system, S.navigate.py_func, S.no_peer())
    out_world, trace_world = run_one(system, S.run_world)
    assert out_jit.tolist() == out_py.tolist() == out_world.tolist()
    assert np.array_equal(trace_jit, trace_py) and np.array_equal(trace_jit, trace_world)


def test_lm_run_world_agrees_with_its_py_func_and_adapts_every_interval():
    out_jit, trace_jit = run_one("lm", S.run_world)
    out_py, trace_py = run_one("lm", S.navigate.py_func, S.no_peer())
    assert out_jit.tolist() == out_py.tolist()
    assert np.array_equal(trace_jit, trace_py)
    # the parameters start at lm.start and change only at the ends of steps 10, 20, ... (lm.interval):
    # trace row s holds the parameters step s moved with
    params = trace_jit[:, 2:6]
    assert params[0].tolist() == [1.0, 1.0, 0.0, 10.0]
    changed = np.nonzero(np.any(np.diff(params, axis=0) != 0.0, axis=1))[0] + 1
    assert len(changed) > 0 and all(step % 10 == 1 for step in changed)


def test_bandit_run_world_agrees_with_its_py_func_and_plays_only_arms():
    settings = settings_for("bandit")
    jit_peer, py_peer = new_bandit(settings), new_bandit(settings)
    out_jit, trace_jit = run_one("bandit", S.navigate, jit_peer)
    out_py, trace_py = run_one("bandit", S.navigate.py_func, py_peer)
    assert out_jit.tolist() == out_py.tolist()
    assert np.array_equal(trace_jit, trace_py) and np.array_equal(jit_peer[1], py_peer[1])
    arms = jit_peer[0].tolist()
    assert all(row in arms for row in trace_jit[:, 2:6].tolist())
    # one credit per control interval completed (4 steps; a world ends before its goal step's interval
    # end), each to one (context, arm)
    steps = int(out_jit.steps)
    assert jit_peer[1].sum() - jit_peer[1].size == ((steps - 1) // 4 if out_jit.solved else steps // 4)


def test_the_bandits_posterior_lives_across_the_worlds_of_a_sequence():
    settings = settings_for("bandit", "max_steps=200")
    rows, _, _ = run_sequence(settings, "t", "c50", [{"clutter": 0.5, "worlds": 3}], 0, "bandit")
    again, _, _ = run_sequence(settings, "t", "c50", [{"clutter": 0.5, "worlds": 3}], 0, "bandit")
    assert [r["steps"] for r in rows] == [r["steps"] for r in again]
    # world 2 alone, with a fresh posterior, is another run than world 2 after worlds 0 and 1
    import sins_cli.model.simulate as sim

    peer = new_bandit(settings)
    outs = []
    for index, ws, world in sim.iter_worlds(settings, "t", "c50", [{"clutter": 0.5, "worlds": 3}], 0):
        rng = seed_state(sim.system_seed(ws, "bandit"))
        fresh = new_bandit(settings)
        carried, _ = sim.simulate_world(world, build_kernel(settings), rng.copy(), new_library(1, 1), peer=peer)
        alone, _ = sim.simulate_world(world, build_kernel(settings), rng.copy(), new_library(1, 1), peer=fresh)
        outs.append((int(carried.steps), float(carried.distance), int(alone.steps), float(alone.distance)))
    assert [o[0] for o in outs] == [r["steps"] for r in rows]
    assert outs[0][:2] == outs[0][2:]  # the first world starts from the prior either way
    assert any(o[:2] != o[2:] for o in outs[1:])


# --- from the command line -----------------------------------------------------------------------------------

def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.fixture
def dirs(tmp_path):
    return [f"results_dir={tmp_path / 'results'}", f"reports_dir={tmp_path / 'reports'}", "executor=serial",
            "quiet=true"]


@pytest.mark.parametrize("system, extra", [
    ("lm", ["lm.interval=5", "lm.window=4", "lm.table.progress.goal_gain=[0.2,0.4]"]),
    ("bandit", ["bandit.bins=2", "bandit.grid=[0.5]", "bandit.prior=2.0"]),
])
def test_single_runs_of_the_peers(dirs, system, extra):
    import pandas as pd

    result = invoke("run", "experiment=single", f"system={system}", "worlds=5", "max_steps=300", "world.clutter=0.5",
                    *extra, *dirs)
    assert result.exit_code == 0, (result.output, result.exception)
    results = dirs[0].split("=", 1)[1]
    df = pd.concat(pd.read_parquet(p) for p in __import__("pathlib").Path(results).rglob("*.parquet")
                   if "metrics" in str(p))
    assert len(df) == 5 and (df["steps"] <= 300).all()
    assert set(df["point"]) == {system}
    if system == "lm":
        assert (df["control_interval"] == 5).all()


@pytest.mark.parametrize("override, key", [
    ("lm.interval=0", "lm.interval"),
    ("lm.window=1", "lm.window"),
    ("lm.no_movement=2", "lm.no_movement"),
    ("lm.table.progress.goal_gain=[1.0,0.5]", "lm.table.progress.goal_gain"),
    ("lm.bounds.noise_persistence=[0,15]", "lm.bounds.noise_persistence"),
    ("lm.start.goal_gain=-1", "lm.start.goal_gain"),
    ("bandit.bins=0", "bandit.bins"),
    ("bandit.prior=0", "bandit.prior"),
    ("bandit.grid=[1.5]", "bandit.grid[0]"),
    ("bandit.arms=[random]", "bandit.arms[0]"),
    ("bandit.arms=[nothing]", "bandit.arms[0]"),
])
def test_bad_peer_values_are_one_line(dirs, override, key):
    result = invoke("run", "experiment=single", "system=lm", "worlds=2", override, *dirs)
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and LINE.match(lines[0]) and lines[0].startswith(f"error: {key}: "), lines
