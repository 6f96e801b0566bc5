"""A cautious rule, an example of an adaptive controller from a user's own package.

After a virtual collision it raises the obstacle gain and lowers the goal gain; when the robot hardly
moves it adds noise (gain and persistence); after a good interval it leans back towards the goal, with
less noise. Each change is ``rate`` (its setting, ``plugins.cautious.rate``) of the gain's span, kept
inside fixed bounds that lie within the default ``params.*``. Its state, kept across a sequence's worlds,
is the rate and a running mean of the obstacle density it has perceived, which scales how strongly a
collision raises the obstacle gain: a rule that learns, a little, what its worlds are like.
"""

import numpy as np
from numba import njit

from sins_cli.model.plugins import Controller

LO = np.array([0.2, 0.1, 0.0, 1.0])   # obstacle gain, goal gain, noise gain, noise persistence
HI = np.array([5.0, 2.0, 2.0, 15.0])


@njit(cache=True)
def step(inputs, params, outcome, state):
    """inputs: the four perceived inputs; params: the parameters in use; outcome: (collisions, net speed,
    progress, good); state: (rate, mean density, intervals seen)."""
    rate = state[0]
    state[2] += 1.0
    state[1] += (inputs[0] - state[1]) / state[2]
    out = params.copy()
    span = HI - LO
    if outcome[0] > 0:
        out[0] += rate * span[0] * (1.0 + state[1])
        out[1] -= rate * span[1]
    elif outcome[1] < 0.2:
        out[2] += rate * span[2]
        out[3] += rate * span[3]
    elif outcome[3] > 0.5:
        out[1] += rate * span[1]
        out[2] -= rate * span[2]
    return np.minimum(np.maximum(out, LO), HI)


def initial_state(settings):
    return np.array([float(settings["rate"]), 0.0, 0.0])


SYSTEM = Controller(step=step, summary="an example rule: cautious after collisions, noisy when stuck",
                    state_size=3, initial_state=initial_state, settings={"rate": 0.05}, start="staticH")
