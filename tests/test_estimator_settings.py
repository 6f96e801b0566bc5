"""The estimator settings are arguments, not state: a result depends on its rows and settings alone, in
this process or in a spawned worker (which inherits nothing), and in whatever order settings are used."""

from __future__ import annotations

import dataclasses
import multiprocessing

import numpy as np
import pandas as pd
import pytest

from sins_cli.analysis import estimators as E
from sins_cli.config import compose_config

SOLVED_K4 = E.EstimatorSettings(ratio_over="solved", barn_k=4.0)


def _rows() -> pd.DataFrame:
    """Two replications of four worlds with a reference: unsolved and collided worlds, and steps between
    2 and 4 optimal times, so that ratio_over and barn_k both move the values."""
    n = 8
    return pd.DataFrame({
        "sequence": "s", "point": "p", "replication": [0] * 4 + [1] * 4, "world_index": list(range(4)) * 2,
        "solved": [True, False, True, True, True, True, False, True],
        "steps": [30, 500, 25, 12, 35, 20, 500, 14], "distance": np.linspace(20.0, 90.0, n),
        "actual_optimal_ratio": [1.2, 9.0, 1.1, 1.05, 1.3, 1.0, 8.0, 1.15],
        "virtual_collisions": [0, 3, 1, 0, 0, 0, 2, 0], "time_ms": np.linspace(0.1, 0.8, n),
        "optimal_time": [10.0, 10.0, 8.0, 6.0, 10.0, 9.0, 10.0, 7.0]})


def _values(call, rows: pd.DataFrame, settings: E.EstimatorSettings) -> dict:
    """Every function that reads the settings, called through ``call`` (here, or in a worker)."""
    kw = {"settings": settings}
    return {"estimators": pd.Series(call(E.estimators_of, (rows,), kw)),
            "final": call(E.final_table, (rows,), kw),
            "reps": call(E.per_replication, (rows,), kw),
            "cumulative": call(E.cumulative, (rows, "avg_actual_optimal"), kw),
            "barn": pd.Series(call(E.barn_scores, (rows,), kw))}


def _here(f, args, kw):
    return f(*args, **kw)


def _assert_same(a: dict, b: dict) -> None:
    for key in a:
        check = pd.testing.assert_frame_equal if isinstance(a[key], pd.DataFrame) else pd.testing.assert_series_equal
        check(a[key], b[key], check_exact=True)


def _differs(a: dict, b: dict) -> bool:
    try:
        _assert_same(a, b)
    except AssertionError:
        return True
    return False


def test_a_spawned_worker_computes_exactly_what_this_process_does():
    rows = _rows()
    here = _values(_here, rows, SOLVED_K4)
    with multiprocessing.get_context("spawn").Pool(1) as pool:  # a fresh interpreter: no state of this one
        there = _values(pool.apply, rows, SOLVED_K4)
    _assert_same(here, there)
    defaults = _values(_here, rows, E.DEFAULT_SETTINGS)
    for key in ("estimators", "final", "reps", "cumulative", "barn"):  # the settings matter to each of them
        assert _differs({key: here[key]}, {key: defaults[key]}), key


def test_the_order_settings_are_used_in_does_not_matter():
    rows = _rows()
    solved = _values(_here, rows, E.EstimatorSettings(ratio_over="solved"))
    every = _values(_here, rows, E.EstimatorSettings(ratio_over="all"))
    again = _values(_here, rows, E.EstimatorSettings(ratio_over="solved"))
    _assert_same(solved, again)
    assert _differs(solved, every)
    ratio = rows["actual_optimal_ratio"]
    assert every["estimators"]["avg_actual_optimal"] == pytest.approx(ratio.mean())
    assert solved["estimators"]["avg_actual_optimal"] == pytest.approx(ratio[rows["solved"]].mean())
    _assert_same(every, _values(_here, rows, E.DEFAULT_SETTINGS))  # "all" is the default


def test_the_settings_are_the_configs_checked_and_immutable():
    assert E.EstimatorSettings.of(compose_config([]).estimators) == E.DEFAULT_SETTINGS == E.EstimatorSettings()
    cfg = compose_config(["estimators.ratio_over=solved", "estimators.barn_k=4",
                          "estimators.barn_collision_fails=false"])
    assert E.EstimatorSettings.of(cfg.estimators) == E.EstimatorSettings("solved", 4.0, False)
    with pytest.raises(dataclasses.FrozenInstanceError):
        E.DEFAULT_SETTINGS.ratio_over = "solved"
    with pytest.raises(ValueError, match="estimators.ratio_over"):
        E.EstimatorSettings(ratio_over="some")
    for k in (0, -1.0, 8.5, "far", None):
        with pytest.raises(ValueError, match="estimators.barn_k"):
            E.EstimatorSettings(barn_k=k)
