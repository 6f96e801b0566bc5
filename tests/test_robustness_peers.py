"""SINS+ and the peers in the robustness grid (docs/robustness.md, D93): their conditions, their tasks (the ones
Hydra plans), the rule that labels a comparison robust, given known answers, and a small grid end to end."""

from __future__ import annotations

import pandas as pd
import pytest

from helpers import LINE, invoke

SMALL = ["worlds=4", "replications=2", "max_steps=200", "executor=serial"]


def _conditions(*overrides):
    from sins_cli.config import compose_config
    from sins_cli.run import robustness as R

    return R.conditions_of(compose_config(SMALL + list(overrides)))


def test_the_peers_run_on_the_baseline_and_every_seed_kept_but_not_under_a_reading():
    every = {c.name: c for c in _conditions("robustness.seeds=[0,2]")}
    peers = [c for c in every.values() if c.kind == "peers"]
    assert [c.name for c in peers] == ["peers", "peers-seed-2"]
    assert (every["peers"].suffix, every["peers"].seed_name) == ("", "baseline")
    assert (every["peers-seed-2"].suffix, every["peers-seed-2"].seed_name) == ("__robust-seed-2", "seed-2")
    assert every["peers-seed-2"].suffix == every["seed-2"].suffix
    subset = [c.name for c in _conditions("robustness.seeds=[0,1,2]", "robustness.conditions=[seed-1,no_overlap]")]
    assert subset == ["baseline", "seed-1", "no_overlap", "peers", "peers-seed-1"]
    assert not [c for c in _conditions("robustness.peers=false") if c.kind == "peers"]


@pytest.mark.parametrize("name", ["peers", "peers-mine"])
def test_a_reading_may_not_take_a_peers_conditions_name(tmp_path, name):
    r = invoke("robustness", f"results_dir={tmp_path / 'r'}", f"reports_dir={tmp_path / 'p'}", *SMALL,
               f"+robustness.readings.{name}=['sins.lam=0.5']")
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and LINE.match(lines[0]) and f"robustness.readings.{name}" in lines[0], r.output
    assert not (tmp_path / "r").exists()


def test_a_peers_conditions_tasks_are_the_tasks_hydra_plans_for_the_peers_on_its_seed():
    from sins_cli.config import compose_config
    from sins_cli.run import robustness as R
    from sins_cli.run.plan import plan_run

    grid = ["robustness.seeds=[0,1]", "robustness.readings={}"]
    conditions = {c.name: c for c in R.conditions_of(compose_config(SMALL + grid))}
    cond, seed = conditions["peers-seed-1"], conditions["seed-1"]
    _, plans = plan_run(SMALL + grid + ["experiment=peers"])
    mine = R.derive(cond, plans, R.check_reading(seed, SMALL + grid))  # what pipelines.robustness.plan does
    _, planned = plan_run(SMALL + grid + ["experiment=peers", "seed=1"], "__robust-seed-1")
    assert [s for s, _e, _t in mine] == [s for s, _o, _t in planned] == ["peers_set1", "peers_unseen_c30",
                                                                         "peers_unseen_large", "peers_unseen_small"]
    for (_s, name, tasks), (_s2, _o, theirs) in zip(mine, planned):
        assert name.endswith("__robust-seed-1") and len(tasks) == len(theirs) > 0
        for a, b in zip(tasks, theirs):
            assert (a.experiment, a.stream, a.task_id, a.config_hash) == (b.experiment, b.stream, b.task_id,
                                                                            b.config_hash)
            assert a.settings == b.settings


def _rows(verdicts: dict) -> pd.DataFrame:
    """Comparison rows: {(seed condition, peer, estimator): verdict} for base sins_plus on one world set."""
    return pd.DataFrame([{"condition": f"peers-{c}", "seed_condition": c, "base": "sins_plus", "peer": p,
                          "world_set": "w", "estimator": e, "estimate": 0.0, "lo": 0.0, "hi": 0.0, "method": "t",
                          "verdict": v} for (c, p, e), v in verdicts.items()])


def test_the_robustness_label_of_a_comparison_and_the_counts_per_pair_give_the_known_answers():
    from sins_cli.analysis.robustness import ROBUST, SEED, peer_counts, peer_summary

    seeds = ("baseline", "seed-1", "seed-2")
    verdicts = {}
    for c in seeds:
        verdicts[(c, "sins", "steps")] = "better"                              # better on every seed: robust
        verdicts[(c, "sins", "solved")] = "worse" if c != "seed-2" else "no clear difference"  # moves on one seed
        verdicts[(c, "lm", "steps")] = "no clear difference"                   # no difference anywhere: robust
    verdicts[("seed-1", "lm", "solved")] = "worse"  # the baseline lacks it: not summarised
    s = peer_summary(_rows(verdicts)).set_index(["peer", "estimator"])
    assert s.loc[("sins", "steps"), "robustness"] == ROBUST and s.loc[("sins", "steps"), "same"] == 3
    assert s.loc[("sins", "solved"), "robustness"] == SEED and s.loc[("sins", "solved"), "same"] == 2
    assert s.loc[("sins", "solved"), "other_verdicts"] == "seed-2: no clear difference"
    assert s.loc[("lm", "steps"), "robustness"] == ROBUST and ("lm", "solved") not in s.index
    counts = peer_counts(_rows(verdicts), peer_summary(_rows(verdicts)), "better", "worse").set_index("peer")
    assert counts.loc["sins", ["baseline_better", "robust_better", "baseline_worse", "robust_worse"]].tolist() == [1, 1,
                                                                                                                  1, 0]
    assert counts.loc["sins", ["seed-2_better", "seed-2_worse", "seed-1_worse"]].tolist() == [1, 0, 1]
    assert counts.loc["lm", ["baseline_better", "baseline_worse", "seed-1_worse"]].tolist() == [0, 0, 1]


@pytest.mark.slow
def test_a_small_grid_with_the_peers_on_two_seeds_reports_them_and_reruns_nothing(tmp_path):
    from pipelines import robustness
    from sins_cli.report.robustness_peers import peers_tables
    from sins_cli.run import reuse

    ov = SMALL + [f"results_dir={tmp_path / 'r'}", f"reports_dir={tmp_path / 'p'}", "robustness.seeds=[0,1]",
                  "robustness.conditions=[seed-1]"]
    robustness.run(ov, log=lambda _line: None, paper_report=False)
    rows, ctrl, summary, counts = peers_tables(tmp_path / "r")
    assert set(rows["seed_condition"]) == {"baseline", "seed-1"} and set(ctrl["base"]) == {"sins", "sins_plus"}
    assert (summary["seeds"] == 2).all() and len(summary) == len(rows) // 2
    plus = counts[(counts["base"] == "sins_plus") & (counts["peer"] == "sins")].iloc[0]
    assert plus["comparisons"] == 49
    text = (tmp_path / "p" / "robustness" / "report.md").read_text()
    assert "| SINS+ against SINS | 49 |" in text
    cfg, conditions, derived = robustness.plan(ov)
    index = reuse.finished_index(cfg.results_dir, [e for c in conditions for _s, e, _t in derived[c.name]])
    _line, est = robustness.plan_line(cfg, conditions, derived, index)
    assert est.tasks == 0
