"""The readings of what the paper leaves open that are settings of their own (D135-D137): the learner that
forgets between worlds, the environment history kept across worlds, the random system's redraw and
create_case's test. Each changes the rows it should and, at its default, no row and no hash."""

from __future__ import annotations

import numpy as np
import pytest

from sins_cli.config import compose_config, settings_of
from sins_cli.kernels import learning as L
from sins_cli.model.simulate import run_columns
from sins_cli.run.tasks import plan_tasks

SEGMENTS = [{"clutter": 0.15, "worlds": 6}]
METRICS = ("solved", "steps", "distance", "virtual_collisions", "created", "n_cases", "retrievals", "reinforced",
           "explored")


def _run(system: str, *overrides: str, trace=()):
    settings = settings_of(compose_config([f"system={system}", "max_steps=300", *overrides]))
    columns, library, traces = run_columns(settings, "readings", "c15", SEGMENTS, 0, system, trace_worlds=trace)
    return columns, library, traces


def _same(a: dict, b: dict, rows=slice(None)) -> bool:
    return all(np.array_equal(np.asarray(a[k])[rows], np.asarray(b[k])[rows]) for k in METRICS)


@pytest.mark.parametrize("system,default", [("sins", "sins.library_across_worlds=true"),
                                            ("sins", "sins.history_across_worlds=false"),
                                            ("sins", "sins.create_against=previous"),
                                            ("random", "random.redraw_every=1")])
def test_a_reading_at_its_default_is_the_run_bit_for_bit(system, default):
    assert _same(_run(system)[0], _run(system, default)[0])


def test_the_learner_that_forgets_holds_only_what_each_world_created():
    base, _, _ = _run("sins")
    forget, lib, _ = _run("sins", "sins.library_across_worlds=false")
    # the same first world (an empty library either way), then another sequence
    assert _same(base, forget, slice(0, 1))
    assert not _same(base, forget)
    # each world starts empty: its library holds exactly the cases it created (20 cases never fill in one world)
    assert (forget["n_cases"] == forget["created"]).all()
    assert (base["n_cases"] == np.cumsum(base["created"])).all() and base["n_cases"][-1] > base["created"][-1]
    # adaptation within a world is kept: it retrieves, reinforces and explores in every world
    assert (forget["retrievals"] > 0).all() and (forget["reinforced"] + forget["explored"] > 0).all()
    assert lib.n_cases == forget["created"][-1]


def test_the_forgetting_system_is_defined_and_hashed_alone():
    """systems.sins_forget runs wherever it is listed, at one point (20 cases of 15), and listing it changes no
    other task's hash."""
    ov = ["experiment=set2", "worlds=4", "replications=1", "experiment.systems=[static15,static50,staticH,random,sins,sins_frozen]"]
    base = {t.task_id: t.config_hash for t in plan_tasks(compose_config(ov), ov)}
    ov2 = ov[:3] + ["experiment.systems=[static15,static50,staticH,random,sins,sins_frozen,sins_forget]"]
    mine = {t.task_id: t.config_hash for t in plan_tasks(compose_config(ov2), ov2)}
    assert {k: v for k, v in mine.items() if k in base} == base
    assert sorted(k for k in mine if k not in base) == ["c15__sins_forget-mc20-ms15-ci4__r000",
                                                        "c50__sins_forget-mc20-ms15-ci4__r000"]
    forget, _, _ = _run("sins_forget")
    assert (forget["n_cases"] == forget["created"]).all()


def test_the_history_kept_across_worlds_changes_the_later_worlds_only():
    base, _, _ = _run("sins")
    kept, lib, _ = _run("sins", "sins.history_across_worlds=true")
    assert _same(base, kept, slice(0, 1))  # the first world starts with an empty history either way
    assert not _same(base, kept)
    # the library's meta carries the history's (head, length): full after six worlds of a 15-association buffer
    assert lib.meta.shape[0] == 3 and lib.meta[2] == lib.max_size
    # with the library forgotten too, the history still goes on (the meta carries it), but a library that
    # starts each world empty holds only cases created in this world, never longer than this world's own
    # history, so the earlier worlds' associations are never matched: the same rows as forgetting alone
    both, lib_both, _ = _run("sins", "sins.history_across_worlds=true", "sins.library_across_worlds=false")
    alone, lib_alone, _ = _run("sins", "sins.library_across_worlds=false")
    assert lib_both.meta.shape[0] == 3 and lib_both.meta[2] == lib_both.max_size and lib_alone.meta.shape[0] == 1
    assert _same(both, alone)


