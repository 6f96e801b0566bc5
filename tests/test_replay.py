"""``sins world replay``: the animation of one run, the trace it draws (the case in use and its
match position), and its one-line errors."""

from __future__ import annotations

import re
import shutil
from types import SimpleNamespace

import numpy as np
import pytest
from helpers import assert_one_line_error, invoke, settings_for
from PIL import Image

# a short run: at most 40 steps, so 10 control intervals of SINS
SHORT = ["--seed", "7", "max_steps=40", "world.clutter=0.3"]


def test_gif_has_the_frames_asked_for(tmp_path):
    out = tmp_path / "run.gif"
    r = invoke("world", "replay", *SHORT[:2], "--out", out, "--frames", "8", *SHORT[2:])
    assert r.exit_code == 0, r.output
    assert "wrote" in r.output and "(8 frames" in r.output
    with Image.open(out) as im:
        assert im.n_frames == 8
        first = np.asarray(im.convert("RGB"))
        im.seek(7)
        last = np.asarray(im.convert("RGB"))
    assert first.shape == last.shape and not np.array_equal(first, last)  # the robot moved


def test_html_player_works_offline(tmp_path):
    out = tmp_path / "run.html"
    r = invoke("world", "replay", *SHORT[:2], "--system", "static50", "--out", out, "--frames", "5", *SHORT[2:])
    assert r.exit_code == 0, r.output
    page = out.read_text()
    assert page.startswith("<!DOCTYPE html>")
    assert page.count("data:image/png;base64") == 5  # every frame embedded
    assert not re.search(r"(src|href)=[\"']?https?:", page) and "<link" not in page  # nothing from outside
    assert "&#x25B6;" in page  # the play button, drawn without its icon font


@pytest.mark.parametrize("name, problem", [("run.png", "must end in .gif, .mp4 or .html"),
                                           ("run.avi", "must end in .gif, .mp4 or .html")])
def test_bad_suffix_is_one_line(tmp_path, name, problem):
    out = tmp_path / name
    assert_one_line_error(invoke("world", "replay", *SHORT[:2], "--out", out), f"--out: '{out}' {problem}")
    assert not out.exists()


def test_directory_is_one_line(tmp_path):
    out = tmp_path / "a.gif"
    out.mkdir()
    assert_one_line_error(invoke("world", "replay", *SHORT[:2], "--out", out), "is a directory")
    assert list(out.iterdir()) == []


def test_mp4_without_ffmpeg_is_one_line(tmp_path, monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda *a, **k: None)
    out = tmp_path / "run.mp4"
    line = assert_one_line_error(invoke("world", "replay", *SHORT[:2], "--out", out), "--out: ")
    assert line == "error: --out: ffmpeg is not installed; use .gif or .html"
    assert list(tmp_path.iterdir()) == []


def test_bad_frames_and_system_are_one_line(tmp_path):
    out = tmp_path / "run.gif"
    assert_one_line_error(invoke("world", "replay", *SHORT[:2], "--out", out, "--frames", "1"), "--frames: ")
    assert_one_line_error(invoke("world", "replay", *SHORT[:2], "--out", out, "--system", "nope"), "--system: ")
    assert not out.exists()


def test_frames_spread_over_the_steps():
    from sins_cli.inspection.animate import frame_steps

    f = frame_steps(1000, 120)
    assert len(f) == 120 and f[0] == 0 and f[-1] == 1000 and np.all(np.diff(f) >= 8)
    assert list(frame_steps(5, 120)) == [0, 1, 2, 3, 4, 5]


def test_sensed_obstacles_are_those_within_reach():
    from sins_cli.inspection.animate import sensed_obstacles

    world = SimpleNamespace(obs_x=np.array([3.0, 10.0, 0.0]), obs_y=np.array([0.0, 0.0, -5.0]),
                            obs_r=np.array([1.0, 1.0, 2.0]))
    # surfaces at 2.0, 9.0 and 3.0 from the origin
    assert sensed_obstacles(world, 0.0, 0.0, 2.5).tolist() == [True, False, False]
    assert sensed_obstacles(world, 0.0, 0.0, 3.0).tolist() == [True, False, True]


