"""The plan cache (sins_cli/run/plan_cache.py, D85): a hit is the fresh plan, task by task; any change of
what planning reads (an override, a conf file, an input file, the code's versions, the installed systems)
misses; an entry that cannot be read is ignored; a rerun with nothing to do plans nothing."""

from __future__ import annotations

import json
import os
import re
import shutil

import pytest
from omegaconf import OmegaConf

from helpers import good_world, invoke
from sins_cli.config.compose import conf_dir, settings_of
from sins_cli.run import plan, plan_cache

SMALL = ["worlds=2", "replications=1"]


def _task(t) -> tuple:
    return (t.task_id, t.config_hash, t.settings, t.segments, t.inputs, t.experiment, t.stream, t.point, t.system,
            t.trace_worlds)


def _same_plan(cached, fresh) -> None:
    assert cached.hit and not fresh.hit
    assert OmegaConf.to_container(cached.cfg, resolve=True) == OmegaConf.to_container(fresh.cfg, resolve=True)
    assert [(s, sov) for s, sov, _ in cached.plans] == [(s, sov) for s, sov, _ in fresh.plans]
    for (_s, _o, got), (_s2, _o2, want) in zip(cached.plans, fresh.plans):
        assert len(got) == len(want) > 0
        assert [_task(t) for t in got] == [_task(t) for t in want]
    assert len(cached.stage_cfgs) == len(fresh.stage_cfgs) == len(fresh.plans)
    for got, want in zip(cached.stage_cfgs, fresh.stage_cfgs):
        assert OmegaConf.to_container(got, resolve=True) == OmegaConf.to_container(want, resolve=True)
        assert settings_of(got) == settings_of(want)


def _stored(overrides) -> tuple:
    """Plan through the cache (a miss: a fresh plan), store it; returns (the fresh plan, the next lookup's hit)."""
    fresh = plan.plan_cached(overrides)
    assert not fresh.hit and plan_cache.save(fresh, overrides)
    again = plan.plan_cached(overrides)
    assert again.hit
    return fresh, again


@pytest.mark.parametrize("extra", [[], ["experiment=set2", "sins.max_cases=30"]], ids=["paper", "set2"])
def test_a_hit_is_the_fresh_plan(tmp_path, extra):
    overrides = SMALL + [f"results_dir={tmp_path / 'results'}", f"reports_dir={tmp_path / 'reports'}"] + extra
    fresh, hit = _stored(overrides)
    _same_plan(hit, fresh)
    assert [s for s, _o, _t in hit.plans] == (["set2"] if extra else list(fresh.cfg.experiment.stages))


def test_a_world_file_rides_along_and_its_change_misses(tmp_path):
    world = tmp_path / "w.json"
    world.write_text(json.dumps(good_world()))
    os.utime(world, ns=(10**18, 10**18))  # not changed a moment ago
    overrides = ["experiment=single", "worlds=2", f"world.file={world}", f"results_dir={tmp_path / 'r'}"]
    fresh, hit = _stored(overrides)
    _same_plan(hit, fresh)
    assert hit.plans[0][2][0].inputs["world"]["width"] == 50.0
    world.write_text(json.dumps(good_world() | {"width": 60.0, "height": 60.0}))
    assert not plan_cache.load(overrides).hit
    world.unlink()
    assert not plan_cache.load(overrides).hit  # a file gone: the fresh plan says what is wrong


