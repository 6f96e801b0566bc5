"""The claims pooled over root seeds (D117) and the grid's directional labels, on inputs computed by hand."""

import math

import numpy as np
import pandas as pd
import pytest

from sins_cli.analysis import robustness as A
from sins_cli.analysis.pooling import ALPHA_HET, pool, pooled, pooled_claims

Z = 1.959963984540054


def test_fixed_effect_by_hand():
    # two seeds, 1 and 3, SE 1 each: the mean 2, SE 1/sqrt(2); Q = 1 + 1 = 2 on 1 df, p = 0.157 > 0.10
    got = pool([1.0, 3.0], [1.0, 1.0], "difference", "CI lower bound > 0")
    assert got["model"] == "fixed" and got["k"] == 2
    assert got["estimate"] == pytest.approx(2.0)
    assert (got["lo"], got["hi"]) == pytest.approx((2 - Z / math.sqrt(2), 2 + Z / math.sqrt(2)))
    assert got["q"] == pytest.approx(2.0) and got["q_p"] == pytest.approx(0.1572992, abs=1e-6)
    assert got["verdict"] == "holds"
    # the same seeds against a margin the pooled interval straddles
    assert pool([1.0, 3.0], [1.0, 1.0], "difference", "CI lower bound > 1")["verdict"] == "inconclusive"


def test_heterogeneous_seeds_get_random_effects_and_a_wider_interval():
    # 0, 4, 8, 12 with SE 1: Q = 36 + 4 + 4 + 36 = 80 (p ~ 0); DerSimonian-Laird tau^2 = (80 - 3) / (4 - 1) = 25.67
    got = pool([0.0, 4.0, 8.0, 12.0], [1.0] * 4, "difference", "CI lower bound > 0")
    assert got["q"] == pytest.approx(80.0) and got["q_p"] < ALPHA_HET
    assert got["model"] == "random" and got["tau2"] == pytest.approx(77 / 3)
    se = math.sqrt((1 + 77 / 3) / 4)
    assert (got["lo"], got["hi"]) == pytest.approx((6 - Z * se, 6 + Z * se))
    assert got["hi_fixed"] - got["lo_fixed"] == pytest.approx(2 * Z * 0.5)
    assert got["hi"] - got["lo"] > 5 * (got["hi_fixed"] - got["lo_fixed"])
    assert got["verdict"] == "holds"  # 6 - 1.96 x 2.58 = 0.94 > 0
    assert pool([0.0, 4.0, 8.0, 12.0], [1.0] * 4, "difference", "CI lower bound > 2")["verdict"] == "inconclusive"


def test_a_ratio_is_pooled_on_the_log_scale():
    got = pool([2.0, 2.0], [0.2, 0.2], "ratio", "CI upper bound < 2.5")
    assert got["estimate"] == pytest.approx(2.0)
    assert got["hi"] == pytest.approx(2.0 * math.exp(Z * 0.1 / math.sqrt(2)))
    assert got["verdict"] == "holds"
    assert pool([2.0, 2.0], [0.2, 0.2], "ratio", "CI upper bound < 1.5")["verdict"] == "does not hold"


def test_seeds_without_noise_or_replications_are_left_out():
    assert pool([1.0, 2.0], [0.0, 1.0], "difference", "CI lower bound > 0")["k"] == 1
    assert pool([1.0, 2.0], [0.0, 1.0], "difference", "CI lower bound > 0")["verdict"] == "inconclusive"


def _grid(rows):
    cols = ["condition", "kind", "claim", "comparison", "estimate", "lo", "hi", "verdict", "statistic", "criterion",
            "n", "estimate_t", "se"]
    return pd.DataFrame([dict(zip(cols, r)) for r in rows])


def test_pooling_turns_four_inconclusive_seeds_into_a_verdict():
    """Each seed alone: -3.5, SE 1.2, against the margin -2 (hi -1.15: inconclusive); pooled, SE 0.6: hi -2.32."""
    rows = []
    for cond, kind in (("baseline", "baseline"), ("seed-1", "seed"), ("seed-2", "seed"), ("seed-3", "seed"),
                       ("some-reading", "reading")):
        rows.append((cond, kind, "C2", "c50 solved, sins - static50", -3.5, -5.9, -1.15, "inconclusive",
                     "difference", "CI lower bound > -2", 10, -3.5 if kind != "reading" else 50.0, 1.2))
        rows.append((cond, kind, "C2", "c50 collisions, sins - static50", -3.0, -5.0, -1.0, "holds",
                     "difference", "CI upper bound < 0", 10, -3.0, 1.0))
    p = pooled(_grid(rows))
    assert list(p["k"]) == [4, 4]  # the reading is not a seed
    solved = p.iloc[0]
    assert solved["estimate"] == pytest.approx(-3.5) and solved["hi"] == pytest.approx(-3.5 + Z * 0.6)
    assert solved["verdict"] == "does not hold" and p.iloc[1]["verdict"] == "holds"
    claims = pooled_claims(p).set_index("claim")
    assert claims.loc["C2", "pooled_verdict"] == "does not hold"
    assert claims.loc["C2", "pooled_models"] == "fixed 2" and claims.loc["C2", "heterogeneous"] == 0


def test_directional_labels():
    def v(seeds, readings):
        rows = [("baseline", "baseline", "C1", seeds[0])] + [(f"seed-{i}", "seed", "C1", x)
                                                            for i, x in enumerate(seeds[1:], 1)]
        rows += [(f"r{i}", "reading", "C1", x) for i, x in enumerate(readings)]
        return A.summary(pd.DataFrame(rows, columns=A.VERDICT_COLUMNS)).iloc[0]

    assert v(["holds"] * 4, ["holds"] * 3)["label"] == "holds on every seed and reading"
    assert v(["does not hold"] * 4, ["does not hold"])["label"] == "fails on every seed and reading"
    assert v(["inconclusive"] * 2, [])["label"] == "inconclusive on every seed and reading"
    got = v(["inconclusive", "holds", "inconclusive", "inconclusive"], ["inconclusive", "holds", "inconclusive"])
    assert got["label"] == "holds on 1 of 4 seeds, 1 of 3 readings" and got["readings_changing"] == "r1"
    # the old label said "robust" for a claim that holds on no seed: the new one says so
    got = v(["does not hold"] * 4, ["does not hold", "inconclusive"])
    assert got["label"] == "holds on 0 of 4 seeds, 0 of 2 readings" and got["robustness"] == A.READING
