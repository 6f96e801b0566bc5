"""The ablation's decision rule (pipelines/ablate_defaults.py) on inputs of known answer."""

import numpy as np

from pipelines import ablate_defaults as A


def _noise(seed, shape=(10, 2), scale=1.0):
    return np.random.default_rng(seed).normal(0.0, scale, size=shape)


def test_a_variant_against_itself_is_not_clearly_better():
    solved = 90 + _noise(1)
    steps = 120 + _noise(2, scale=10)
    c = A.compare(solved, solved, steps, steps, "self")
    assert c["d_solved"] == 0.0 and c["d_lo"] == 0.0 and c["d_hi"] == 0.0
    assert c["r_steps"] == 1.0
    assert not A.clearly_better(c)
    assert A.decide("base", {"same": c}) == "base"


def test_more_worlds_solved_is_clearly_better():
    base = 90 + _noise(3)
    steps = 120 + _noise(4, scale=5)
    c = A.compare(base + 5.0, base, steps, steps, "more")
    assert c["d_lo"] > 0 and A.clearly_better(c)
    assert A.decide("base", {"more": c}) == "more"


def test_fewer_steps_without_losing_worlds_is_clearly_better_but_losing_worlds_is_not():
    base = 90 + _noise(5)
    steps = 120 + _noise(6, scale=5)
    faster = A.compare(base, base, 0.8 * steps, steps, "faster")
    assert A.clearly_better(faster)
    lossy = A.compare(base - 3.0, base, 0.8 * steps, steps, "lossy")
    assert lossy["d_hi"] < -1 and not A.clearly_better(lossy)
    assert A.decide("base", {"lossy": lossy}) == "base"


def test_noise_alone_is_not_clearly_better():
    # two independent draws of the same distribution: differences within noise
    picks = 0
    for seed in range(20):
        a, b = 90 + _noise(100 + seed, scale=3), 90 + _noise(200 + seed, scale=3)
        sa, sb = 120 + _noise(300 + seed, scale=10), 120 + _noise(400 + seed, scale=10)
        picks += A.clearly_better(A.compare(a, b, sa, sb, f"noise{seed}"))
    assert picks <= 3  # a 95% CI above 0 by chance: about 1 in 40 per draw


def test_ties_go_to_fewer_steps():
    c1 = {"d_solved": 3.0, "d_lo": 1.0, "d_hi": 5.0, "r_steps": 0.99, "r_lo": 0.9, "r_hi": 1.1}
    c2 = {"d_solved": 2.5, "d_lo": 0.5, "d_hi": 4.5, "r_steps": 0.90, "r_lo": 0.85, "r_hi": 0.95}
    c3 = {"d_solved": 1.0, "d_lo": 0.2, "d_hi": 2.0, "r_steps": 0.50, "r_lo": 0.45, "r_hi": 0.55}
    assert A.decide("base", {"a": c1, "b": c2, "c": c3}) == "b"
