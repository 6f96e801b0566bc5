"""No hidden state: the worker count is computed in one place (sins_cli/run/workers.py), the model layer's
phase timer is an argument its caller passes (no module attribute set at run time), and the value a
settings dict's missing sins.* or random.* key is read as is written once (names.ABSENT_READINGS), at
conf/config.yaml's value."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from sins_cli.run import workers as W

ROOT = Path(__file__).resolve().parents[1]


def test_the_worker_count_is_the_executors_or_one_per_core(monkeypatch):
    monkeypatch.setattr(os, "cpu_count", lambda: 7)
    assert W.workers_of({"name": "serial", "workers": 3}) == 1
    assert W.workers_of({"name": "local", "workers": 3}) == 3
    assert W.workers_of({"name": "dask", "workers": 0}) == 7
    assert W.workers_of({"name": "local"}) == 7
    assert W.pool_size(None) == 7 and W.pool_size(2) == 2
    monkeypatch.setattr(os, "cpu_count", lambda: None)  # a machine that cannot tell
    assert W.workers_of({"name": "local", "workers": 0}) == 1 and W.cores() == 1


def test_only_the_workers_module_asks_for_the_cores():
    pattern = re.compile(r"cpu_count\(|sched_getaffinity|__import__\(")
    sources = [*(ROOT / "sins_cli").rglob("*.py"), *(ROOT / "pipelines").glob("*.py")]
    found = [str(p.relative_to(ROOT)) for p in sources if p.name != "workers.py" and pattern.search(p.read_text())]
    assert not found, found


class _Recorder:
    def __init__(self):
        self.names: list[str] = []

    def phase(self, name):
        self.names.append(name)
        return contextlib.nullcontext()

    def part(self, name, seconds):
        self.names.append(f"part:{name}")


def _settings(system: str = "staticH"):
    from sins_cli.config import compose_config, settings_of

    return settings_of(compose_config([f"system={system}", "max_steps=200"]))


def test_the_model_times_through_the_timer_it_is_given_and_keeps_none():
    from sins_cli.model import simulate

    assert not hasattr(simulate, "timer")
    settings = _settings()
    segments = [{"clutter": 0.15, "worlds": 2}]
    recorder = _Recorder()
    timed, _, _ = simulate.run_columns(settings, "hidden", "c15", segments, 0, "staticH", timer=recorder)
    assert recorder.names == ["worlds", "kernel_batch", "part:kernel", "shortest"]
    untimed, _, _ = simulate.run_columns(settings, "hidden", "c15", segments, 0, "staticH")
    for k in ("solved", "steps", "distance", "virtual_collisions", "world_seed"):
        assert np.array_equal(timed[k], untimed[k]), k


def _yaml() -> dict:
    return yaml.safe_load((ROOT / "conf" / "config.yaml").read_text())


@pytest.mark.parametrize("section", ["sins", "random"])
def test_a_left_out_key_is_read_at_the_yamls_value_and_is_a_schema_field(section):
    from sins_cli.config.schema import RandomSettings, SinsSettings
    from sins_cli.model.names import ABSENT_READINGS

    schema = {"sins": SinsSettings, "random": RandomSettings}[section]
    fields = {f.name for f in dataclasses.fields(schema)}
    conf = _yaml()[section]
    for key, value in ABSENT_READINGS[section].items():
        assert key in fields, f"{section}.{key} is not in the schema"
        want = conf[key]
        assert (list(value) if isinstance(value, tuple) else value) == want, f"{section}.{key}"


def test_a_settings_dict_without_those_keys_builds_the_same_kernel_record():
    from sins_cli.model.names import ABSENT_READINGS
    from sins_cli.model.simulate import build_kernel

    for system in ("sins", "random"):
        settings = _settings(system)
        bare = {**settings, **{s: {k: v for k, v in settings[s].items() if k not in keys}
                               for s, keys in ABSENT_READINGS.items()}}
        assert not set(bare["sins"]) & set(ABSENT_READINGS["sins"])
        assert build_kernel(bare).tobytes() == build_kernel(settings).tobytes(), system
        # and a key given is read, not the fallback
        other = {**settings, "random": {"redraw_every": 0}, "sins": {**settings["sins"], "create_min_uses": 3}}
        assert build_kernel(other).tobytes() != build_kernel(settings).tobytes(), system
