"""World suites: a directory (glob, list) of the user's world files run as one sequence."""

from __future__ import annotations

import json
import shutil

import pytest
from typer.testing import CliRunner

from sins_cli.cli import app
from sins_cli.config import compose_config, settings_of
from sins_cli.model.simulate import world_of_seed
from sins_cli.model.world import save_world
from sins_cli.run.store import read_metrics
from sins_cli.run.tasks import plan_tasks, run_task

from helpers import LINE

RUN = ["experiment=single", "system=sins", "replications=2", "executor=serial", "quiet=true", "max_steps=400"]


@pytest.fixture
def suite(tmp_path):
    d = tmp_path / "suite"
    d.mkdir()
    cfg = compose_config(["experiment=single"])
    for i, clutter in enumerate([0.1, 0.2, 0.3]):
        save_world(world_of_seed(dict(cfg.world), 100 + i, clutter), d / f"w{i}.json")
    return d


def _run(tmp_path, *extra):
    results = tmp_path / "results"
    res = CliRunner().invoke(app, ["run", *RUN, f"results_dir={results}", *extra])
    assert res.exit_code == 0, res.output
    return read_metrics(results, "single").sort_values(["replication", "world_index"]).reset_index(drop=True)


def test_a_directory_runs_as_one_sequence_one_row_per_file_per_replication(tmp_path, suite):
    df = _run(tmp_path, f"world.suite={suite}")
    assert len(df) == 6
    assert list(df["world_file"]) == ["w0.json", "w1.json", "w2.json"] * 2
    for rep, part in df.groupby("replication"):
        assert part["n_cases"].is_monotonic_increasing  # one library across the suite's worlds
    sha = {p.name: __import__("hashlib").sha256(p.read_bytes()).hexdigest() for p in suite.iterdir()}
    assert all(df["world_sha256"] == df["world_file"].map(sha))


def test_a_glob_and_a_list_give_the_same_rows(tmp_path, suite):
    by_dir = _run(tmp_path / "a", f"world.suite={suite}")
    by_glob = _run(tmp_path / "b", f"world.suite={suite}/w*.json")
    (tmp_path / "list.txt").write_text("# my maps\nsuite/w0.json\n\nsuite/w1.json\nsuite/w2.json\n")
    by_list = _run(tmp_path / "c", f"world.suite={tmp_path / 'list.txt'}")
    cols = ["world_file", "steps", "distance", "virtual_collisions", "n_cases"]
    assert by_dir[cols].equals(by_glob[cols]) and by_dir[cols].equals(by_list[cols])


def test_worlds_cycles_the_suite_and_shuffle_is_seeded_per_replication(tmp_path, suite):
    df = _run(tmp_path / "a", f"world.suite={suite}", "world.suite_order=shuffle", "worlds=6")
    orders = [tuple(part["world_file"]) for _, part in df.groupby("replication")]
    for order in orders:
        assert order[:3] == order[3:] and sorted(order[:3]) == ["w0.json", "w1.json", "w2.json"]
    again = _run(tmp_path / "b", f"world.suite={suite}", "world.suite_order=shuffle", "worlds=6")
    assert [tuple(p["world_file"]) for _, p in again.groupby("replication")] == orders


def test_suite_files_travel_with_the_tasks(tmp_path, suite):
    overrides = RUN + [f"world.suite={suite}", f"results_dir={tmp_path / 'r'}"]
    tasks = plan_tasks(compose_config(overrides), overrides)
    shutil.rmtree(suite)  # a worker on another machine sees no such directory
    result = run_task(tasks[0])
    assert list(result.rows["world_file"]) == ["w0.json", "w1.json", "w2.json"]


def test_changing_a_suite_file_changes_the_task_hash(suite):
    def hashes():
        ov = RUN + [f"world.suite={suite}"]
        return [t.config_hash for t in plan_tasks(compose_config(ov), ov)]

    before = hashes()
    data = json.loads((suite / "w1.json").read_text())
    data["goal"] = [data["goal"][0] * 0.99, data["goal"][1]]
    (suite / "w1.json").write_text(json.dumps(data))
    assert hashes() != before
    assert "suite_sha256" in settings_of(compose_config(RUN + [f"world.suite={suite}"]))["world"]


def _bad_dir(tmp_path, suite):
    (suite / "w1.json").write_text('{"format": "sins-world", "version": 1}')
    return str(suite), "w1.json"


BAD = {
    "empty directory": lambda tmp, s: ((tmp / "empty").mkdir() or str(tmp / "empty"), "no world files"),
    "a bad file among good ones": _bad_dir,
    "no such path": lambda tmp, s: (str(tmp / "nowhere"), "no such directory"),
    "a glob matching nothing": lambda tmp, s: (str(s / "*.nope"), "matches no file"),
    "a list naming a missing file": lambda tmp, s: ((tmp / "l.txt").write_text("suite/w0.json\nsuite/gone.json\n")
                                                    and str(tmp / "l.txt"), "gone.json"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_bad_suites_are_one_line_naming_the_problem_and_write_nothing(tmp_path, suite, name):
    spec, fragment = BAD[name](tmp_path, suite)
    results = tmp_path / "results"
    res = CliRunner().invoke(app, ["run", *RUN, f"world.suite={spec}", f"results_dir={results}"])
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and LINE.match(lines[0]) and lines[0].startswith("error: world.suite:")
    assert fragment in lines[0], lines[0]
    assert not results.exists()


def test_a_suite_and_a_world_file_together_is_one_line(tmp_path, suite):
    res = CliRunner().invoke(app, ["run", *RUN, f"world.suite={suite}", f"world.file={suite / 'w0.json'}",
                                   f"results_dir={tmp_path / 'r'}"])
    assert res.exit_code == 2 and "cannot be used together with world.file" in res.output
