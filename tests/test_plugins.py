"""Systems from the user's own package: the example in ``examples/`` is installed (pip, into a folder of
this test session put on PYTHONPATH, so that no other test sees it) and runs through ``sins run`` like any
system, with no edit of sins_cli, conf or pipelines; a broken function is one line, exit 2, nothing
written; a policy runs as ``system=policy policy.target=module:function``."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from helpers import SINS

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "sins-example-rule"
SMALL = ["worlds=3", "replications=1", "max_steps=300", "quiet=true"]


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """The example package installed with pip, as a user installs their own package."""
    target = tmp_path_factory.mktemp("site")
    source = tmp_path_factory.mktemp("example") / EXAMPLE.name  # a copy: the build leaves nothing in the tree
    shutil.copytree(EXAMPLE, source, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    # no build isolation: the test environment's setuptools builds it, offline and in seconds
    res = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                          "--target", str(target), str(source)], capture_output=True, text=True, timeout=600)
    if res.returncode != 0:
        pytest.skip(f"pip could not build the example package here: {res.stderr.strip()[-300:]}")
    return target


def _sins(site, args, tmp_path, extra_path=()):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), *map(str, extra_path)]))
    return subprocess.run([str(SINS), *args, f"results_dir={tmp_path / 'results'}",
                           f"reports_dir={tmp_path / 'reports'}"], capture_output=True, text=True, env=env,
                          timeout=900)


def _rows(tmp_path, experiment="single"):
    from sins_cli.run import store

    return store.read_metrics(tmp_path / "results", experiment)


def test_the_example_runs_as_a_system_serial_and_local(site, tmp_path):
    serial = _sins(site, ["run", "experiment=single", "system=cautious", "executor=serial", *SMALL], tmp_path / "s")
    assert serial.returncode == 0, serial.stderr
    local = _sins(site, ["run", "experiment=single", "system=cautious", "executor=local", *SMALL], tmp_path / "l")
    assert local.returncode == 0, local.stderr
    a, b = _rows(tmp_path / "s"), _rows(tmp_path / "l")
    assert list(a["system"].unique()) == ["cautious"] and len(a) == 3
    assert (a["clamped"] >= 0).all() and (a["steps"] > 0).all()
    pd.testing.assert_frame_equal(a.drop(columns="time_ms"), b.drop(columns="time_ms"))


def test_the_example_s_setting_is_a_config_key_and_in_its_hash(site, tmp_path):
    res = _sins(site, ["run", "-m", "experiment=single", "system=cautious", "plugins.cautious.rate=0.05,0.2",
                       "executor=serial", *SMALL], tmp_path)
    assert res.returncode == 0, res.stderr
    hashes = set()
    for d in (tmp_path / "results").rglob("_manifest.json"):
        hashes |= {e["config_hash"] for e in json.loads(d.read_text())["tasks"].values()}
    assert len(hashes) == 2
    for setting, expected in [("plugins.cautious.rate=x", "plugins.cautious.rate: must be a float"),
                              ("+plugins.cautious.rat=1", "plugins.cautious.rat: unknown setting of cautious"),
                              ("+plugins.nothing={}", "plugins.nothing: no installed package")]:
        bad = _sins(site, ["run", "experiment=single", "system=cautious", setting, *SMALL], tmp_path / "bad")
        lines = bad.stderr.strip().splitlines()
        assert bad.returncode == 2 and len(lines) == 1 and expected in lines[0], bad.stderr
    assert not (tmp_path / "bad").exists()


def test_an_installed_system_changes_no_stored_hash(site, tmp_path):
    code = ("from sins_cli.config import compose_config; from sins_cli.run.tasks import plan_tasks; "
            "ov=['experiment=set1']; t=[t for t in plan_tasks(compose_config(ov), ov) "
            "if t.task_id=='c15__static15__r000'][0]; print(t.config_hash)")
    env = dict(os.environ, PYTHONPATH=str(site))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert out.stdout.strip() == "123aa99b56fd12e2", out.stderr


def test_a_peers_experiment_includes_the_installed_system(site):
    code = ("from sins_cli.config import compose_config; "
            "print(list(compose_config(['experiment=peers_set1']).experiment.systems))")
    env = dict(os.environ, PYTHONPATH=str(site))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert "cautious" in out.stdout, out.stderr


BROKEN = '''
import numpy as np
from numba import njit

def fine(obs):
    return obs[4:]

def raises(obs):
    raise RuntimeError("the rule broke")

def nan(obs):
    return np.full(4, np.nan)

def outside(obs):
    return np.array([99.0, 99.0, 99.0, 99.0])

def short(obs):
    return obs[:3]

@njit
def two_args(a, b):
    return a
'''


CASES = [
    ("broken_policies:raises", "raised RuntimeError: the rule broke"),
    ("broken_policies:nan", "non-finite"),
    ("broken_policies:outside", "outside params"),
    ("broken_policies:short", "not 4 parameters"),
    ("broken_policies:two_args", "cannot be called"),
    ("broken_policies:missing", "cannot import"),
]


@pytest.mark.parametrize("target,expected", [CASES[0], CASES[4]])
def test_a_broken_policy_is_one_line_and_writes_nothing(site, tmp_path, target, expected):
    mods = tmp_path / "mods"
    mods.mkdir()
    (mods / "broken_policies.py").write_text(BROKEN)
    res = _sins(site, ["run", "experiment=single", "system=policy", f"policy.target={target}", *SMALL],
                tmp_path, extra_path=[mods])
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1 and expected in lines[0] and "policy" in lines[0], res.stderr
    assert not (tmp_path / "results").exists() and not (tmp_path / "reports").exists()


@pytest.mark.parametrize("target,expected", CASES)
def test_a_broken_function_is_refused_on_the_first_world(tmp_path, monkeypatch, target, expected):
    """What the planning process checks before anything is written (in this process: a policy needs no
    entry point)."""
    from sins_cli.config import compose_config, settings_of
    from sins_cli.model.plugins import PluginError
    from sins_cli.run.adaptive import run_adaptive_columns

    (tmp_path / "broken_policies.py").write_text(BROKEN)
    monkeypatch.syspath_prepend(str(tmp_path))
    settings = settings_of(compose_config(["experiment=single", "system=policy", f"policy.target={target}",
                                           "max_steps=200"]))
    with pytest.raises(PluginError) as got:
        run_adaptive_columns(settings, "single", "main", [{"clutter": 0.15, "worlds": 2}], 0, "policy",
                             first_only=True)
    assert expected in str(got.value) and "\n" not in str(got.value)


def test_a_policy_of_static_parameters_is_the_static_system(tmp_path, monkeypatch):
    """The Python-driven loop is the control loop: a policy that always answers staticH's parameters, started
    from staticH, gives staticH's rows on the same worlds and random stream (the same system label)."""
    from sins_cli.config import compose_config, settings_of
    from sins_cli.model.simulate import run_columns
    from sins_cli.run.adaptive import run_adaptive_columns

    (tmp_path / "broken_policies.py").write_text(BROKEN)
    monkeypatch.syspath_prepend(str(tmp_path))
    segments = [{"clutter": 0.5, "worlds": 4}]
    base = ["experiment=single", "max_steps=400"]
    policy = settings_of(compose_config([*base, "system=policy", "policy.target=broken_policies:fine"]))
    static = settings_of(compose_config([*base, "system=staticH"]))
    got = run_adaptive_columns(policy, "single", "main", segments, 0, "staticH")
    want, _, _ = run_columns(static, "single", "main", segments, 0, "staticH")
    for col in ("steps", "virtual_collisions", "distance", "solved", "world_seed"):
        assert list(got[col]) == list(want[col]), col
    assert (got["clamped"] == 0).all()
    # and the label is the random stream: another label, other noise
    other = run_adaptive_columns(policy, "single", "main", segments, 0, "policy")
    assert list(other["steps"]) != list(want["steps"])


def test_sins_systems_lists_the_installed_system(site, tmp_path):
    res = _sins(site, ["systems"], tmp_path)
    assert res.returncode == 0, res.stderr
    line = next(ln for ln in res.stdout.splitlines() if "cautious" in ln)
    assert "python" in line and "sins.systems" in line
    assert not (tmp_path / "results").exists()


@pytest.mark.slow
def test_the_example_runs_on_dask(site, tmp_path):
    res = _sins(site, ["run", "experiment=single", "system=cautious", "executor=dask", "executor.workers=1",
                       *SMALL], tmp_path)
    assert res.returncode == 0, res.stderr
    assert list(_rows(tmp_path)["system"].unique()) == ["cautious"]


@pytest.mark.slow
def test_the_example_appears_in_the_peers_report(site, tmp_path):
    res = _sins(site, ["run", "experiment=peers", "worlds=3", "replications=2", "max_steps=300", "quiet=true"],
                tmp_path)
    assert res.returncode == 0, res.stderr
    text = (tmp_path / "reports" / "peers" / "report.md").read_text()
    assert "| `cautious` |" in text and "against `cautious`: SINS is better in" in text
