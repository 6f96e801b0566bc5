"""Occupancy maps into world files: ROS map_server maps (PGM/PNG + YAML) and .npy grids."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from sins_cli.cli import app
from sins_cli.model.importers import Grid, border_cells, grid_to_world, import_maps
from sins_cli.model.world import load_world

from helpers import LINE


def write_map(d, img: np.ndarray, name="m", resolution=0.5, origin=(-10.0, -5.0, 0.0), negate=0, extra=""):
    """A map_server map: 254 free, 0 occupied (as map_saver writes them)."""
    Image.fromarray(img.astype(np.uint8)).save(d / f"{name}.pgm")
    (d / f"{name}.yaml").write_text(f"image: {name}.pgm\nresolution: {resolution}\norigin: {list(origin)}\n"
                                    f"occupied_thresh: 0.65\nfree_thresh: 0.196\nnegate: {negate}\n{extra}")
    return d / f"{name}.yaml"


def wall_map():
    img = np.full((30, 40), 254, np.uint8)
    img[5:25, 20] = 0   # a wall, x in [10, 10.5] in the world, y in [2.5, 12.5]
    img[0, :] = 0       # the top row
    return img


def run_one(path):
    from sins_cli.model.simulate import run_sequence

    from helpers import settings_for

    world = load_world(path)
    settings = settings_for("static15", "max_steps=400")
    settings["world"]["width"], settings["world"]["height"] = world.width, world.height
    rows, _, _ = run_sequence(settings, "import", "import", [{"clutter": 0.0, "worlds": 1}], 0, "static15",
                              world_override=world)
    return rows[0]


def test_map_server_map_imports_loads_and_runs(tmp_path):
    path = write_map(tmp_path, wall_map())
    [(target, world)] = import_maps(path, tmp_path / "w.json", start="-8,0", goal="8,2")
    loaded = load_world(target)
    assert (loaded.width, loaded.height) == (20.0, 15.0)  # 40 x 30 cells of 0.5 m
    assert list(loaded.start) == [2.0, 5.0] and list(loaded.goal) == [18.0, 7.0]  # (p - origin)
    assert len(loaded.obs_x) == 20 + 40  # every wall cell and the top row: all on the border
    wall = loaded.obs_x < 15
    assert np.allclose(loaded.obs_x[(loaded.obs_y < 14) & wall], 10.25)
    assert np.allclose(loaded.obs_r, 0.5 / math.sqrt(2))
    row = run_one(target)
    assert row["steps"] > 0


def test_negate_and_scale(tmp_path):
    img = np.full((10, 10), 0, np.uint8)  # negated: 0 is free
    img[4, 4] = 255
    path = write_map(tmp_path, img, origin=(0, 0, 0), resolution=1.0, negate=1)
    [(_, world)] = import_maps(path, tmp_path / "w.json", start="1,1", goal="9,9", scale=2.0)
    assert (world.width, world.height) == (20.0, 20.0)
    assert len(world.obs_x) == 1 and (world.obs_x[0], world.obs_y[0]) == (9.0, 11.0)  # row 4 from the top
    assert list(world.start) == [2.0, 2.0]


def test_npy_grid_with_a_sidecar_and_a_directory_of_maps(tmp_path):
    maps = tmp_path / "maps"
    maps.mkdir()
    for i in range(3):
        g = np.zeros((20, 20), np.int8)
        g[8:12, 5 + i:9 + i] = 1
        np.save(maps / f"w{i}.npy", g)
        (maps / f"w{i}.json").write_text(json.dumps({"resolution": 0.25, "start": [0.5, 0.5], "goal": [4.5, 4.5]}))
    out = import_maps(maps, tmp_path / "worlds")
    assert [p.name for p, _ in out] == ["w0.json", "w1.json", "w2.json"]
    for p, w in out:
        assert load_world(p).width == 5.0
        assert len(w.obs_x) == 12  # a 4 x 4 block: its 12 border cells, not the 4 inside


def test_circles_cover_the_occupied_cells_and_grow_them_at_most_a_fifth_of_a_cell():
    rng = np.random.default_rng(3)
    occupied = rng.random((24, 24)) < 0.3
    border = border_cells(occupied)
    r_idx, c_idx = np.nonzero(border)
    xs, ys = c_idx + 0.5, 24 - r_idx - 0.5
    radius = 1 / math.sqrt(2)
    pts = rng.random((20000, 2)) * 24
    inside_circle = (np.hypot(pts[:, None, 0] - xs, pts[:, None, 1] - ys) < radius).any(axis=1)
    cell = occupied[np.minimum((24 - pts[:, 1]).astype(int), 23), np.minimum(pts[:, 0].astype(int), 23)]
    # a point of a border cell is inside a circle
    on_border = border[np.minimum((24 - pts[:, 1]).astype(int), 23), np.minimum(pts[:, 0].astype(int), 23)]
    assert inside_circle[on_border].all()
    # a point inside a circle lies within (sqrt 2 - 1) / 2 of an occupied cell
    far = []
    for (x, y) in pts[inside_circle & ~cell]:
        dx = np.maximum(np.maximum(c_idx - x, x - (c_idx + 1)), 0)
        dy = np.maximum(np.maximum((23 - r_idx) - y, y - (24 - r_idx)), 0)
        far.append(np.hypot(dx, dy).min())
    assert far and max(far) <= (math.sqrt(2) - 1) / 2 + 1e-9
    # and the world built from it: start and goal in free cells away from every circle
    free = np.argwhere(~occupied)
    world = grid_to_world(Grid(occupied, 1.0), start=(free[0][1] + 0.5, 23.5 - free[0][0]),
                          goal=(free[-1][1] + 0.5, 23.5 - free[-1][0]), name="t")
    assert len(world.obs_x) == border.sum()


BAD = {
    "start inside an obstacle": (lambda d: write_map(d, wall_map()), ["--start", "0,0", "--goal", "8,2"],
                                 "inside an obstacle"),
    "start outside the map": (lambda d: write_map(d, wall_map()), ["--start", "-50,0", "--goal", "8,2"],
                              "outside the map"),
    "no start": (lambda d: write_map(d, wall_map()), ["--goal", "8,2"], "no start"),
    "missing image": (lambda d: (d / "m.yaml").write_text("image: none.pgm\nresolution: 0.5\n") and d / "m.yaml",
                      ["--start", "1,1", "--goal", "2,2"], "not found"),
    "not YAML": (lambda d: (d / "m.yaml").write_text("image: [\n") and d / "m.yaml", [], "not valid YAML"),
    "negative resolution": (lambda d: write_map(d, wall_map(), resolution=-1), ["--start", "1,1", "--goal", "2,2"],
                            "resolution"),
    "yaw": (lambda d: write_map(d, wall_map(), origin=(0, 0, 0.5)), ["--start", "1,1", "--goal", "2,2"], "yaw"),
    "image not an image": (lambda d: ((d / "m.pgm").write_text("hello"),
                                      (d / "m.yaml").write_text("image: m.pgm\nresolution: 1\n"))[0] and d / "m.yaml",
                           ["--start", "1,1", "--goal", "2,2"], "not a readable image"),
    "3-D grid": (lambda d: np.save(d / "g.npy", np.zeros((2, 2, 2))) or d / "g.npy", ["--resolution", "1"], "2-D"),
    "pickled grid": (lambda d: np.save(d / "g.npy", np.array([[{"a": 1}]], dtype=object)) or d / "g.npy",
                     ["--resolution", "1"], "numeric"),
    "grid without a resolution": (lambda d: np.save(d / "g.npy", np.zeros((4, 4))) or d / "g.npy", [],
                                  "no resolution"),
    "empty directory": (lambda d: (d / "empty").mkdir() or d / "empty", [], "no maps"),
    "a bad map among good ones": (lambda d: (d / "dir").mkdir() or (
        np.save(d / "dir" / "a.npy", np.zeros((4, 4))), np.save(d / "dir" / "b.npy", np.zeros((4, 4, 1))))
        and d / "dir", ["--resolution", "1", "--start", "0.5,0.5", "--goal", "3.5,3.5"], "b.npy"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_bad_maps_are_one_line_and_write_nothing(tmp_path, name):
    make, args, fragment = BAD[name]
    src = make(tmp_path)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    res = CliRunner().invoke(app, ["world", "import", str(src), *args, "--out", str(tmp_path / "out")])
    lines = res.stderr.strip().splitlines() if res.stderr else res.output.strip().splitlines()
    assert res.exit_code == 2, res.output
    assert len(lines) == 1 and LINE.match(lines[0]) and fragment in lines[0], lines
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


def test_the_cli_writes_a_world_file_that_runs(tmp_path):
    path = write_map(tmp_path, wall_map())
    res = CliRunner().invoke(app, ["world", "import", str(path), "--start", "-8,0", "--goal", "8,2",
                                   "--out", str(tmp_path / "w.json")])
    assert res.exit_code == 0, res.output
    assert "60 obstacles" in res.output
    assert run_one(tmp_path / "w.json")["steps"] > 0
