"""The SINS+ protocol's choice (pipelines/tune_sins_plus.py, steps 3-4) on hand-made comparisons."""

from pipelines import tune_sins_plus as t


def _c(d, d_lo, r, r_hi):
    return {"d_solved": d, "d_lo": d_lo, "d_hi": d + 1, "r_steps": r, "r_lo": r - 0.05, "r_hi": r_hi}


def test_the_clearly_better_candidate_with_the_most_solved_wins():
    comps = {100: _c(0.5, 0.1, 0.99, 1.02), 300: _c(2.0, 0.5, 1.01, 1.05), 1000: _c(-3.0, -4.0, 0.8, 0.85)}
    assert t.choose(comps) == (300, True)


def test_within_a_point_the_fewest_steps_win():
    comps = {100: _c(2.0, 0.5, 0.97, 1.0), 300: _c(1.5, 0.2, 0.90, 0.93), 1000: _c(0.0, -2.0, 1.0, 1.1)}
    assert t.choose(comps) == (300, True)


def test_none_clearly_better_still_defines_sins_plus_and_says_so():
    comps = {100: _c(-0.2, -1.5, 1.02, 1.08), 300: _c(0.3, -0.9, 0.98, 1.01), 1000: _c(0.1, -0.7, 0.96, 0.99)}
    assert t.choose(comps) == (1000, False)  # 0.3 and 0.1 within a point: the fewer steps


def test_the_variants_hold_the_baseline_the_candidates_and_the_record():
    v = t.variants()
    assert list(v)[0] == t.BASELINE and not any("selection" in o or "memory" in o for o in v[t.BASELINE])
    for m in t.CANDIDATES:
        assert {"sins.selection=goal", "sins.memory=indexed", f"sins.max_cases={m}"} <= set(v[t._label(m)])
