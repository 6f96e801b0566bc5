"""Bounded memory (D42): a world or a case library beyond what a world may have is refused with one
line before it is read in full or built, and the shortest path's memory grows with its graph.

The heavy cases run in a child process whose address space is capped a little above what it
holds before the call (``resource.RLIMIT_AS``), so reading the rows or building the dense arrays
would end in a MemoryError there."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from sins_cli.config import ConfigError, compose_config
from sins_cli.model.library import COLUMNS, INT_COLUMNS, CaseFileError, load_library
from sins_cli.model.world import (MAX_OBSTACLES, MAX_WORLD_FILE_BYTES, WorldFileError, generate_world, load_world,
                                  obstacle_bound, world_memory_bytes)

from helpers import assert_one_line_error, invoke

CAPPED = """
import resource, sys
vm = next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmSize:")) * 1024
resource.setrlimit(resource.RLIMIT_AS, (vm + {extra}, vm + {extra}))
"""


def run_capped(setup: str, call: str, extra_mb: int) -> subprocess.CompletedProcess:
    """Run ``setup`` (imports), then ``call`` with the address space capped at extra_mb above the
    child's size after ``setup``."""
    code = setup + CAPPED.format(extra=extra_mb * 2 ** 20) + call
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)


def world_file(path, n: int, radius: float = 0.01, seed: int = 0) -> None:
    """A valid sins-world file of n obstacles of one radius, none on the start or the goal."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(2.0, 43.0, (n, 2))
    obstacles = [[round(x, 4), round(y, 4), radius] for x, y in xy.tolist()]
    path.write_text(json.dumps({"format": "sins-world", "version": 1, "width": 45.0, "height": 45.0,
                                "start": [1.0, 1.0], "goal": [44.0, 44.0], "obstacles": obstacles}))


# --- generated worlds ---------------------------------------------------------------------------------

def test_obstacle_bound_by_hand():
    # 45 x 45 at clutter 0.15 (occupied / free): covered 0.15 / 1.15 * 2025 = 264.13; / (pi 0.1^2) = 8407.6
    assert obstacle_bound(45.0, 45.0, 0.15, "occupied_over_free", 0.1) == 8408
    assert obstacle_bound(45.0, 45.0, 0.5, "occupied_over_free", 2.0) == 54  # 675 / 12.566 = 53.7
    assert obstacle_bound(45.0, 45.0, 0.0, "occupied_over_free", 2.0) == 0
    # memory: 124 bytes an obstacle without the shortest path, its worst case with it
    assert world_memory_bytes(1000, False) == 124_000
    assert world_memory_bytes(1000, True) > 1e9


def test_the_generator_places_exactly_the_bound_with_one_radius():
    # one radius r: the generator adds disks of area pi r^2 until they cover the target, so it stops
    # at floor(target / (pi r^2)) + 1 (overlap allowed: no placement fails for lack of room)
    from sins_cli.model.names import AttrDict

    wcfg = AttrDict(clutter=0.15, clutter_definition="occupied_over_free", width=45.0, height=45.0,
                    start_goal_distance=40.0, border=2.0, start_goal_clearance=1.0, radius_min=1.0,
                    radius_max=1.0, allow_overlap=True, max_attempts=10000)
    bound = obstacle_bound(45.0, 45.0, 0.15, "occupied_over_free", 1.0)
    assert bound == 85  # 264.13 / pi = 84.07
    for k in range(5):
        assert generate_world(np.random.SeedSequence(k), wcfg).obs_x.shape[0] == bound


def test_small_obstacles_are_one_line_before_any_world_is_generated(tmp_path, monkeypatch):
    import sins_cli.model.simulate as simulate

    def no_world(*_args, **_kwargs):
        raise AssertionError("a world was generated")

    monkeypatch.setattr(simulate, "generate_world", no_world)
    results = tmp_path / "results"
    t0 = time.perf_counter()
    result = invoke("run", "experiment=single", "world.radius_min=0.1", "world.radius_max=0.11",
                    f"results_dir={results}", f"reports_dir={tmp_path / 'reports'}")
    line = assert_one_line_error(result, "error: world.radius_min: 0.1 is too small for a 45.0 x 45.0 world at "
                                         "clutter 0.15: it would need up to 8408 obstacles, more than the 1000 a "
                                         "world may have with world.shortest_path=true")
    assert "world.shortest_max_obstacles" in line and time.perf_counter() - t0 < 30
    assert not results.exists()
    # without the shortest path the same worlds are allowed (memory: the kernel's 3 arrays)...
    compose_config(["experiment=single", "world.radius_min=0.1", "world.radius_max=0.11",
                    "world.shortest_path=false"])
    # ... but no world may need more than MAX_OBSTACLES
    with pytest.raises(ConfigError, match=r"^world\.radius_min: 0\.01 .* would need up to 840754 obstacles, "
                                          r"more than the 100000 a world may have$"):
        compose_config(["experiment=single", "world.radius_min=0.01", "world.radius_max=0.011",
                        "world.shortest_path=false"])


def test_every_sequences_clutter_counts():
    # set1's sequences reach clutter 0.5: 675 / (pi 0.7^2) = 438.5 obstacles, over a limit of 400
    with pytest.raises(ConfigError, match="at clutter 0.5: it would need up to 439 obstacles, more than the 400"):
        compose_config(["experiment=set1", "world.radius_min=0.7", "world.shortest_max_obstacles=400"])
    compose_config(["experiment=set1", "world.radius_min=0.7", "world.shortest_max_obstacles=439"])


def test_the_limit_never_changes_a_config_hash():
    from sins_cli.run.tasks import plan_tasks

    def hashes(*extra):
        cfg = compose_config(["experiment=single", *extra])
        return [t.config_hash for t in plan_tasks(cfg, list(extra))]

    # it only refuses worlds before a run; a world it lets run gets the same row whatever its value
    assert hashes() == hashes("world.shortest_max_obstacles=5000") == hashes("world.shortest_max_obstacles=60")
    assert hashes() != hashes("world.shortest_path=false")


# --- world files --------------------------------------------------------------------------------------

def test_a_200000_obstacle_world_file_is_one_line_and_exit_2(tmp_path):
    path = tmp_path / "w.json"
    world_file(path, 200_000)
    results = tmp_path / "results"
    t0 = time.perf_counter()
    result = invoke("run", "experiment=single", f"world.file={path}", f"results_dir={results}",
                    f"reports_dir={tmp_path / 'reports'}")
    assert_one_line_error(result, f"error: world.file: world file '{path}': holds 200000 obstacles, more than "
                                  f"the {MAX_OBSTACLES} a world may have")
    assert time.perf_counter() - t0 < 30 and not results.exists()
    assert_one_line_error(invoke("world", "show", "--file", path), "holds 200000 obstacles")
    # the refusal comes before the obstacle arrays: capped at 300 MB above the parser's start
    out = run_capped("from sins_cli.model.world import load_world, WorldFileError\n",
                     f"try:\n    load_world({str(path)!r})\nexcept WorldFileError as exc:\n    print(exc)\n", 300)
    assert out.returncode == 0 and "holds 200000 obstacles" in out.stdout, out.stderr[-2000:]


def test_a_world_file_too_big_is_refused_before_it_is_read(tmp_path):
    path = tmp_path / "big.json"
    with open(path, "wb") as f:  # a sparse file of zero bytes: read, it would be "not valid JSON"
        f.truncate(MAX_WORLD_FILE_BYTES + 1)
    with pytest.raises(WorldFileError, match=rf"{MAX_WORLD_FILE_BYTES + 1} bytes, more than the "
                                             rf"{MAX_WORLD_FILE_BYTES} a world file may have"):
        load_world(path)
    assert_one_line_error(invoke("run", "experiment=single", f"world.file={path}",
                                 f"results_dir={tmp_path / 'r'}"), "a world file may have")


def test_a_world_file_above_the_shortest_path_limit(tmp_path):
    path = tmp_path / "w.json"
    world_file(path, 1001, radius=0.05)
    with pytest.raises(ConfigError, match=r"^world\.file: the world file .* has 1001 obstacles, more than the 1000 "
                                          r"a world may have with world\.shortest_path=true"):
        compose_config(["experiment=single", f"world.file={path}"])
    compose_config(["experiment=single", f"world.file={path}", "world.shortest_path=false"])
    compose_config(["experiment=single", f"world.file={path}", "world.shortest_max_obstacles=1001"])


def test_a_suite_world_above_the_shortest_path_limit(tmp_path):
    suite = tmp_path / "suite"
    suite.mkdir()
    world_file(suite / "a.json", 10, radius=0.05)
    world_file(suite / "b.json", 1001, radius=0.05, seed=1)
    with pytest.raises(ConfigError, match=r"^world\.suite: the suite's world 'b\.json' has 1001 obstacles, more than "
                                          r"the 1000 a world may have with world\.shortest_path=true"):
        compose_config(["experiment=single", f"world.suite={suite}"])
    compose_config(["experiment=single", f"world.suite={suite}", "world.shortest_path=false"])


# --- case libraries -----------------------------------------------------------------------------------

def ten_million_rows(path) -> None:
    """A sins-cases file with the format's schema and 10,000,000 rows of zeros (written in chunks)."""
    schema = pa.schema([(c, pa.int64() if c in INT_COLUMNS else pa.float64()) for c in COLUMNS]).with_metadata(
        {"format": "sins-cases", "version": "1", "max_cases": "1000", "max_size": "1000"})
    chunk = 1_000_000
    zi, zf = pa.array(np.zeros(chunk, dtype=np.int64)), pa.array(np.zeros(chunk))
    table = pa.Table.from_arrays([zi if c in INT_COLUMNS else zf for c in COLUMNS], schema=schema)
    with pq.ParquetWriter(path, schema) as writer:
        for _ in range(10):
            writer.write_table(table)


