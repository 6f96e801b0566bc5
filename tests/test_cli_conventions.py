"""The CLI's conventions: ``--version``, shell completion, ``sins systems`` listing every name a run accepts,
``sins report`` taking ``experiment=`` as ``sins run`` does, and ``--format json`` for every run with estimators."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from helpers import assert_one_line_error, invoke

ROOT = Path(__file__).resolve().parents[1]
SINS = Path(sys.executable).parent / "sins"


def test_version_prints_the_package_version_and_exits_0():
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    r = invoke("--version")
    assert r.exit_code == 0 and r.stdout.strip() == f"sins {declared}"
    p = subprocess.run([str(SINS), "--version"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and p.stdout.strip() == f"sins {declared}" and p.stderr == ""


def test_shell_completion_is_on_and_completes_commands():
    r = invoke("--help")
    assert "--install-completion" in r.stdout and "--show-completion" in r.stdout
    env = {**os.environ, "_SINS_COMPLETE": "complete_bash", "COMP_WORDS": "sins world re", "COMP_CWORD": "2"}
    p = subprocess.run([str(SINS)], capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == 0 and p.stdout.split() == ["replay"], (p.stdout, p.stderr)
    env.update(COMP_WORDS="sins ca", COMP_CWORD="1")
    p = subprocess.run([str(SINS)], capture_output=True, text=True, env=env, timeout=120)
    assert p.stdout.split() == ["calibrate", "cases"], p.stdout


def _listed(*overrides):
    from sins_cli.inspection.systems import systems_table

    table, _errors = systems_table(list(overrides))
    return dict(zip(table["system"], table["experiments"]))


def test_systems_lists_every_name_some_run_accepts():
    """The oracle: what each experiment's validated composition accepts as ``system=``."""
    from sins_cli.config import compose_config, group_options

    accepted: dict[str, set] = {}
    groups = group_options("experiment")
    for experiment in groups:
        for name in compose_config([f"experiment={experiment}"], shared=True).systems:
            accepted.setdefault(str(name), set()).add(experiment)
    listed = _listed()
    assert set(listed) == set(accepted)
    assert {"sins_twin", "sins_frozen", "sins_plus_twin", "sins", "policy"} <= set(listed)
    for name, where in listed.items():
        expected = "every experiment" if accepted[name] == set(groups) else ", ".join(sorted(accepted[name]))
        assert where == expected, name
    assert listed["sins_frozen"] == "set2"
    assert _listed("experiment=set2")["sins_frozen"] == "set2"  # an experiment chosen changes no row


def test_report_takes_experiment_as_an_override_like_run(tmp_path):
    results, reports = tmp_path / "results", tmp_path / "reports"
    where = [f"results_dir={results}", f"reports_dir={reports}"]
    r = invoke("run", "experiment=single", "worlds=1", "executor=serial", "max_steps=50", *where)
    assert r.exit_code == 0, r.output
    r = invoke("report", "experiment=single", *where)
    assert r.exit_code == 0, r.output
    assert Path(r.stdout.strip()).parent == reports / "single" and (reports / "single").is_dir()
    assert invoke("report", "--experiment", "single", *where).stdout == r.stdout  # the option still works
    assert_one_line_error(invoke("report", "--experiment", "paper", "experiment=single", *where),
                          "--experiment: 'paper' and experiment=single name different experiments")
    assert_one_line_error(invoke("report", "experiment=peers", *where), "no results of peers")
