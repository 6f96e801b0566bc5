"""The registry of system kinds (``sins_cli.model.kinds``): one entry per kind, read by every choice made
on a kind; a kind's config hash holds only its own sections, so a new kind changes no stored hash."""

from __future__ import annotations

import copy

import pytest

from sins_cli.config import ConfigError, compose_config
from sins_cli.config.checks import check_system
from sins_cli.model import kinds as K
from sins_cli.run.tasks import plan_tasks, task_hash

# a labelled regression reference: set1's first task, as every earlier version of the code hashed it
SET1_STATIC15_R000 = "123aa99b56fd12e2"


def _set1_first():
    cfg = compose_config(["experiment=set1"])
    return next(t for t in plan_tasks(cfg, ["experiment=set1"]) if t.task_id == "c15__static15__r000")


def test_the_regression_reference_hash_holds():
    assert _set1_first().config_hash == SET1_STATIC15_R000


def test_a_new_kind_and_its_section_change_no_other_hash():
    t = _set1_first()
    settings = copy.deepcopy(t.settings)
    settings["plugins"] = {"myrule": {"gain": 3.0}}
    settings["policy"] = {"target": "mypackage.policies:act", "start": "staticH"}
    settings["systems"]["myrule"] = {"kind": "myrule"}
    K.add(K.Kind("myrule", None, "a test kind", hashed={"plugins": ("myrule",)}, interval=lambda s: 4))
    try:
        assert task_hash(settings, t.segments, t.replication, t.sequence, t.stream, t.trace_worlds) == \
            SET1_STATIC15_R000
        # ... while the new kind's own hash does hold its section: a change of it is a new task
        mine = copy.deepcopy(settings)
        mine["system"] = {"name": "myrule", "kind": "myrule"}
        a = task_hash(mine, t.segments, t.replication, t.sequence, t.stream, t.trace_worlds)
        mine["plugins"]["myrule"]["gain"] = 4.0
        b = task_hash(mine, t.segments, t.replication, t.sequence, t.stream, t.trace_worlds)
        mine["plugins"]["other"] = {"x": 1}
        c = task_hash(mine, t.segments, t.replication, t.sequence, t.stream, t.trace_worlds)
        assert a != b and b == c
    finally:
        K._KINDS.pop("myrule", None)  # noqa: SLF001


def test_each_kind_hashes_only_the_sections_it_names():
    t = _set1_first()
    for name, expected in {"static": set(), "random": {"sins", "random"}, "sins": {"sins"}, "lm": {"lm"},
                           "bandit": {"sins", "bandit"}, "policy": {"sins", "policy"}}.items():
        data = {s: {"control_interval": 4, "good_motion": 0.7, "target": None, "start": "staticH"}
                for s in K.KIND_SECTIONS}
        K.kind_of(name).hashed_settings(data, data)
        assert set(data) == expected, name


def test_the_kinds_of_an_error_message_are_the_registry_s():
    with pytest.raises(ConfigError) as got:
        check_system({"kind": "sinss"}, "systems.x")
    msg = str(got.value)
    assert all(name in msg for name in K.names()) and "did you mean sins?" in msg


def test_a_kind_allows_only_its_own_keys():
    check_system({"kind": "lm", "lm": {"interval": 5}}, "systems.x")
    with pytest.raises(ConfigError, match="systems.x.sins"):
        check_system({"kind": "lm", "sins": {"learning": False}}, "systems.x")
    with pytest.raises(ConfigError, match=r"systems.x.lm.interval"):
        check_system({"kind": "lm", "lm": {"interval": 0}}, "systems.x")
