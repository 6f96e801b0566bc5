"""World files are checked on load: malformed, truncated, wrong format version, NaN or infinite
values, obstacles outside the world, start or goal inside an obstacle, wrong shapes and types. A
bad one is one line in the CLI and fails a run before any task runs; a good one brings its size
and is part of the task's config hash.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from helpers import DROP, assert_one_line_error, good_world, invoke, quick, world_with
from sins_cli.config import ConfigError, compose_config, settings_of
from sins_cli.model.world import WorldFileError, generate_world, load_world, save_world, world_from_dict

BAD_WORLDS = {
    "not an object": [1, 2],
    "wrong format": world_with(format="sins-map"),
    "no format": world_with(format=DROP),
    "version 2": world_with(version=2),
    "version true": world_with(version=True),
    "version text": world_with(version="1"),
    "unknown key": world_with(obstacle=[]),
    "missing obstacles": world_with(obstacles=DROP),
    "width text": world_with(width="50"),
    "width zero": world_with(width=0),
    "width negative": world_with(width=-5.0),
    "width huge int": world_with(width=10 ** 400),
    "height bool": world_with(height=True),
    "start 3 values": world_with(start=[1.0, 2.0, 3.0]),
    "start scalar": world_with(start=5.0),
    "start null": world_with(start=None),
    "goal text": world_with(goal=["a", "b"]),
    "start outside": world_with(start=[-1.0, 5.0]),
    "goal outside": world_with(goal=[45.0, 51.0]),
    "start == goal": world_with(goal=[5.0, 5.0]),
    "start inside obstacle": world_with(start=[25.0, 27.0]),
    "goal inside obstacle": world_with(goal=[11.0, 31.0]),
    "obstacles dict": world_with(obstacles={"x": 1}),
    "obstacle 2 values": world_with(obstacles=[[1.0, 2.0]]),
    "obstacle text": world_with(obstacles=[[1.0, 2.0, "r"]]),
    "obstacle radius 0": world_with(obstacles=[[20.0, 20.0, 0.0]]),
    "obstacle radius negative": world_with(obstacles=[[20.0, 20.0, -1.0]]),
    "obstacle outside": world_with(obstacles=[[60.0, 20.0, 2.0]]),
    "clutter negative": world_with(clutter=-0.5),
    "clutter text": world_with(clutter="high"),
    "seed list": world_with(seed=[1]),
}
BAD_WORLD_TEXTS = {
    "empty file": "",
    "truncated": json.dumps(good_world())[:57],
    "not json": "width: 50\n",
    "NaN width": json.dumps(good_world()).replace('"width": 50.0', '"width": NaN'),
    "Infinity obstacle": json.dumps(good_world()).replace("[25.0, 25.0, 5.0]", "[25.0, 25.0, Infinity]"),
    "-Infinity start": json.dumps(good_world()).replace("[5.0, 5.0]", "[-Infinity, 5.0]"),
    "1e400": json.dumps(good_world()).replace('"height": 50.0', '"height": 1e400'),
    "deeply nested": "[" * 100000 + "]" * 100000,
}


@pytest.mark.parametrize("name", list(BAD_WORLDS))
def test_bad_world_dict_is_rejected(name):
    with pytest.raises(WorldFileError):
        world_from_dict(BAD_WORLDS[name])


@pytest.mark.parametrize("name", list(BAD_WORLD_TEXTS))
def test_bad_world_text_is_rejected(tmp_path, name):
    p = tmp_path / "w.json"
    p.write_text(BAD_WORLD_TEXTS[name])
    with pytest.raises(WorldFileError, match="w.json"):
        load_world(p)


def test_bad_world_bytes_and_paths(tmp_path):
    p = tmp_path / "w.json"
    p.write_bytes(b"\xff\xfe{")
    with pytest.raises(WorldFileError, match="UTF-8"):
        load_world(p)
    with pytest.raises(WorldFileError, match="cannot read"):
        load_world(tmp_path / "missing.json")
    with pytest.raises(WorldFileError, match="cannot read"):
        load_world(tmp_path)


def test_good_and_generated_worlds_roundtrip(tmp_path, cfg_global):
    from sins_cli.model.seeding import world_seed_sequence
    from sins_cli.model.simulate import world_settings

    w = world_from_dict(good_world())
    assert w.obs_x.shape == (3,) and w.clutter == 0.15
    for seed in range(20):
        world = generate_world(world_seed_sequence(seed), world_settings(settings_of(cfg_global), 0.5))
        save_world(world, tmp_path / "g.json")
        back = load_world(tmp_path / "g.json")
        assert np.array_equal(back.obs_r, world.obs_r) and np.array_equal(back.start, world.start)


@pytest.mark.parametrize("name", ["version 2", "start inside obstacle", "obstacle outside", "width text"])
def test_bad_world_file_is_one_line_in_the_cli(tmp_path, name):
    p = tmp_path / "w.json"
    p.write_text(json.dumps(BAD_WORLDS[name]))
    assert_one_line_error(invoke("world", "show", "--file", p), "--file: world file")
    results = tmp_path / "results"
    r = invoke("run", *quick("sins", replications=None, max_steps=None, quiet=False), f"world.file={p}",
               f"results_dir={results}")
    assert_one_line_error(r, "world.file: world file")
    assert not results.exists()


def test_world_file_brings_its_size(tmp_path):
    p = tmp_path / "w.json"
    p.write_text(json.dumps(world_with(width=80.0, height=60.0, goal=[75.0, 55.0])))
    cfg = compose_config(["experiment=single", f"world.file={p}"])
    assert (cfg.world.width, cfg.world.height) == (80.0, 60.0)
    with pytest.raises(ConfigError, match="world.width"):
        compose_config(["experiment=single", f"world.file={p}", "world.width=50"])


def test_changing_a_world_file_changes_the_task_hash(tmp_path):
    from sins_cli.run.tasks import plan_tasks

    p = tmp_path / "w.json"
    p.write_text(json.dumps(good_world()))
    ov = ["experiment=single", f"world.file={p}", "worlds=2"]
    h1 = plan_tasks(compose_config(ov), ov)[0].config_hash
    p.write_text(json.dumps(world_with(goal=[44.0, 45.0])))
    h2 = plan_tasks(compose_config(ov), ov)[0].config_hash
    assert h1 != h2
