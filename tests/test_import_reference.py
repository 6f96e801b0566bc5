"""An imported map carries its reference path length, so a suite of imported maps gets a BARN score."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from sins_cli.analysis.estimators import barn_scores, estimators_of, final_table
from sins_cli.cli import app
from sins_cli.model.world import load_world
from sins_cli.run.store import read_metrics

from helpers import LINE


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def write_grid(d, sidecar: dict, name="g"):
    """A 20 x 20 grid of 1 m cells with a short wall between start and goal."""
    grid = np.zeros((20, 20), dtype=np.uint8)
    grid[8:12, 10] = 1
    np.save(d / f"{name}.npy", grid)
    (d / f"{name}.json").write_text(json.dumps({"resolution": 1.0, "start": [2, 10], "goal": [18, 10], **sidecar}))
    return d / f"{name}.npy"


def test_a_sidecars_reference_length_reaches_the_barn_score(tmp_path):
    maps, suite = tmp_path / "maps", tmp_path / "suite"
    maps.mkdir()
    write_grid(maps, {"reference_length": 17.5})
    res = invoke("world", "import", maps, "--scale", 2, "--out", suite)
    assert res.exit_code == 0, res.output
    assert load_world(suite / "g.json").reference_length == 35.0  # map metres x --scale
    results = tmp_path / "results"
    res = invoke("run", "experiment=single", "system=staticH", f"world.suite={suite}", "worlds=2", "replications=1",
                 "executor=serial", "quiet=true", "--format", "json", f"results_dir={results}")
    assert res.exit_code == 0, res.output
    rows = read_metrics(results, "single")
    assert len(rows) == 2 and np.isfinite(rows["reference_length"]).all()
    assert np.isfinite(barn_scores(rows)).all() and np.isfinite(estimators_of(rows)["barn_score"])
    [record] = json.loads(res.stdout)
    assert record["barn_score"] == final_table(rows)["barn_score"][0] and 0 <= record["barn_score"] <= 0.5


def test_the_command_lines_reference_length_wins_and_is_scaled(tmp_path):
    path = write_grid(tmp_path, {"reference_length": 17.5})
    res = invoke("world", "import", path, "--reference-length", 20, "--scale", 0.5, "--out", tmp_path / "w.json")
    assert res.exit_code == 0, res.output
    assert load_world(tmp_path / "w.json").reference_length == 10.0
    path = write_grid(tmp_path, {}, name="plain")  # no reference anywhere: none in the world file
    assert invoke("world", "import", path, "--out", tmp_path / "p.json").exit_code == 0
    assert np.isnan(load_world(tmp_path / "p.json").reference_length)


def test_a_bad_reference_length_is_one_line_and_writes_nothing(tmp_path):
    cases = [(["--reference-length", "-3"], {}), (["--reference-length", "far"], {}), (["--reference-length", "0"], {}),
             ([], {"reference_length": -1}), ([], {"reference_length": "far"}), ([], {"reference_length": True})]
    for n, (args, sidecar) in enumerate(cases):
        path = write_grid(tmp_path, sidecar, name=f"bad{n}")
        out = tmp_path / f"bad{n}.world.json"
        res = invoke("world", "import", path, *args, "--out", out)
        lines = res.stderr.strip().splitlines()
        assert res.exit_code == 2 and len(lines) == 1 and LINE.match(lines[0]), (args, sidecar, res.output)
        assert "reference" in lines[0] and "Traceback" not in res.output
        assert not out.exists()
