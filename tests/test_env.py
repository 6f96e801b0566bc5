"""The Gymnasium environments run the control loop's own kernels: a static system's parameters
as a constant action give that system's results bit for bit, episodes are deterministic, the
vector environment's episodes are the single environment's, and a policy runs through a
sequence as ``run_columns`` runs a system. Registration, seeds, reward and pictures:
tests/test_env_gymnasium.py."""

import copy

import numpy as np
import pytest
from helpers import settings_for

from sins_cli.kernels import stepping as K
from sins_cli.kernels.control import draw_random_params
from sins_cli.model.library import new_library
from sins_cli.model.seeding import label_key
from sins_cli.model.simulate import build_kernel, param_ranges, run_columns, sequence_worlds, simulate_world, world_at
from sins_cli.kernels.seeds import system_states
from sins_cli.run.env import NavigationEnv, NavigationVectorEnv, env_rates, run_policy_columns
from sins_cli.run.env_worlds import WorldSource

SEGMENTS = [{"clutter": 0.15, "worlds": 3}, {"clutter": 0.5, "worlds": 3}]
FIELDS = ("steps", "collisions", "distance", "solved")


@pytest.fixture(scope="module")
def static_h():
    return settings_for("staticH", "world.shortest_path=false")


def with_steps(settings, max_steps):
    out = copy.deepcopy(settings)
    out["max_steps"] = max_steps
    return out


def step_world(settings, world, rng, draw=False):
    """A world interval by interval through the stepping kernel with the settings' starting
    parameters (or, ``draw``, new random ones before each interval, as the random system draws
    them): (steps, collisions, distance, solved, the random stream's state after)."""
    kernel = build_kernel(settings)
    lo, hi = param_ranges(settings)
    bounds = np.array([lo, hi])
    params = kernel[0].initial_params.copy()
    state = K.new_state(1)
    state[7][0] = rng
    obstacles = tuple(np.ascontiguousarray(a, dtype=np.float64) for a in (world.obs_x, world.obs_y, world.obs_r))
    from sins_cli.model.simulate import scene_of

    scene = scene_of(world)
    K.reset_robot(obstacles, scene, kernel, params, bounds, state, 0)
    counts = state[2][0]
    while not counts[2] and counts[0] < kernel[0].max_steps:
        if draw:
            draw_random_params(lo, hi, state[7], params)
        assert K.run_interval(obstacles, scene, kernel, params, bounds, state, 0) > 0
    return int(counts[0]), int(counts[1]), float(state[3][0, 0]), bool(counts[2]), int(state[7][0])


@pytest.mark.parametrize("system,max_steps", [("staticH", 1000), ("static15", 1000), ("static15", 37),
                                              ("random", 1000)])
def test_stepping_kernel_gives_navigate_results(static_h, system, max_steps):
    settings = with_steps(static_h if system == "staticH" else settings_for(system), max_steps)
    kernel = build_kernel(settings)
    for index, clutter in ((0, 0.15), (1, 0.15), (2, 0.5), (3, 0.5)):
        ws, world = world_at(settings, "single", "main", 0, index, clutter)
        rng = np.empty(1, dtype=np.int64)
        system_states(np.array([ws]), label_key(system), rng)
        out, _ = simulate_world(world, kernel, rng, new_library(20, 15))  # rng advances in place
        got = step_world(settings, world, system_states_of(ws, system), draw=system == "random")
        assert got == (int(out.steps), int(out.collisions), float(out.distance), bool(out.solved), int(rng[0]))
    if max_steps == 37:
        assert got[0] == 37 and not got[3]


def system_states_of(ws, label):
    out = np.empty(1, dtype=np.int64)
    system_states(np.array([ws]), label_key(label), out)
    return int(out[0])


