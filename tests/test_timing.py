"""The timing run (experiment ``timing``, D65) and claim C10 on it.

- experiment=paper plans it after set 4: one task per clutter, every set-1 system in it;
- it goes through the ordinary store: a second run runs no task;
- its rows are set 1's worlds with set 1's outcomes, every repeat the same, the systems' order
  rotated per repeat; only the times differ;
- C10 reads it: two evaluations over the same stored rows (each read afresh) give the same verdict
  and the same numbers; without it C10 falls back to set 1's wall time, labelled so.
"""

import numpy as np
import pytest

from sins_cli.analysis import claims as C
from sins_cli.run import store, timing
from sins_cli.config import compose_config
from sins_cli.run.stages import run_stage
from sins_cli.run.tasks import plan_tasks

WORLDS = 6
SMALL = [f"experiment.sequences.c15=[{{clutter:0.15,worlds:{WORLDS}}}]",
         f"experiment.sequences.c50=[{{clutter:0.5,worlds:{WORLDS}}}]"]
SYSTEMS = ["static15", "static50", "staticH", "random", "sins-mc10-ms10-ci4"]
TIMES = ["cpu_ms", "wall_ms"]


def _overrides(results):
    return [f"results_dir={results}", "executor=serial", "quiet=true"] + SMALL


@pytest.fixture(scope="module")
def small_protocol():
    old = timing.REPLICATIONS, timing.REPEATS
    timing.REPLICATIONS, timing.REPEATS = 2, 3
    yield
    timing.REPLICATIONS, timing.REPEATS = old


@pytest.fixture(scope="module")
def runs(tmp_path_factory, small_protocol):
    """The timing stage run twice on one results directory (the second resumes), and set 1 on the same worlds."""
    results = tmp_path_factory.mktemp("timing") / "results"
    first = run_stage("timing", _overrides(results), quiet=True)
    second = run_stage("timing", _overrides(results), quiet=True)
    run_stage("set1", [f"results_dir={results}", "executor=serial", "quiet=true", f"worlds={WORLDS}",
                       "replications=2"], quiet=True)
    return results, first, second


def test_the_paper_plans_the_timing_run_after_set4_one_task_per_clutter():
    stages = list(compose_config([]).experiment.stages)
    assert stages.index("timing") > stages.index("set4")
    ov = ["experiment=timing"]
    tasks = plan_tasks(compose_config(ov), ov)
    assert sorted(t.sequence for t in tasks) == ["c15", "c50"]
    for t in tasks:
        assert t.settings["timing"]["points"] == SYSTEMS and t.stream == "set1" and timing.is_timing(t)
        assert t.segments == [{"clutter": {"c15": 0.15, "c50": 0.5}[t.sequence], "worlds": 40}]
        assert (t.settings["timing"]["replications"], t.settings["timing"]["repeats"]) == (timing.REPLICATIONS,
                                                                                       timing.REPEATS)


def test_the_timing_stage_resumes(runs):
    _results, first, second = runs
    assert (first.tasks, first.ran) == (2, 2)
    assert (second.tasks, second.ran, second.skipped) == (2, 0, 2)


def test_rows_are_set1s_worlds_and_outcomes_in_every_repeat_with_rotated_order(runs):
    results, _first, _second = runs
    df = store.read_metrics(results, "timing")
    assert len(df) == 2 * len(SYSTEMS) * 2 * WORLDS * 3  # clutters x systems x replications x worlds x repeats
    assert (df["cpu_ms"] > 0).all() and (df["wall_ms"] > 0).all()
    keys = ["point", "sequence", "replication", "world_index"]
    outcome = ["world_seed", "solved", "steps", "virtual_collisions"]
    per_repeat = [g.sort_values(keys)[keys + outcome].reset_index(drop=True) for _, g in df.groupby("repeat")]
    for other in per_repeat[1:]:
        assert other.equals(per_repeat[0])
    s1 = store.read_metrics(results, "set1")
    merged = per_repeat[0].merge(s1[keys + outcome], on=keys, suffixes=("", "_set1"))
    assert len(merged) == len(per_repeat[0])
    for c in outcome:
        assert (merged[c] == merged[c + "_set1"]).all(), c
    for repeat, g in df.groupby("repeat"):  # the systems' order rotates by one per repeat
        got = g.groupby("point")["order"].first()
        assert all(got[p] == (k - repeat) % len(SYSTEMS) for k, p in enumerate(SYSTEMS))


def test_c10_gives_the_same_verdict_and_numbers_twice_on_the_same_stored_rows(runs):
    results, _first, _second = runs
    claims = [C.evaluate_claim("C10", {"timing": store.read_metrics(results, "timing"),
                                       "set1": store.read_metrics(results, "set1")}) for _ in range(2)]
    a, b = claims
    assert a.verdict == b.verdict and a.verdict != "not run"
    assert a.ours == b.ours and a.note == b.note
    assert [(c.label, c.estimate, c.lo, c.hi, c.verdict) for c in a.comparisons] == \
        [(c.label, c.estimate, c.lo, c.hi, c.verdict) for c in b.comparisons]
    assert len(a.comparisons) == 6 and all("CPU time (timing run)" in c.label for c in a.comparisons)
    assert "replications (n=2)" in a.note


def test_c10_is_the_ratio_of_mean_fastest_repeats(runs):
    results, _first, _second = runs
    df = store.read_metrics(results, "timing")
    fastest = df.groupby(["point", "sequence", "replication", "world_index"])["cpu_ms"].min()
    claim = C.evaluate_claim("C10", {"timing": df})
    c = next(c for c in claim.comparisons if c.label.startswith("c50") and c.label.endswith("/ static50"))
    mean = fastest.groupby(["point", "sequence"]).mean()
    assert np.isclose(c.estimate, mean[("sins-mc10-ms10-ci4", "c50")] / mean[("static50", "c50")])


def test_without_the_timing_run_c10_reads_set1s_wall_time_labelled_so(runs):
    results, _first, _second = runs
    claim = C.evaluate_claim("C10", {"set1": store.read_metrics(results, "set1")})
    assert claim.verdict != "not run"
    assert all("wall time (set 1; no timing run)" in c.label for c in claim.comparisons)
    assert C.evaluate_claim("C10", {}).verdict == "not run"



@pytest.mark.slow
@pytest.mark.parametrize("executor", ["local", "dask"])
def test_every_executor_gives_the_same_rows_but_the_times(tmp_path, executor, runs):
    results, _first, _second = runs
    own = tmp_path / "results"
    run_stage("timing", _overrides(own)[:1] + [f"executor={executor}", "executor.workers=2", "quiet=true"] + SMALL,
              quiet=True)
    keys = ["point", "sequence", "replication", "world_index", "repeat"]
    a, b = (store.read_metrics(r, "timing").drop(columns=TIMES + ["time_ms"]).sort_values(keys).reset_index(drop=True)
            for r in (results, own))
    assert a.equals(b)