def test_a_10_million_row_case_library_is_refused_within_a_second(tmp_path):
    path = tmp_path / "c.parquet"
    ten_million_rows(path)
    assert pq.ParquetFile(path).metadata.num_rows == 10_000_000
    t0 = time.perf_counter()
    with pytest.raises(CaseFileError, match="holds 10000000 associations, more than max_cases x max_size=1000000"):
        load_library(path)
    assert time.perf_counter() - t0 < 1.0
    with pytest.raises(ConfigError, match=r"^sins\.initial_cases: .* holds 10000000 associations, more than "
                                          r"max_cases x max_size=300$"):
        compose_config(["experiment=single", "system=sins", f"sins.initial_cases={path}"])
    # its rows (10M x 16 columns x 8 bytes = 1.3 GB) are never read: capped at 100 MB above the start
    out = run_capped("from sins_cli.model.library import load_library, CaseFileError\nimport pyarrow.parquet\n",
                     f"try:\n    load_library({str(path)!r})\nexcept CaseFileError as exc:\n    print(exc)\n", 100)
    assert out.returncode == 0 and "holds 10000000 associations" in out.stdout, out.stderr[-2000:]


# --- the shortest path --------------------------------------------------------------------------------

def test_the_shortest_path_memory_grows_with_its_graph_not_n_squared():
    # 700 scattered disks: the dense arrays (candidates 6 x 981,400 floats, nodes and edges for all
    # of them, blocked arcs 700 x 704) took about 230 MB; the graph's own arrays take a few MB
    setup = ("import numpy as np\nfrom sins_cli.kernels.shortest import shortest_path\n"
             "rng = np.random.default_rng(1)\nx, y = rng.uniform(3, 42, 700), rng.uniform(3, 42, 700)\n"
             "r = rng.uniform(0.3, 0.33, 700)\nshortest_path(x[:3], y[:3], r[:3], 1.0, 1.0, 44.0, 44.0, 45.0, 45.0)\n")
    out = run_capped(setup, "print(shortest_path(x, y, r, 1.0, 1.0, 44.0, 44.0, 45.0, 45.0)[0])\n", 120)
    assert out.returncode == 0, out.stderr[-2000:]
    d = float(out.stdout.split()[-1])
    assert math.hypot(43.0, 43.0) < d < math.inf