def test_world_source_draws_the_worlds_of_world_at(static_h):
    source = WorldSource(static_h, "single", "main", 0, 0.5)
    offsets, ox, oy, orr, scenes, rng = source.take(np.array([5, 2]))
    for j, index in enumerate((5, 2)):
        ws, world = world_at(static_h, "single", "main", 0, index, 0.5)
        a, b = offsets[j], offsets[j + 1]
        assert np.array_equal(ox[a:b], world.obs_x) and np.array_equal(orr[a:b], world.obs_r)
        assert np.array_equal(oy[a:b], world.obs_y)
        assert np.array_equal(scenes[j]["start"], world.start) and np.array_equal(scenes[j]["goal"], world.goal)
        assert rng[j] == system_states_of(ws, "staticH")


@pytest.mark.filterwarnings("ignore:.*symmetric and normalized")  # the action is the parameters themselves
def test_check_env_passes(static_h):
    from gymnasium.utils.env_checker import check_env

    check_env(NavigationEnv(with_steps(static_h, 60), render_mode="rgb_array"))


def episode(env, world, policy):
    obs, info = env.reset(options={"world": world})
    rows = [(obs.tolist(), 0.0, False, False, info)]
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        rows.append((obs.tolist(), reward, terminated, truncated, info))
        done = terminated or truncated
    return rows


def input_policy(lo, hi):
    """An action that depends on what the robot perceives: each parameter at the fraction of its
    range given by one input (and more than the range allows, clamped, for the last)."""
    return lambda obs: lo + (hi - lo) * np.array([obs[0], obs[1], obs[2], 2.0 * obs[3]])


def test_the_same_world_gives_the_same_episode(static_h):
    settings = with_steps(static_h, 120)
    lo, hi = param_ranges(settings)
    signal = {"good_interval": 1.0, "goal": 5.0}  # SINS's good-interval signal, and 5 for the goal
    env = NavigationEnv(settings, reward=signal)
    first = episode(env, 7, input_policy(lo, hi))
    other = episode(env, 8, input_policy(lo, hi))
    again = NavigationEnv(settings, reward=signal)
    assert episode(again, 7, input_policy(lo, hi)) == first
    assert first[-1][2]  # the goal reached (with its bonus): a step after it takes no step, no reward
    assert again.step(again.lo)[1:3] == (0.0, True) and again.state[2][0, 0] == first[-1][4]["steps"]
    assert 6.0 in [r[1] for r in first]
    assert other != first
    assert env.reset()[1]["world_index"] == 9  # a reset without options goes on with the sweep
    info = first[-1][4]
    assert info["clamps"] > 0 and info["world_index"] == 7
    assert all(r[1] in (0.0, 1.0, 5.0, 6.0) for r in first)
    assert first[-1][2] == info["solved"] and first[-1][3] == (not info["solved"] and info["steps"] == 120)
    for obs, *_ in first:
        assert np.array(obs) in env.observation_space


def test_actions_outside_the_range_are_clamped_and_counted(static_h):
    env = NavigationEnv(static_h)
    env.reset(seed=0)
    lo, hi = env.lo, env.hi
    obs, *_, info = env.step(np.array([lo[0] - 1.0, hi[1] + 1.0, lo[2], hi[3]]))
    assert info["clamped"] == 2 and info["clamps"] == 2
    assert np.array_equal(obs[4:], [lo[0], hi[1], lo[2], hi[3]])
    with pytest.raises(ValueError, match="not a number"):
        env.step(np.array([np.nan, 1.0, 1.0, 1.0]))


