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


def test_sins_plus_own_twin_reading_is_added_only_where_its_rate_is_above_the_limit(tmp_path):
    """A twin like SINS+ (the null): one sentence, the same interval. A twin apart from SINS+ in every estimator
    (rate 100%): the verdicts again under the t interval D52 would choose, beside the ones the report decided."""
    for by, expected in ((0.0, "chooses the same interval"), (0.2, "would choose the Student t interval")):
        comp, ctrl = plus_tables(_sets(_twin_apart(_reps(), by)), "bootstrap")
        doc = Document("t")
        plus_section(doc, comp, ctrl, ["set-1 worlds, c50"], "bootstrap", tmp_path)
        text = doc.markdown()
        assert expected in text
        assert ("a second reading" in text) == (by > 0)
