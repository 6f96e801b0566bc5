"""Hostile user code (the successor of test_hostile_inputs.py for code rather than files): installed
packages that exit at import, register a numpy setting, a name with a space or a dot, a built-in
system's name, a negative state size or an initial state that raises or is words, or print; policies
whose module fails on import, that call sys.exit mid-run, that print, or that kill their own worker.

User code is a guest: a broken package is left out with one warning naming it and every other system
runs; a run of it is one line naming the system; bad input is exit 2 with nothing written, a crash of
user code once the run began is exit 1 with the finished tasks kept; stdout of ``--format json`` is
the estimators only. Each package is a folder on PYTHONPATH with a ``*.dist-info`` (nothing installed),
run in a subprocess: the packages load once a process."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from helpers import SINS, quick

SMALL = quick("static15", worlds=3, executor=None)

PACKAGES = {  # package -> (its entry points, its __init__.py)
    "byeplug": ("bye = byeplug:SYSTEM", "import sys\nsys.exit(0)\n"),
    "npplug": ("nprule = npplug:SYSTEM", "import numpy as np\nfrom sins_cli.model.plugins import Controller\n"
               "SYSTEM = Controller(step=lambda i, p, o, s: p, settings={'rate': np.float64(0.05)})\n"),
    "spaceplug": ("my rule = spaceplug:SYSTEM", "from sins_cli.model.plugins import Controller\n"
                  "SYSTEM = Controller(step=lambda i, p, o, s: p)\n"),
    "dotplug": ("my.rule = dotplug:SYSTEM", "from sins_cli.model.plugins import Controller\n"
                "SYSTEM = Controller(step=lambda i, p, o, s: p)\n"),
    "clashplug": ("static50 = clashplug:SYSTEM", "from sins_cli.model.plugins import Controller\n"
                  "SYSTEM = Controller(step=lambda i, p, o, s: p, summary='my own rule, registered as static50')\n"),
    "initplug": ("raising = initplug:RAISING\nwordy = initplug:WORDY\nnegative = initplug:NEGATIVE",
                 "from sins_cli.model.plugins import Controller\n"
                 "def step(inputs, params, outcome, state):\n    return params\n"
                 "RAISING = Controller(step=step, state_size=2, initial_state=lambda s: s['missing_key'])\n"
                 "WORDY = Controller(step=step, state_size=2, initial_state=lambda s: ['fast', 'slow'])\n"
                 "NEGATIVE = Controller(step=step, state_size=-1)\n"),
    "chatty": ("chatty = chatty:SYSTEM", "print('chatty 0.1 loaded')\nfrom sins_cli.model.plugins import Controller\n"
               "SYSTEM = Controller(step=lambda inputs, params, outcome, state: params)\n"),
}

POLICIES = {
    "boom.py": "raise RuntimeError('no licence server')\n",
    "typo.py": "def act(obs) return 1\n",
    "nameerr.py": "import numpy as np\nC = undefined_name\ndef act(obs): return np.ones(4)\n",
    "talkpol.py": "import numpy as np\ndef act(obs):\n    print('obs', obs[:2])\n    return np.array([1.0, 1.0, 0.5, 5.0])\n",
    # past the planning probe and the first world: mid-run
    "exitpol.py": "import sys\nimport numpy as np\nN = [0]\ndef act(obs):\n    N[0] += 1\n    if N[0] > 30:\n"
                  "        sys.exit(0)\n    return np.array([1.0, 1.0, 0.5, 5.0])\n",
    "diepol.py": "import multiprocessing, os, signal\nimport numpy as np\ndef act(obs):\n"
                 "    if multiprocessing.parent_process() is not None:  # a pool worker, not the planning process\n"
                 "        os.kill(os.getpid(), signal.SIGKILL)\n    return np.array([1.0, 1.0, 0.5, 5.0])\n",
    "daskdie.py": "import os, signal\nimport numpy as np\ndef act(obs):\n    try:\n"
                  "        from distributed import get_worker\n        get_worker()  # a dask worker\n"
                  "    except (ImportError, ValueError):\n        return np.array([1.0, 1.0, 0.5, 5.0])\n"
                  "    os.kill(os.getpid(), signal.SIGKILL)\n",
}


@pytest.fixture(scope="module")
def lib(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("lib")
    for name, (eps, init) in PACKAGES.items():
        (root / name).mkdir()
        (root / name / "__init__.py").write_text(init)
        meta = root / f"{name}-0.1.dist-info"
        meta.mkdir()
        (meta / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
        (meta / "entry_points.txt").write_text(f"[sins.systems]\n{eps}\n")
    for name, text in POLICIES.items():
        (root / name).write_text(text)
    return root


def sins(lib: Path, tmp_path: Path, *args) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(lib), COLUMNS="200")
    tmp_path.mkdir(parents=True, exist_ok=True)
    return subprocess.run([str(SINS), *args, f"results_dir={tmp_path / 'res'}", f"reports_dir={tmp_path / 'rep'}"],
                          capture_output=True, text=True, env=env, timeout=600, cwd=tmp_path)


def warnings_and_error(res) -> tuple[list[str], str]:
    """The warning lines (one per package left out) and the last line, the error; no traceback."""
    assert "Traceback" not in res.stderr, res.stderr
    lines = [ln for ln in res.stderr.strip().splitlines() if not ln.startswith("done in")]
    return [ln for ln in lines if ln.startswith("warning: ")], lines[-1]


LEFT_OUT = {  # a package left out -> what its warning says
    "bye": "its package cannot be loaded (called sys.exit(0))",
    "nprule": "its setting rate is a numpy.float64, not a plain value",
    "my rule": "its name must be letters, digits",
    "my.rule": "its name must be letters, digits",
    "static50": "static50 is the name of a built-in system or kind",
    "negative": "its state_size must be a whole number of 0 or more, got -1",
}


def test_broken_packages_are_left_out_with_a_warning_and_built_in_systems_run(lib, tmp_path):
    res = sins(lib, tmp_path, "run", *SMALL, "--format", "json")
    assert res.returncode == 0, res.stderr
    rows = json.loads(res.stdout)  # nothing but the estimators: the package's print went to stderr
    assert [r["system"] for r in rows] == ["static15"]
    assert "chatty 0.1 loaded" in res.stderr and "chatty" not in res.stdout
    warned = [ln for ln in res.stderr.splitlines() if ln.startswith("warning: system ")]
    for name, why in LEFT_OUT.items():
        line = [ln for ln in warned if ln.startswith(f"warning: system {name} (package ")]
        assert len(line) == 1 and why in line[0], (name, warned)
    assert len(warned) == len(LEFT_OUT)
    assert list((tmp_path / "res" / "metrics").rglob("*.parquet"))
    listed = sins(lib, tmp_path / "systems", "systems")
    assert listed.returncode == 0, listed.stderr
    names = {ln.split("\u2502")[1].strip() for ln in listed.stdout.splitlines() if ln.startswith("\u2502")}
    assert {"chatty", "raising", "wordy", "static15", "static50"} <= names
    assert not {"bye", "nprule", "negative"} & names
    assert "my own rule" not in listed.stdout  # the built-in static50 is listed, not the package's
    assert sum(ln.startswith("warning: system ") for ln in listed.stderr.splitlines()) == len(LEFT_OUT)


@pytest.mark.parametrize("system,expected", [
    ("raising", "error: system raising: its initial_state(settings) raised KeyError: 'missing_key'"),
    ("wordy", "error: system wordy: its initial_state returned list ['fast', 'slow'], not 2 numbers"),
    ("negative", "error: system negative (package initplug): left out, its state_size must be"),
    ("my.rule", "error: system my.rule (package dotplug): left out, its name must be"),
    ("bye", "error: system bye (package byeplug): left out, its package cannot be loaded (called sys.exit(0))"),
])
def test_a_run_of_a_broken_controller_is_one_line_naming_it(lib, tmp_path, system, expected):
    res = sins(lib, tmp_path, "run", *quick(system, worlds=3, executor=None))
    _warnings, error = warnings_and_error(res)
    assert res.returncode == 2 and error.startswith(expected), res.stderr
    assert not (tmp_path / "res").exists()


@pytest.mark.parametrize("module,expected", [
    ("boom", "raised RuntimeError: no licence server"),
    ("typo", "raised SyntaxError"),
    ("nameerr", "raised NameError: name 'undefined_name' is not defined"),
])
def test_a_policy_module_that_fails_on_import_is_one_line(lib, tmp_path, module, expected):
    res = sins(lib, tmp_path, "run", *quick("policy", worlds=3), f"policy.target={module}:act")
    _warnings, error = warnings_and_error(res)
    assert res.returncode == 2 and error.startswith("error: policy.target: ") and expected in error, res.stderr
    assert not (tmp_path / "res").exists()


def test_a_policy_calling_sys_exit_mid_run_is_exit_1_naming_it(lib, tmp_path):
    res = sins(lib, tmp_path, "run", *quick("policy", worlds=20, replications=2, executor=None),
               "policy.target=exitpol:act", "--format", "csv")
    _warnings, error = warnings_and_error(res)
    assert res.returncode == 1, res.stderr
    assert error.startswith("error: system policy, ") and "called sys.exit(0)" in error, res.stderr
    assert res.stdout == ""


def test_a_printing_policy_leaves_json_on_stdout(lib, tmp_path):
    res = sins(lib, tmp_path, "run", *quick("policy", worlds=3), "policy.target=talkpol:act", "--format", "json")
    assert res.returncode == 0, res.stderr
    assert [r["system"] for r in json.loads(res.stdout)] == ["policy"]
    assert "obs [" in res.stderr


@pytest.mark.slow
def test_a_worker_that_dies_is_one_line_exit_1(lib, tmp_path):
    """A local worker killed on its own (here the policy SIGKILLs it): one line naming the system, the
    signal and the tasks in flight; exit 1, no traceback."""
    res = sins(lib, tmp_path, "run", *quick("policy", worlds=5, replications=2, executor="local"),
               "executor.workers=2", "policy.target=diepol:act")
    _warnings, error = warnings_and_error(res)
    assert res.returncode == 1, res.stderr
    assert error.startswith("error: system policy: a worker process was killed by SIGKILL while running it "
                            "(tasks in flight: main__policy__r00"), error
    assert "finished tasks are kept" in error


@pytest.mark.slow
def test_a_task_whose_dask_workers_die_is_one_line_exit_1(lib, tmp_path):
    res = sins(lib, tmp_path, "run", *quick("policy", worlds=3, executor="dask"), "executor.workers=1",
               "policy.target=daskdie:act")
    assert res.returncode == 1 and "Traceback" not in res.stderr, res.stderr
    assert res.stderr.strip().splitlines()[-1] == ("error: system policy: the dask workers running task "
                                                   "main__policy__r000 died (each time it ran); the finished "
                                                   "tasks are kept"), res.stderr


def _die(_item):
    """A pipeline's job that kills its own worker."""
    import signal

    os.kill(os.getpid(), signal.SIGKILL)


def test_a_pipeline_job_whose_worker_dies_is_one_line():
    from sins_cli.run.executors import WorkerDied, worker_map

    with pytest.raises(WorkerDied, match=r"^_die: a worker process was killed by SIGKILL while running it$") as got:
        with worker_map(2) as pmap:
            pmap(_die, [1, 2])
    assert got.value.exit_code == 1
