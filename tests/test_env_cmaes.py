"""A third-party optimizer on the environment's default reward: CMA-ES (pycma) trains a linear
policy from staticH's parameters, and the trained policy solves at least as many held-out
worlds as its start. Slow (about a minute): ``pytest -m slow tests/test_env_cmaes.py``."""

import time

import numpy as np
import pytest
from helpers import settings_for

from sins_cli.run.env import NavigationVectorEnv

cma = pytest.importorskip("cma")

STATIC_H = np.array([0.2, 0.45, 0.2, 8.0])
TRAIN = 20          # worlds 0..19 for the fitness
HELD_OUT = 1000     # worlds 1000..1099 for the check
N_HELD_OUT = 100


def linear_policy(theta, lo, hi):
    """Observation float64[n, 8] -> actions float64[n, 4]: the parameters at lo + (hi - lo) x
    (b + W z), z the observation with its parameters normalised by their ranges; theta = (b, W)
    float64[4 + 32]. The environment clamps what falls outside the ranges."""
    b, w = theta[:4], theta[4:].reshape(4, 8)
    span = hi - lo

    def act(obs):
        z = np.concatenate([obs[:, :4], (obs[:, 4:] - lo) / span], axis=1)
        return lo + span * (b + z @ w.T)
    return act


def evaluate(settings, policy, first, n):
    """(mean default reward, worlds solved, mean steps of the solved) over worlds first..first+n-1."""
    venv = NavigationVectorEnv(n, settings)
    obs, _ = venv.reset(options={"world": first})
    total, done = np.zeros(n), np.zeros(n, dtype=bool)
    solved, steps = np.zeros(n, dtype=bool), np.zeros(n)
    while not done.all():
        obs, rewards, terminated, truncated, info = venv.step(policy(obs))
        total[~done] += rewards[~done]
        end = ~done & (terminated | truncated)
        solved[end], steps[end] = info["solved"][end], info["steps"][end]
        done |= end
    return float(total.mean()), int(solved.sum()), float(steps[solved].mean()) if solved.any() else float("nan")


@pytest.mark.slow
def test_cma_es_on_the_default_reward_solves_as_many_held_out_worlds_as_its_start():
    settings = settings_for("staticH", "world.shortest_path=false", "world.clutter=0.3")
    venv = NavigationVectorEnv(1, settings)
    lo, hi = venv.lo, venv.hi
    start = np.concatenate([(STATIC_H - lo) / (hi - lo), np.zeros(32)])
    t0 = time.perf_counter()
    es = cma.CMAEvolutionStrategy(start, 0.05, {"seed": 1, "maxiter": 25, "verbose": -9})
    while not es.stop():
        thetas = es.ask()
        es.tell(thetas, [-evaluate(settings, linear_policy(t, lo, hi), 0, TRAIN)[0] for t in thetas])
    trained = es.result.xbest
    before = evaluate(settings, linear_policy(start, lo, hi), HELD_OUT, N_HELD_OUT)
    after = evaluate(settings, linear_policy(trained, lo, hi), HELD_OUT, N_HELD_OUT)
    print(f"\nCMA-ES {es.result.evaluations} evaluations in {time.perf_counter() - t0:.0f} s; held-out worlds "
          f"{N_HELD_OUT}: start reward {before[0]:.3f}, solved {before[1]}, steps {before[2]:.1f}; "
          f"trained reward {after[0]:.3f}, solved {after[1]}, steps {after[2]:.1f}")
    assert after[1] >= before[1]
    assert after[0] > before[0]  # it learnt the task it was paid for, on worlds it never saw
