"""Every kernel compiles once: one specialization per kernel after ``warm_up`` in a fresh cache.

A literal argument (``f(x, 0)``, or a loop variable that starts as a literal) or a second array
layout makes numba compile a kernel, and every kernel it calls, again; a run that calls a kernel
with other types than ``warm_up`` compiles it a second time in every worker. The compile locks
(``tasks._compile_lock``) let processes that start together on an empty cache compile different
kernel groups at once.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from sins_cli.run import tasks

# kernels that legitimately serve two element types (float and int arrays)
TWO_DTYPES = {"arrays.grown_rows", "visibility.grown"}

_SIGNATURES = textwrap.dedent("""
    import importlib, json, pkgutil, sys
    from numba.core.registry import CPUDispatcher
    import sins_cli.kernels as K
    from sins_cli.run.tasks import warm_up

    def signatures():
        out = {}
        for m in pkgutil.iter_modules(K.__path__):
            mod = importlib.import_module("sins_cli.kernels." + m.name)
            for name, obj in vars(mod).items():
                if isinstance(obj, CPUDispatcher) and obj.__module__ == mod.__name__:
                    out[m.name + "." + name] = [str(s) for s in obj.signatures]
        return out

    warm_up()
    warmed = signatures()
    from sins_cli.config import compose_config, settings_of
    from sins_cli.model.simulate import run_columns
    for system in ("sins", "bandit", "lm"):
        settings = settings_of(compose_config(["experiment=single", f"system={system}", "world.shortest_path=true"]))
        run_columns(settings, "compile", "c30", [{"clutter": 0.3, "worlds": 2}], 0, system, trace_worlds=[1])
    print(json.dumps({"warmed": warmed, "run": signatures()}))
""")


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    """The signatures of every kernel after warm_up, then after runs of every kind, in a fresh
    process with an empty kernel cache (so every signature is a compilation)."""
    cache = tmp_path_factory.mktemp("numba_cache")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    env.pop("NUMBA_DISABLE_JIT", None)
    res = subprocess.run([sys.executable, "-c", _SIGNATURES], capture_output=True, text=True, env=env, timeout=1800)
    assert res.returncode == 0, res.stderr[-2000:]
    return json.loads(res.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_every_kernel_compiles_once_in_warm_up(compiled):
    warmed = compiled["warmed"]
    twice = {k: v for k, v in warmed.items() if len(v) > (2 if k in TWO_DTYPES else 1)}
    assert not twice, twice
    literal = {k: v for k, v in warmed.items() if any("Literal" in s for s in v)}
    assert not literal, literal
    assert warmed["batch.navigate_worlds"] and warmed["batch.shortest_worlds"] and warmed["worldgen.generate_worlds"]


@pytest.mark.slow
def test_a_run_compiles_nothing_after_warm_up(compiled):
    more = {k: sorted(set(v) - set(compiled["warmed"].get(k, []))) for k, v in compiled["run"].items()}
    assert not {k: v for k, v in more.items() if v}


def test_task_groups_follow_the_shortest_path_setting():
    assert tasks.task_groups({"world": {"shortest_path": True}}) == ("navigate", "shortest", "worlds")
    assert tasks.task_groups({"world": {"shortest_path": False}}) == ("navigate", "worlds")


_HOLD = textwrap.dedent("""
    import sys, time
    from sins_cli.run import tasks
    with tasks._compile_lock(sys.argv[1], wait=False) as held:
        print("held" if held else "busy", flush=True)
        time.sleep(float(sys.argv[2]))
""")


def test_a_compile_lock_is_held_by_one_process_at_a_time(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))  # locks are per kernel cache
    holder = subprocess.Popen([sys.executable, "-c", _HOLD, "navigate", "30"], stdout=subprocess.PIPE, text=True,
                              env=env)
    try:
        assert holder.stdout.readline().strip() == "held"
        other = subprocess.run([sys.executable, "-c", _HOLD, "navigate", "0"], capture_output=True, text=True,
                               env=env, timeout=120)
        assert other.stdout.strip() == "busy", other.stderr[-2000:]
        free = subprocess.run([sys.executable, "-c", _HOLD, "shortest", "0"], capture_output=True, text=True,
                              env=env, timeout=120)
        assert free.stdout.strip() == "held", free.stderr[-2000:]
    finally:
        holder.kill()
        holder.wait()
    again = subprocess.run([sys.executable, "-c", _HOLD, "navigate", "0"], capture_output=True, text=True, env=env,
                           timeout=120)
    assert again.stdout.strip() == "held"  # a dead holder's lock is free


def test_the_kernel_cache_has_a_directory_per_state_of_the_sources(tmp_path):
    """numba checks only the loaded function's own file: a change to any source file must select another cache."""
    import os

    from sins_cli import _source_key

    (tmp_path / "kernels").mkdir()
    (tmp_path / "kernels" / "a.py").write_text("x = 1\n")
    (tmp_path / "b.py").write_text("y = 1\n")
    (tmp_path / "kernels" / "__pycache__").mkdir()
    key = _source_key(tmp_path)
    assert _source_key(tmp_path) == key
    (tmp_path / "kernels" / "__pycache__" / "a.cpython-311.pyc").write_bytes(b"\0")  # not a source
    (tmp_path / "notes.txt").write_text("not a source either")
    assert _source_key(tmp_path) == key
    st = os.stat(tmp_path / "kernels" / "a.py")
    os.utime(tmp_path / "kernels" / "a.py", ns=(st.st_atime_ns, st.st_mtime_ns + 1000))  # a kernel edited
    edited = _source_key(tmp_path)
    assert edited != key
    (tmp_path / "kernels" / "c.py").write_text("z = 1\n")  # a kernel added
    assert _source_key(tmp_path) not in (key, edited)
