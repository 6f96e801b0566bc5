"""A pair compared either way round gives one answer (D96): "SINS+ against SINS" is the mirror of "SINS against
SINS+" (estimate and intervals negated, better and worse swapped), since the bootstrap's resamples are keyed by the
pair, not by which system is the base; SINS's own comparisons keep their keys."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import sins_cli.analysis.peers as peers
from sins_cli.analysis.peers import DIRECTION, _by_system, _values, compare_values, comparisons, pair_order
from sins_cli.analysis.verdicts import BETTER, UNCLEAR, WORSE

MEANS = {"percent_solved": 95.0, "avg_steps": 190.0, "avg_distance": 130.0, "avg_actual_optimal": 3.3,
         "avg_virtual_collisions": 3.2, "avg_time_ms": 0.3}
SWAP = {BETTER: WORSE, WORSE: BETTER, UNCLEAR: UNCLEAR}


def _reps(seed: int) -> pd.DataFrame:
    """Four systems whose means differ by about their noise, so verdicts of every kind occur."""
    rng = np.random.default_rng(seed)
    shift = {"sins": 0.0, "sins_plus": 0.02, "lm": -0.03, "bandit": 0.01}
    rows = []
    for system, s in shift.items():
        for r in range(10):
            values = {e: m * (1 + s + rng.normal(0, 0.03)) for e, m in MEANS.items()}
            rows.append({"sequence": "c15", "system": system, "point": system, "replication": r, **values})
    return pd.DataFrame(rows)


def _row(table: pd.DataFrame, peer: str, estimator: str) -> pd.Series:
    return table[(table["peer"] == peer) & (table["estimator"] == estimator)].iloc[0]


def _mirror_mismatches(reps: pd.DataFrame, method: str) -> list:
    one = comparisons(reps, "w", "c15", list(MEANS), base="sins", method=method)
    other = comparisons(reps, "w", "c15", list(MEANS), base="sins_plus", method=method)
    bad = []
    for e in MEANS:
        a, b = _row(one, "sins_plus", e), _row(other, "sins", e)
        same = (a["estimate"] == -b["estimate"] and a["lo"] == -b["hi"] and a["hi"] == -b["lo"]
                and a["t_lo"] == -b["t_hi"] and a["t_hi"] == -b["t_lo"] and a["verdict"] == SWAP[b["verdict"]])
        if not same:
            bad.append(e)
    return bad


@pytest.mark.parametrize("method", ["bootstrap", "t"])
def test_a_pair_either_way_round_is_one_mirrored_answer(method):
    verdicts = set()
    for seed in range(6):
        reps = _reps(seed)
        assert _mirror_mismatches(reps, method) == []
        verdicts |= set(comparisons(reps, "w", "c15", list(MEANS), base="sins_plus", method=method)["verdict"])
    assert {BETTER, WORSE, UNCLEAR} <= verdicts  # the data make every verdict, not only "no clear difference"


def test_keyed_by_the_base_the_two_orientations_disagree(monkeypatch):
    """The control that must fail: with the key following the base (as before D96), the bootstrap's intervals of
    the two orientations are not mirrors, so the test above can tell."""
    monkeypatch.setattr(peers, "pair_order", lambda base, peer: (base, peer))
    assert _mirror_mismatches(_reps(0), "bootstrap") != []


def test_the_orientation_puts_the_bases_first_in_their_order():
    assert pair_order("sins", "lm") == ("sins", "lm")
    assert pair_order("sins_plus", "bandit") == ("sins_plus", "bandit")
    assert pair_order("sins_plus", "sins") == ("sins", "sins_plus")
    assert pair_order("sins", "sins_plus") == ("sins", "sins_plus")
    assert pair_order("lm", "bandit") == ("lm", "bandit")


def test_sins_and_sins_plus_against_the_peers_keep_their_keys():
    """Every comparison with a base first keeps the key it had, so its interval is unchanged."""
    reps = _reps(1)
    groups = _by_system(reps, "c15")
    for base in ("sins", "sins_plus"):
        table = comparisons(reps, "w", "c15", list(MEANS), base=base)
        for peer in ("lm", "bandit"):
            for e in MEANS:
                c = compare_values(_values(groups, base, e), _values(groups, peer, e), e, f"peers w {e} {base} - {peer}")
                r = _row(table, peer, e)
                assert (r["lo"], r["hi"], r["verdict"]) == (c["lo"], c["hi"], c["verdict"])
    assert set(DIRECTION) >= set(MEANS)