def _parameter_changes(trace: np.ndarray) -> np.ndarray:
    """The steps whose parameters differ from the previous step's (the trace's columns 2-5)."""
    params = trace[:, 2:6]
    return np.nonzero((params[1:] != params[:-1]).any(axis=1))[0] + 1


@pytest.mark.parametrize("every", [0, 1, 3])
def test_the_random_system_draws_every_k_intervals(every):
    cols, _, traces = _run("random", f"random.redraw_every={every}", trace=[0])
    trace = traces[0]
    changes = _parameter_changes(trace)
    interval = 4  # sins.control_interval, the random system's interval
    if every == 0:
        assert changes.size == 0  # one draw, at the world's start
    else:
        # a step's parameters are the last interval's draw: they change after every k-th interval's last step
        # (the first trace row is the start, before any step)
        expected = np.arange(every * interval, trace.shape[0] - 1, every * interval) + 1
        assert np.array_equal(changes, expected[expected < trace.shape[0]])
    assert changes.size > 0 or every == 0


def test_create_case_s_test_against_the_updated_statistics():
    # one past use at SM 0.3 (variance 0): a match at 0.31 is poor against the previous statistics ...
    stats = np.zeros((1, 4))
    used = np.zeros((1, 2), dtype=np.int64)
    assert L.record_match(stats, used, 0, 0.3, 1) is False  # a first use is never poor
    s2, u2 = stats.copy(), used.copy()
    assert L.record_match(stats, used, 0, 0.31, 1)
    # ... but not once it is in them: mean 0.305, std 0.0071, and 0.31 < 0.3121
    assert not L.record_match(s2, u2, 0, 0.31, 1, True)
    # both update the statistics alike
    assert np.array_equal(stats, s2) and np.array_equal(used, u2)
    # far enough out, it is poor either way; with too few past uses it is kept either way
    s3, u3 = s2.copy(), u2.copy()
    assert L.record_match(s3, u3, 0, 0.5, 1, True)
    assert not L.record_match(s2.copy(), u2.copy(), 0, 0.5, 5, True)


def test_create_case_s_updated_test_creates_fewer_cases():
    base, _, _ = _run("sins")
    updated, _, _ = _run("sins", "sins.create_against=updated")
    assert not _same(base, updated)
    assert updated["n_cases"][-1] < base["n_cases"][-1]


@pytest.mark.parametrize("reading", ["robot.sensor_range=4.0", "robot.density_norm=6.0", "sins.create_against=updated"])
def test_a_reading_of_sins_changes_sins_rows(reading):
    assert not _same(_run("sins")[0], _run("sins", reading)[0])


@pytest.mark.parametrize("system", ["static15", "random"])
def test_the_perception_is_not_read_by_what_does_not_perceive(system):
    """static and random rows are the same under another sensor range or density norm, and their tasks hash the
    same, so a reading of the perception reruns none of them (D139)."""
    moved = ("robot.sensor_range=2.0", "robot.density_norm=9.0")
    assert _same(_run(system)[0], _run(system, *moved)[0])
    ov = ["experiment=set1", "worlds=4", "replications=1"]
    base = {t.task_id: t.config_hash for t in plan_tasks(compose_config(ov), ov) if system in t.task_id}
    mine = {t.task_id: t.config_hash for t in plan_tasks(compose_config(ov + list(moved)), ov + list(moved))
            if system in t.task_id}
    assert base and mine == base


def test_create_case_copying_the_history_makes_cases_of_many_associations():
    """D141: the new case is the environment history, oldest first, so its length is the history's (capped at
    max-size) and the current situation its last position; at its default the run is unchanged (above)."""
    base, lib0, _ = _run("sins")
    copied, lib, _ = _run("sins", "sins.create_copies=history")
    assert _same(base, _run("sins", "sins.create_copies=one")[0])
    assert not _same(base, copied)
    n = lib.n_cases
    lengths = np.asarray(lib.lengths[:n])
    # a case created after the first interval of a world copies more than one association
    assert n > 0 and lengths.max() > 1 and lengths.max() <= lib.max_size
    assert np.asarray(lib0.lengths[:lib0.n_cases]).min() >= 1


def test_create_case_copying_the_history_refuses_an_indexed_memory():
    from sins_cli.config import ConfigError

    with pytest.raises(ConfigError, match="create_copies: history needs sins.memory=flat"):
        compose_config(["experiment=single", "system=sins", "sins.create_copies=history", "sins.memory=indexed"])