def test_every_kind_of_change_misses(tmp_path, monkeypatch):
    overrides = ["experiment=set3"] + SMALL + [f"results_dir={tmp_path / 'results'}"]
    _stored(overrides)
    assert not plan_cache.load(overrides + ["seed=3"]).hit  # an override
    assert not plan_cache.load(overrides, suffix="__x").hit
    copy = tmp_path / "conf"
    shutil.copytree(conf_dir(), copy)
    monkeypatch.setattr("sins_cli.config.compose.conf_dir", lambda: copy)
    assert plan_cache.load(overrides).hit  # the same files elsewhere: the same key
    path = copy / "experiment" / "set3.yaml"
    path.write_text(path.read_text() + "\n# an edit\n")
    assert not plan_cache.load(overrides).hit  # a conf file
    monkeypatch.undo()
    assert plan_cache.load(overrides).hit
    with monkeypatch.context() as m:
        m.setattr(plan_cache, "_versions", lambda: {"python": "another"})
        assert not plan_cache.load(overrides).hit  # the versions planning runs on
    with monkeypatch.context() as m:
        m.setattr(plan_cache, "_plugins", lambda: {"entry_points": [("mine", "pkg:SYSTEM", "pkg", "1.0")]})
        assert not plan_cache.load(overrides).hit  # the installed systems
    with monkeypatch.context() as m:
        m.setattr(plan_cache, "SOURCES", plan_cache.SOURCES + ("run/stages.py",))
        assert not plan_cache.load(overrides).hit  # the source planning runs
    with monkeypatch.context() as m:
        m.chdir(tmp_path)
        assert not plan_cache.load(overrides).hit  # the current directory (relative paths)


def _entry_with(head: dict, body: dict, digest: str | None = None) -> str:
    """An entry's text: its head (with the body's digest, or ``digest``) and its body."""
    import hashlib

    text = json.dumps(body, sort_keys=True) + "\n"
    sha = digest if digest is not None else hashlib.sha256(text.encode()).hexdigest()
    return json.dumps({**head, "sha256": sha}) + "\n" + text


def test_a_corrupt_entry_is_ignored(tmp_path):
    overrides = ["experiment=set3"] + SMALL + [f"results_dir={tmp_path / 'results'}"]
    entry = plan_cache.entry_path(str(tmp_path / "results"), _stored(overrides)[1].key)
    good = entry.read_text()
    head, body = (json.loads(line) for line in good.splitlines())
    damaged = json.loads(json.dumps(body))
    damaged["plan"]["stages"][0]["tasks"][0]["settings"] = 10**6  # valid JSON under its own digest, a broken plan
    for text in ("{not json", "", "[]", '{"format": 1}', _entry_with(head, damaged), "\x00\xff", good.splitlines()[1],
                 json.dumps(head) + "\n", _entry_with(head | {"format": 2}, body)):
        entry.write_text(text)
        assert not plan_cache.load(overrides).hit, text
    entry.chmod(0)
    if not os.access(entry, os.R_OK):  # root reads it anyway
        assert not plan_cache.load(overrides).hit
    entry.chmod(0o644)
    entry.write_text("{not json")
    got = plan.plan_cached(overrides)
    assert not got.hit and got.plans[0][2]  # planned afresh
    assert plan_cache.save(got, overrides) and plan.plan_cached(overrides).hit


@pytest.mark.parametrize("edit", [("replication", "1"), ("replication", "10" * 15), ("worlds", "3")],
                         ids=["one-bit", "huge", "worlds"])
def test_an_entry_edited_into_other_valid_json_is_not_served(tmp_path, edit):
    """Every body is checked against the digest in its head: an entry damaged into other valid JSON (a flipped
    bit, an out-of-range number) plans afresh, and the fresh plan is the one first stored."""
    overrides = ["experiment=single"] + SMALL + [f"results_dir={tmp_path / 'results'}"]
    fresh, _hit = _stored(overrides)
    entry = plan_cache.entry_path(str(tmp_path / "results"), fresh.key)
    good = entry.read_text()
    key, value = edit
    bad = re.sub(rf'"{key}": \d+', f'"{key}": {value}', good, count=1)
    assert bad != good and json.loads(bad.splitlines()[1])  # still valid JSON, the head untouched
    entry.write_text(bad)
    got = plan.plan_cached(overrides)
    assert not got.hit
    assert [_task(t) for t in got.plans[0][2]] == [_task(t) for t in fresh.plans[0][2]]


