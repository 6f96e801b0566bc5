"""The Gymnasium environments' reward (``sins_cli.run.env``; D109): the task by default.

One formula for every interval: reward = goal x reached - step x steps - collision x virtual
collisions + good_interval x good outcome, with the interval's steps, collisions and SINS's
good-outcome signal (``learning.is_good_outcome``, 1 or 0) from the stepping kernel's ``sums``.
The presets: ``"task"`` pays reaching the goal and charges time and collisions; ``"good_interval"``
pays SINS's signal alone, the reward SINS itself learns from (section 2.4.4).
"""

from __future__ import annotations

import numpy as np

# the reward's terms, in the order of ``reward_weights``; the presets a ``reward`` may name (D109)
REWARD_TERMS = ("goal", "step", "collision", "good_interval")
REWARDS = {"task": {"goal": 1.0, "step": 0.001, "collision": 0.01}, "good_interval": {"good_interval": 1.0}}


def reward_weights(reward) -> np.ndarray:
    """float64[4], the weights of ``REWARD_TERMS`` that ``reward`` names: a preset of ``REWARDS``
    or a dict of weights (a term not named weighs 0)."""
    if isinstance(reward, str):
        if reward not in REWARDS:
            raise ValueError(f"reward {reward!r} is neither a preset ({', '.join(REWARDS)}) nor a dict of weights")
        reward = REWARDS[reward]
    if not isinstance(reward, dict):
        raise ValueError(f"reward is a preset ({', '.join(REWARDS)}) or a dict of weights, not {reward!r}")
    unknown = sorted(set(reward) - set(REWARD_TERMS))
    if unknown:
        raise ValueError(f"reward weights are named {', '.join(REWARD_TERMS)}, not {', '.join(map(str, unknown))}")
    weights = np.array([float(reward.get(term, 0.0)) for term in REWARD_TERMS])
    if not np.all(np.isfinite(weights)):
        raise ValueError(f"reward weights are finite numbers, not {reward}")
    return weights


def interval_rewards(weights: np.ndarray, sums: np.ndarray, reached: np.ndarray) -> np.ndarray:
    """Each robot's reward for its last interval (D109): goal x reached - step x steps -
    collision x virtual collisions + good_interval x good outcome, from its ``sums`` row."""
    goal, step, collision, good = weights
    return goal * reached - step * sums[:, 4] - collision * sums[:, 5] + good * sums[:, 6]