def _trace(system, columns, fn=None):
    from sins_cli.kernels import control as S
    from sins_cli.kernels.records import OUTCOME, new_record
    from sins_cli.kernels.rng import seed_state
    from sins_cli.model.library import new_library
    from sins_cli.model.simulate import build_kernel, scene_of, world_of_seed

    settings = settings_for(system, "max_steps=120")
    world = world_of_seed(settings["world"], 11, 0.5)
    lib = new_library(int(settings["sins"]["max_cases"]), int(settings["sins"]["max_size"]))
    trace = np.zeros((121, columns))
    outcome = new_record(OUTCOME)
    (fn or S.run_world)((world.obs_x, world.obs_y, world.obs_r), scene_of(world), build_kernel(settings, True),
                        lib.arrays(), seed_state(np.random.SeedSequence(3)), trace, outcome)
    return trace[: int(outcome[0].steps) + 1], lib


def test_trace_has_the_case_in_use_and_its_position():
    from sins_cli.kernels import control as S
    from sins_cli.model.simulate import TRACE_COLUMNS

    assert TRACE_COLUMNS[6:] == ("case", "position")
    trace, lib = _trace("sins", 8)
    interval = 4  # sins.control_interval
    case, position = trace[:, 6], trace[:, 7]
    # no case before the first retrieval (the end of the first interval), one in use after it
    assert np.all(case[: interval + 1] == -1) and np.all(position[: interval + 1] == -1)
    assert np.all(case[interval + 1:] >= 0) and np.all(case < lib.meta[0])
    assert np.all(position[interval + 1:] >= 0)
    assert np.all(position[interval + 1:] < lib.lengths[case[interval + 1:].astype(int)])
    # the case changes only at the end of a control interval
    changes = np.flatnonzero(np.diff(case)) + 1
    assert np.all((changes - 1) % interval == 0)
    # the first six columns do not depend on the two new ones, and the twin agrees
    six, _ = _trace("sins", 6)
    assert np.array_equal(six, trace[:, :6])
    py, _ = _trace("sins", 8, fn=S.run_world.py_func)
    assert np.array_equal(py, trace)
    # a system without cases has none in use
    static, _ = _trace("static50", 8)
    assert np.all(static[:, 6:] == -1)


@pytest.mark.parametrize("command, out", [("show", "world.png"), ("replay", "run.html")])
def test_a_system_run_from_python_is_one_line_naming_it(tmp_path, command, out):
    """A policy (or an installed controller) runs from Python and records no trace: one line, nothing drawn."""
    path = tmp_path / out
    line = assert_one_line_error(invoke("world", command, "--seed", "5", "--system", "policy", "--out", path),
                                 "--system: policy (kind policy) runs from Python")
    assert "static50" in line  # the systems it could draw instead
    assert not path.exists()


def test_a_runs_recorded_settings_compose_back_to_the_run():
    """The overrides a replay takes from a manifest give back the recorded settings: numbers, words, booleans,
    null and lists (the run's own composition is the oracle); the user's own keys and results_dir stay theirs."""
    from sins_cli.config import compose_config, settings_of
    from sins_cli.inspection.worlds import NOT_TAKEN, _flat, recorded_overrides

    run = ["experiment=single", "worlds=7", "max_steps=321", "sins.rho_velocity=literal", "world.allow_overlap=false",
           "robot.collision_distance=0.25", "sins.max_cases=9", "replications=3", "results_dir=/elsewhere",
           "experiment.sequences.main=[{clutter:0.2,worlds:3},{clutter:0.4,worlds:2}]"]
    recorded = settings_of(compose_config(run))
    base = ["experiment=single", "max_steps=100"]  # the user's own change of max_steps
    now = settings_of(compose_config(base))
    taken = []
    for lists in (False, True):
        taken += recorded_overrides(recorded, settings_of(compose_config(base + taken)), base + taken, lists)
    assert "worlds=7" in taken and "sins.rho_velocity='literal'" in taken and "world.allow_overlap=false" in taken
    assert not any(t.startswith(("max_steps=", "results_dir=")) for t in taken)
    again = _flat(settings_of(compose_config(base + taken)))
    want = _flat(recorded)
    for key, value in want.items():
        if key == "max_steps" or any(key == n or key.startswith(n + ".") for n in NOT_TAKEN):
            continue
        assert again[key] == value, key
    assert again["max_steps"] == 100 and _flat(now)["results_dir"] == again["results_dir"]
