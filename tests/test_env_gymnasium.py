"""The environment as Gymnasium's own tools see it: a registered id for ``gymnasium.make`` and
``make_vec``, ``reset(seed=s)`` seeding ``np_random`` with the world a reset option, the vector
environment equal to Gymnasium's ``SyncVectorEnv`` of the single one, its actions' and seeds'
shapes checked, the task reward by default, and pictures of the world."""

import re
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils import seeding
from gymnasium.vector import SyncVectorEnv
from helpers import settings_for

from sins_cli.run import env_render
from sins_cli.run.env import ENV_ID, NavigationEnv, NavigationVectorEnv
from sins_cli.run.env_reward import interval_rewards, reward_weights
from sins_cli.run.env_worlds import WORLD_DRAWS

STATIC_H = np.array([0.2, 0.45, 0.2, 8.0])  # staticH's parameters


@pytest.fixture(scope="module")
def settings():
    # a goal gain of 0 allowed, for a policy that never heads for the goal
    return settings_for("staticH", "world.shortest_path=false", "params.goal_gain=[0.0,2.0]")


def test_a_fresh_interpreter_makes_the_registered_id():
    code = ("import gymnasium as gym; env = gym.make('sins_cli.run.env:sins/Navigation-v0', "
            "overrides=['experiment=single', 'system=staticH'], render_mode='rgb_array'); "
            "obs, info = env.reset(seed=3, options={'world': 2}); env.step(obs[4:]); f = env.render(); "
            "v = gym.make_vec('sins/Navigation-v0', num_envs=3, overrides=['experiment=single']); "
            "print(info['world_index'], f.shape, f.dtype, type(v).__name__, v.reset(seed=0)[0].shape)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["2", "(360,", "360,", "3)", "uint8", "NavigationVectorEnv", "(3,", "8)"]


@pytest.mark.filterwarnings("ignore:.*symmetric and normalized")  # the action is the parameters themselves
def test_check_env_passes_on_the_made_env(settings):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(ENV_ID, settings=settings, render_mode="rgb_array")
    assert env.spec.id == ENV_ID and env.spec.vector_entry_point == "sins_cli.run.env:NavigationVectorEnv"
    check_env(env.unwrapped)


def test_a_seed_seeds_np_random_and_the_world_is_an_option(settings):
    env = NavigationEnv(settings)
    _, info = env.reset(seed=11)
    want = int(seeding.np_random(11)[0].integers(WORLD_DRAWS))  # the seeded generator's first draw
    assert info["world_index"] == want
    second = env.reset()[1]["world_index"]
    assert env.reset(seed=11)[1]["world_index"] == want and env.reset()[1]["world_index"] == second
    assert env.reset(seed=12)[1]["world_index"] != want
    assert env.reset(seed=11, options={"world": 5})[1]["world_index"] == 5
    assert env.reset()[1]["world_index"] == 6  # a world option starts a sweep
    assert env.reset(seed=11)[1]["world_index"] == want  # a seed ends it
    for bad in ({"world": -1}, {"world": 1.5}, {"world": True}, {"worlds": 2}, {"world": [1]}):
        with pytest.raises(ValueError, match="world"):
            env.reset(options=bad)


def test_the_vector_env_is_gymnasiums_sync_vector_env_of_the_single_env(settings):
    # short episodes, so that each sub-environment ends and autoresets a few times
    short = {**settings, "max_steps": 24}
    ours = NavigationVectorEnv(3, short)
    theirs = SyncVectorEnv([lambda: NavigationEnv(short) for _ in range(3)])
    obs_a, info_a = ours.reset(seed=20)
    obs_b, info_b = theirs.reset(seed=20)
    assert np.array_equal(obs_a, obs_b) and np.array_equal(info_a["world_index"], info_b["world_index"])
    seen = set()
    for _ in range(25):
        a = play_step(ours, theirs)
        seen.update(a.tolist())
    assert len(seen) > 6  # the worlds of several episodes each, drawn from each one's generator


def play_step(ours, theirs):
    actions = np.tile(STATIC_H, (3, 1))
    out_a, out_b = ours.step(actions), theirs.step(actions)
    for x, y in zip(out_a[:4], out_b[:4]):
        assert np.array_equal(x, y)
    assert np.array_equal(out_a[4]["world_index"], out_b[4]["world_index"])
    return out_a[4]["world_index"]


def test_the_vector_env_checks_its_actions_and_seeds(settings):
    venv = NavigationVectorEnv(3, settings)
    venv.reset(seed=0)
    for shape in [(3, 1), (3, 3), (4,), (1, 4), (3, 4, 1)]:
        with pytest.raises(ValueError, match=rf"of shape {re.escape(str(shape))}: expected shape \(3, 4\)"):
            venv.step(np.ones(shape))
    with pytest.raises(ValueError, match="numbers"):
        venv.step([["a"] * 4] * 3)
    for seeds in ([5, 6, 7, 8], [5]):
        with pytest.raises(ValueError, match=f"a list of 3, not a list of {len(seeds)}"):
            venv.reset(seed=seeds)
    _, info = venv.reset(seed=[5, None, 7])
    assert info["world_index"][0] == int(seeding.np_random(5)[0].integers(WORLD_DRAWS))
    assert info["world_index"][2] == int(seeding.np_random(7)[0].integers(WORLD_DRAWS))


def test_the_reward_formula_by_hand():
    sums = np.zeros((3, 7))
    sums[:, 4] = (4, 3, 4)  # steps of the interval
    sums[:, 5] = (0, 2, 4)  # virtual collisions
    sums[:, 6] = (1, 0, 0)  # SINS's good outcome
    reached = np.array([False, True, False])
    task = interval_rewards(reward_weights("task"), sums, reached)
    assert task.tolist() == pytest.approx([-0.004, 1 - 0.003 - 0.02, -0.004 - 0.04])
    assert interval_rewards(reward_weights("good_interval"), sums, reached).tolist() == [1.0, 0.0, 0.0]
    mixed = reward_weights({"goal": 2.0, "good_interval": 0.5})
    assert interval_rewards(mixed, sums, reached).tolist() == [0.5, 2.0, 0.0]
    for bad in ("goal", {"speed": 1.0}, {"goal": float("nan")}, 3):
        with pytest.raises(ValueError, match="reward"):
            reward_weights(bad)


def totals(settings, action, reward, n=20):
    """Each of worlds 0..n-1's (total reward, solved, steps, collisions) with a constant action."""
    venv = NavigationVectorEnv(n, settings, reward=reward)
    venv.reset(options={"world": 0})
    total, done = np.zeros(n), np.zeros(n, dtype=bool)
    rows = np.zeros((n, 3))
    while not done.all():
        _, rewards, terminated, truncated, info = venv.step(np.tile(action, (n, 1)))
        total[~done] += rewards[~done]
        end = ~done & (terminated | truncated)
        rows[end] = np.stack([info["solved"], info["steps"], info["collisions"]], axis=1)[end]
        done |= end
    return total, rows


def test_the_default_reward_pays_the_task_that_staticH_solves(settings):
    static_h, rows_h = totals(settings, STATIC_H, "task")
    never = np.array([0.2, 0.0, 0.2, 8.0])  # staticH without the goal
    wander = np.array([0.2, 0.0, 2.0, 15.0])  # the goal gain 0, the most noise and persistence
    never_t, rows_n = totals(settings, never, "task")
    wander_t, rows_w = totals(settings, wander, "task")
    assert rows_h[:, 0].sum() == 20 and rows_n[:, 0].sum() == 0 and rows_w[:, 0].sum() < 20
    assert static_h.sum() > never_t.sum() and static_h.sum() > wander_t.sum()
    # the total is the task's: 1 if solved, -0.001 a step, -0.01 a virtual collision (the episodes' counters)
    for total, rows in ((static_h, rows_h), (wander_t, rows_w)):
        assert total == pytest.approx(rows[:, 0] - 0.001 * rows[:, 1] - 0.01 * rows[:, 2])
    # control: SINS's good-interval signal pays wandering more than reaching the goal
    signal_h, _ = totals(settings, STATIC_H, "good_interval")
    signal_w, _ = totals(settings, wander, "good_interval")
    assert signal_w.sum() > signal_h.sum()


def colour_at(frame, x, y, pixels=8.0):
    return tuple(frame[int(frame.shape[0] - y * pixels), int(x * pixels)].tolist())


def test_rgb_array_pictures_the_world_robot_path_and_goal(settings):
    env = NavigationEnv(settings, render_mode="rgb_array", clutter=0.3)
    env.reset(options={"world": 3})
    for _ in range(20):
        env.step(STATIC_H)
    frame = env.render()
    scene = env.scene[0]
    assert frame.dtype == np.uint8 and frame.shape == (round(scene["height"] * 8), round(scene["width"] * 8), 3)
    pos = env.state[0][0, 0]
    assert colour_at(frame, *pos) == env_render.ROBOT
    assert colour_at(frame, *scene["goal"]) == env_render.GOAL
    middle = env.path[len(env.path) // 2]
    assert colour_at(frame, *middle) == env_render.PATH and len(env.path) == 21
    ox, oy, orr = env.obstacles
    far = np.hypot(ox[:, None] - np.array(env.path)[:, 0], oy[:, None] - np.array(env.path)[:, 1]).min(axis=1) > orr + 1
    k = int(np.flatnonzero(far)[0])  # an obstacle the path keeps away from
    assert colour_at(frame, ox[k], oy[k]) == env_render.OBSTACLE
    assert colour_at(frame, 0.2, 0.2) in (env_render.BACKGROUND, env_render.OBSTACLE)
    venv = NavigationVectorEnv(2, settings, render_mode="rgb_array", clutter=0.3)
    venv.reset(options={"world": 3})
    for _ in range(20):
        venv.step(np.tile(STATIC_H, (2, 1)))
    frames = venv.render()
    assert len(frames) == 2 and np.array_equal(frames[0], frame)
    with pytest.raises(ValueError, match="render_mode"):
        NavigationEnv(settings, render_mode="ascii")


def test_human_mode_draws_into_a_matplotlib_figure(settings):
    import matplotlib

    matplotlib.use("Agg")  # no window on a test machine: the figure is drawn all the same
    env = NavigationEnv(settings, render_mode="human")
    env.reset(options={"world": 0})
    env.step(STATIC_H)
    assert env.render() is None
    shown = env.window.image.get_array()
    assert np.array_equal(np.asarray(shown), env._frame(*env.obstacles, env.scene[0], env.path))
    env.close()
    assert env.window.figure is None


def test_import_sins_cli_after_gymnasium_registers_the_plain_id_and_the_cli_never_imports_gymnasium():
    """Gymnasium 1.x loads no plugins: `import gymnasium; import sins_cli` registers the id (the README's example),
    while `import sins_cli` alone, as every `sins` command does, leaves Gymnasium unimported."""
    code = ("import gymnasium as gym, sins_cli; env = gym.make('sins/Navigation-v0', render_mode='rgb_array', "
            "overrides=['experiment=single']); env.reset(seed=0, options={'world': 1}); print(env.render().dtype); "
            "print(type(gym.make_vec('sins/Navigation-v0', num_envs=2)).__name__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["uint8", "NavigationVectorEnv"]
    alone = subprocess.run([sys.executable, "-c", "import sins_cli, sins_cli.cli, sys; print('gymnasium' in sys.modules)"],
                           capture_output=True, text=True, timeout=120)
    assert alone.stdout.strip() == "False", alone.stderr[-2000:]
