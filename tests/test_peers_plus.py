"""SINS+ in the peers report (sins_cli/report/peers_plus.py): SINS+ in SINS's place against SINS, LM and the
bandit with the same paired tests; its known-answer controls hold on its own values; a clearly worse SINS+
is found worse; no SINS+, no section."""

from __future__ import annotations

import numpy as np
import pandas as pd

from sins_cli.analysis.verdicts import WORSE
from sins_cli.report.document import Document
from sins_cli.report.peers_plus import plus_section, plus_tables
from test_peers_controls import MEANS

ESTIMATORS = list(MEANS)


def _reps(plus_steps: float = 1.0, seed: int = 5) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    rows = []
    for system in ("sins", "lm", "bandit", "static15", "sins_plus", "sins_plus_twin"):
        for r in range(10):
            values = {e: m * (1 + rng.normal(0, 0.03)) for e, m in MEANS.items()}
            if system.startswith("sins_plus"):
                values["avg_steps"] *= plus_steps
            rows.append({"sequence": "c50", "system": system, "point": system, "replication": r, **values})
    return pd.DataFrame(rows)


def _sets(reps):
    return [("set-1 worlds, c50", "peers_set1", "c50", None, reps, ESTIMATORS)]


def test_sins_plus_is_compared_with_sins_lm_and_the_bandit_only_and_its_controls_hold():
    comp, ctrl = plus_tables(_sets(_reps()), "bootstrap")
    assert set(comp["peer"]) == {"sins", "lm", "bandit"}
    assert set(ctrl["system"]) == {"sins_plus"} and "twin" in set(ctrl["control"])
    assert ctrl["passed"].all()


def test_a_sins_plus_taking_twice_the_steps_is_worse_in_steps_against_every_rival():
    comp, _ = plus_tables(_sets(_reps(plus_steps=2.0)), "bootstrap")
    steps = comp[comp["estimator"] == "avg_steps"]
    assert len(steps) == 3 and (steps["verdict"] == WORSE).all()


def test_without_sins_plus_there_is_no_section(tmp_path):
    reps = _reps()
    comp, ctrl = plus_tables(_sets(reps[~reps["system"].str.startswith("sins_plus")]), "bootstrap")
    doc = Document("t")
    plus_section(doc, comp, ctrl, ["set-1 worlds, c50"], "bootstrap", tmp_path)
    assert comp.empty and "SINS+" not in doc.markdown() and not list(tmp_path.iterdir())


def _twin_apart(reps: pd.DataFrame, by: float) -> pd.DataFrame:
    """SINS+'s twin shifted by ``by`` of every estimator's value: its comparisons with SINS+ then differ."""
    out = reps.copy()
    twin = out["system"] == "sins_plus_twin"
    for e in ESTIMATORS:
        out.loc[twin, e] *= 1 + by
    return out


def test_sins_plus_own_twin_is_a_calibration_that_decides_nothing(tmp_path):
    """A twin like SINS+ (the null) and a twin apart from SINS+ in every estimator (rate 100%): the same
    comparisons, decided by the same interval; the twin's differences are counted in one sentence (D121)."""
    base, _ = plus_tables(_sets(_twin_apart(_reps(), 0.0)), "t")
    for by, differ in ((0.0, 0), (0.2, len(ESTIMATORS))):
        comp, ctrl = plus_tables(_sets(_twin_apart(_reps(), by)), "t")
        pd.testing.assert_frame_equal(comp, base)
        doc = Document("t")
        plus_section(doc, comp, ctrl, ["set-1 worlds, c50"], "t", tmp_path)
        text = doc.markdown()
        assert (f"SINS+'s twin differs from SINS+ in {differ} of {len(ESTIMATORS)} comparisons" in text
                and "with Student's t, the interval that decides" in text and "decides nothing" in text)
        assert "D52" not in text and "second reading" not in text


def test_one_choice_of_interval_from_the_nulls_of_sins_and_sins_plus_each_pair_once():
    """D121: the skew-keeping nulls of SINS against every other system and of SINS+ against its rivals; SINS
    against SINS+ is one pair (one key), not two."""
    from sins_cli.report.peers import choose_sets

    method, _why, skew = choose_sets(_sets(_reps()), nulls=50)
    # SINS against lm, bandit, static15, sins_plus; SINS+ against lm and bandit (against SINS: the same pair)
    assert skew["comparisons"] == (4 + 2) * len(ESTIMATORS) and skew["nulls"] == skew["comparisons"] * 50
    assert sum(" sins - sins_plus" in k for k in skew["per"]) == len(ESTIMATORS)
    assert method in ("t", "bca", "bootstrap")