def test_a_world_file_rewritten_in_place_with_its_times_set_back_misses(tmp_path):
    """Input files are keyed by content: the same size, inode and mtime (cp -p, touch -d, an archive) with
    other bytes is another plan, with the config hash of the new bytes."""
    world = tmp_path / "w.json"
    data = good_world()
    world.write_text(json.dumps(data, indent=1))
    os.utime(world, ns=(10**18, 10**18))
    overrides = ["experiment=single", "worlds=2", f"world.file={world}", f"results_dir={tmp_path / 'r'}"]
    fresh, _hit = _stored(overrides)
    st = os.stat(world)
    swapped = data | {"start": data["goal"], "goal": data["start"]}
    text = json.dumps(swapped, indent=1)
    assert len(text) == st.st_size and text != world.read_text()
    with open(world, "r+") as f:  # in place: the same inode
        f.write(text)
    os.utime(world, ns=(st.st_atime_ns, st.st_mtime_ns))
    now = os.stat(world)
    assert (now.st_size, now.st_mtime_ns, now.st_ino) == (st.st_size, st.st_mtime_ns, st.st_ino)
    got = plan.plan_cached(overrides)
    assert not got.hit
    assert got.plans[0][2][0].inputs["world"]["start"] == list(data["goal"])
    assert got.plans[0][2][0].config_hash != fresh.plans[0][2][0].config_hash


def test_a_world_file_changed_while_planning_is_not_stored(tmp_path):
    """A plan is stored only with the bytes it was planned from: a file rewritten between the plan and its
    storing (whatever its times say) leaves no entry."""
    world = tmp_path / "w.json"
    world.write_text(json.dumps(good_world()))
    overrides = ["experiment=single", "worlds=2", f"world.file={world}", f"results_dir={tmp_path / 'r'}"]
    fresh = plan.plan_cached(overrides)
    world.write_text(json.dumps(good_world() | {"width": 60.0, "height": 60.0}))
    assert not plan_cache.save(fresh, overrides)
    assert not plan_cache.entry_path(str(tmp_path / "r"), fresh.key).exists()
    again = plan.plan_cached(overrides)
    assert not again.hit and plan_cache.save(again, overrides) and plan.plan_cached(overrides).hit


def test_no_entry_for_an_interpolated_results_dir(tmp_path):
    assert plan_cache.results_dir_of(["results_dir=${reports_dir}/r"]) is None
    assert plan_cache.results_dir_of([f"results_dir={tmp_path}"]) == str(tmp_path)
    assert plan_cache.results_dir_of([]) == OmegaConf.load(conf_dir() / "config.yaml").results_dir


def _lines(result) -> list[str]:
    """The run's lines with its times taken out."""
    return [re.sub(r"\d+\.\d s", "T s", ln) for ln in result.output.splitlines() if not ln.startswith("done in")]


def test_a_rerun_with_nothing_to_do_plans_nothing(tmp_path, monkeypatch):
    """The rerun from the cache prints what a rerun planned afresh prints, runs nothing and plans nothing."""
    args = ["run", "experiment=single", "worlds=2", "replications=1", f"results_dir={tmp_path / 'r'}",
            f"reports_dir={tmp_path / 'p'}"]
    assert invoke(*args).exit_code == 0
    shutil.rmtree(tmp_path / "r" / plan_cache.CACHE)
    fresh = invoke(*args)  # nothing to do, planned afresh (and stored)
    assert fresh.exit_code == 0, fresh.output
    hits = plan_cache.STATS["hits"]

    def no_planning(*a, **k):
        raise AssertionError("planned again")

    monkeypatch.setattr(plan, "plan_configs", no_planning)
    monkeypatch.setattr("sins_cli.run.tasks.grid_points", no_planning)
    cached = invoke(*args)
    assert cached.exit_code == 0, cached.output
    assert plan_cache.STATS["hits"] == hits + 1
    assert _lines(cached) == _lines(fresh)
    assert "(0 run, 1 already done), 0 worlds run" in cached.output
    assert any(ln.startswith("plan: 0 tasks to run") for ln in cached.output.splitlines())


def test_the_report_reads_the_runs_own_config_only_when_it_is_the_same():
    from pipelines.run import _report_composition
    from sins_cli.config import compose

    assert _report_composition(["quiet=true"], "paper") == (["quiet=true", "experiment=paper"], True)
    assert _report_composition(["experiment=paper", "seed=1"], "paper__seed-1") == (
        ["seed=1", "experiment=paper"], True)
    assert _report_composition(["experiment=set1_twin"], "paper")[1] is False
    key = ("seed=5", "experiment=set3")
    with plan_cache.composed(list(key), "the config"):
        assert compose._CACHE[key] == "the config"
    assert key not in compose._CACHE  # nothing left behind