def test_the_vector_env_plays_the_single_envs_episodes(static_h):
    settings = with_steps(static_h, 40)
    lo, hi = param_ranges(settings)
    policy = input_policy(lo, hi)
    n = 3
    venv = NavigationVectorEnv(n, settings)
    assert venv.metadata["autoreset_mode"].value == "NextStep"
    obs, infos = venv.reset(options={"world": 10})
    assert obs in venv.observation_space
    episodes = {i: [[(obs[i].tolist(), 0.0, False, False)]] for i in range(n)}
    worlds = {i: [int(infos["world_index"][i])] for i in range(n)}
    for _ in range(40):
        obs, rewards, terminated, truncated, infos = venv.step(np.array([policy(o) for o in obs]))
        for i in range(n):
            if int(infos["world_index"][i]) != worlds[i][-1]:  # autoreset: a new episode's first observation
                assert rewards[i] == 0.0 and not terminated[i] and not truncated[i]
                worlds[i].append(int(infos["world_index"][i]))
                episodes[i].append([])
                episodes[i][-1].append((obs[i].tolist(), 0.0, False, False))
                continue
            episodes[i][-1].append((obs[i].tolist(), float(rewards[i]), bool(terminated[i]), bool(truncated[i])))
    env = NavigationEnv(settings)
    compared = 0
    for i in range(n):
        assert worlds[i] == [10 + i + n * j for j in range(len(worlds[i]))]
        for world, played in zip(worlds[i], episodes[i]):
            rows = [r[:4] for r in episode(env, world, policy)]
            assert played == rows[:len(played)]
            compared += len(played) == len(rows)
    assert compared >= n  # whole episodes, ended and autoreset
    assert venv.reset()[1]["world_index"].tolist() == [w[-1] + n for w in worlds.values()]
    assert venv.reset(options={"world": [4, 0, 9]})[1]["world_index"].tolist() == [4, 0, 9]


def test_a_static_policy_gives_the_rows_of_the_static_system(static_h):
    action = np.array([static_h["system"][k] for k in ("obstacle_gain", "goal_gain", "noise_gain",
                                                       "noise_persistence")], dtype=float)
    got = run_policy_columns(static_h, "single", "main", SEGMENTS, 0, "staticH", lambda obs: action)
    want, _, _ = run_columns(static_h, "single", "main", SEGMENTS, 0, "staticH")
    assert list(got) == list(want)
    for name in want:
        if name == "time_ms":
            continue
        assert got[name].dtype == want[name].dtype, name
        assert np.array_equal(got[name], want[name], equal_nan=got[name].dtype.kind == "f"), name
    assert np.all(got["time_ms"] > 0)


def test_a_world_file_env_follows_the_override_sequence(static_h, tmp_path):
    from sins_cli.model.world import save_world

    _, world = world_at(static_h, "single", "main", 0, 4, 0.5)
    save_world(world, tmp_path / "w.json")
    action = NavigationEnv(static_h, worlds=world).initial
    cols = run_policy_columns(static_h, "files", "main", [{"clutter": 0.5, "worlds": 3}], 0, "staticH",
                              lambda obs: action, world_override=world)
    packed, _ = sequence_worlds(static_h, "files", "main", [{"clutter": 0.5, "worlds": 3}], 0, world)
    env = NavigationEnv(static_h, stream="files", worlds=str(tmp_path / "w.json"))
    for k in range(3):
        info = episode(env, k, lambda obs: action)[-1][4]
        assert (info["steps"], info["collisions"], info["distance"]) == \
            (cols["steps"][k], cols["virtual_collisions"][k], cols["distance"][k])
    assert len(set(cols["steps"].tolist())) > 1  # the same world, each index its own random stream
    assert packed.which.tolist() == [0, 0, 0]
    _, other = world_at(static_h, "single", "main", 0, 5, 0.15)
    save_world(other, tmp_path / "x.json")
    suite = NavigationEnv(static_h, worlds=str(tmp_path))  # a directory of world files, in name order
    for k, start in ((0, world.start), (1, other.start), (2, world.start)):
        suite.reset(options={"world": k})
        assert np.array_equal(suite.scene[0]["start"], start)


def test_env_rates_measures_both(static_h):
    rates = env_rates(quick=True)
    assert set(rates) == {"env_steps_per_s", "vector_env_steps_per_s"}
    assert all(v > 0 for v in rates.values())
