"""`sins cases explain`: the words follow the documented thresholds, alike cases cluster
together, the figure and the csv / json rows are written, and a bad library is one line."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest

from helpers import assert_one_line_error, invoke
from sins_cli.inspection.explain import (CLUSTER_DISTANCE, HIGH, LOW, TREND, environment_words,
                                         explain_library, level, policy_words, trend)
from sins_cli.model.library import new_library, save_library
from sins_cli.model.names import VALUE_NAMES


def library_of(*cases, max_size=5):
    """A library of the given cases, each a float[length, 8] array; case n used n + 1 times."""
    lib = new_library(max(len(cases), 1), max_size)
    for n, values in enumerate(cases):
        values = np.asarray(values, dtype=np.float64)
        lib.cases[n, :len(values)] = values
        lib.lengths[n] = len(values)
        lib.used[n] = [n + 1, 0]
    lib.meta[0] = len(cases)
    return lib


def steady(values, length=4):
    return np.tile(np.asarray(values, dtype=np.float64), (length, 1))


DENSE = steady([0.9, 0.1, 0.1, 0.5, 0.9, 0.1, 0.5, 0.5])   # cluttered, stuck: high obstacle gain
OPEN = steady([0.05, 0.95, 0.95, 0.95, 0.2, 0.9, 0.1, 0.2])  # open, fast, heading for the goal


@pytest.fixture
def library(tmp_path):
    path = tmp_path / "cases.parquet"
    save_library(library_of(DENSE, DENSE.copy(), OPEN), path)
    return path


def test_levels_and_trends_follow_the_thresholds():
    assert (level(LOW - 1e-9), level(LOW), level(HIGH - 1e-9), level(HIGH)) == ("low", "medium", "medium", "high")
    assert (trend(TREND + 1e-9), trend(TREND), trend(-TREND), trend(-TREND - 1e-9)) == ("rising", "", "", "falling")


def test_dense_case_reads_dense_and_its_policy_high_obstacle_gain():
    [case] = explain_library(library_of(DENSE))
    assert case.environment == ("dense obstacles, little motion, little net displacement, "
                                "no progress towards the goal")
    assert case.policy == "high obstacle gain, low goal gain, medium noise gain, medium noise persistence"
    assert (case.length, case.uses, case.cluster) == (4, 1, 1)


def test_a_rising_input_and_a_falling_output_say_so():
    values = steady([0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5])
    values[:, 0] = np.linspace(0.1, 0.9, 4)   # obstacles thicken
    values[:, 6] = np.linspace(0.8, 0.3, 4)   # noise dies down
    [case] = explain_library(library_of(values))
    assert case.environment.startswith("some obstacles (rising), some motion,")
    assert "medium noise gain (falling)" in case.policy
    assert "rising" not in case.policy and case.environment.count("(") == 1
    # a change within the threshold, and a case of one association, have no trend
    assert environment_words(values.mean(0), np.full(8, TREND)).count("(") == 0
    [single] = explain_library(library_of(values[:1]))
    assert "(" not in single.environment + single.policy
    assert policy_words(np.full(8, 0.9), np.zeros(8)).startswith("high obstacle gain, high goal gain")


def test_identical_cases_share_a_cluster_and_a_different_one_does_not():
    cases = explain_library(library_of(DENSE, DENSE.copy(), OPEN))
    assert [c.cluster for c in cases] == [1, 1, 2]
    near = DENSE + 0.5 * CLUSTER_DISTANCE * np.sign(0.5 - DENSE)  # every value moved by half the distance
    assert [c.cluster for c in explain_library(library_of(DENSE, near, OPEN))] == [1, 1, 2]


def test_text_lists_each_cluster_with_its_members(library):
    result = invoke("cases", "explain", library)
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert out.startswith("3 cases (max_cases 3, max_size 5) in 2 clusters")
    assert "cluster 1: 2 cases, 3 uses: dense obstacles, little motion" in out
    assert "cluster 2: 1 case, 3 uses: open space, fast motion" in out
    assert out.count("  case ") == 3 and "policy:      high obstacle gain" in out


def test_csv_and_json_give_one_row_per_case(library):
    columns = ["case", "cluster", "length", "uses", "environment", "policy", *[f"mean_{v}" for v in VALUE_NAMES]]
    result = invoke("cases", "explain", library, "--format", "csv")
    assert result.exit_code == 0, result.output
    table = list(csv.DictReader(io.StringIO(result.stdout)))
    assert list(table[0]) == columns and [r["cluster"] for r in table] == ["1", "1", "2"]
    assert table[0]["environment"].startswith("dense obstacles, ")
    assert float(table[2]["mean_obstacle_density"]) == pytest.approx(0.05)
    result = invoke("cases", "explain", library, "--format", "json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert [list(r) for r in data] == [columns] * 3 and data[2]["uses"] == 3 and data[1]["length"] == 4


@pytest.mark.parametrize("suffix", ["png", "svg"])
def test_the_figure_is_written(library, tmp_path, suffix):
    out = tmp_path / "figs" / f"types.{suffix}"
    result = invoke("cases", "explain", library, "--out", out, "--format", "json")
    assert result.exit_code == 0, result.output
    assert out.stat().st_size > 1000 and json.loads(result.stdout)[0]["case"] == 0
    assert result.stderr.strip() == f"wrote {out}"
    assert sorted(p.name for p in out.parent.iterdir()) == [out.name]  # no temporary file left behind


def test_bad_libraries_are_one_line_and_write_nothing(tmp_path):
    out = tmp_path / "types.png"
    empty = tmp_path / "empty.parquet"
    save_library(library_of(), empty)
    not_cases = tmp_path / "notes.parquet"
    not_cases.write_text("not a parquet file")
    for path, words in ((tmp_path / "missing.parquet", "does not exist"), (not_cases, "not a readable Parquet"),
                        (empty, "holds no cases")):
        assert_one_line_error(invoke("cases", "explain", path, "--out", out), words)
    assert_one_line_error(invoke("cases", "explain", empty, "--out", tmp_path / "types.txt"), "--out")
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["empty.parquet", "notes.parquet"]


def test_a_large_library_draws_its_most_used_cases_in_bounded_time_and_size(tmp_path):
    """1,000 cases: the words cover them all, the figure only the most used (a row per case was 46,641 px
    tall and took 85 s), and the line says how many it left out."""
    import time

    from PIL import Image

    from sins_cli.inspection.explain import TOP_DRAWN

    rng = np.random.default_rng(4)
    cases = [rng.random((int(rng.integers(1, 16)), 8)) for _ in range(1000)]
    lib = library_of(*cases, max_size=15)
    lib.used[:, 0] = rng.permutation(1000)  # uses 0..999, each once: the most used are known
    path = tmp_path / "big.parquet"
    save_library(lib, path)
    out = tmp_path / "big.png"
    t0 = time.perf_counter()
    result = invoke("cases", "explain", path, "--out", out, "--format", "csv")
    took = time.perf_counter() - t0
    assert result.exit_code == 0, result.output
    assert len(result.stdout.strip().splitlines()) == 1 + 1000  # every case in the rows
    assert result.stderr.strip() == (f"wrote {out} (the {TOP_DRAWN} most used of 1,000 cases; "
                                     f"{1000 - TOP_DRAWN} left out, see --top)")
    small_out = tmp_path / "small.png"
    small = tmp_path / "small.parquet"
    save_library(library_of(*cases[:TOP_DRAWN], max_size=15), small)
    assert invoke("cases", "explain", small, "--out", small_out).exit_code == 0
    with Image.open(out) as big_image, Image.open(small_out) as small_image:
        width, height = big_image.size
        assert height <= small_image.size[1] * 1.1 and width * height < 6e6  # as tall as TOP_DRAWN cases
    assert took < 60  # 85 s before, on an idle machine


def test_the_most_used_cases_are_drawn_and_top_is_checked(tmp_path):
    from sins_cli.inspection.explain import most_used

    cases = explain_library(library_of(DENSE, OPEN, DENSE.copy(), OPEN.copy()))  # uses 1, 2, 3, 4
    assert [c.case for c in most_used(cases, 2)] == [2, 3]
    assert [c.case for c in most_used(cases, 10)] == [0, 1, 2, 3]
    path = tmp_path / "cases.parquet"
    save_library(library_of(DENSE, OPEN), path)
    assert_one_line_error(invoke("cases", "explain", path, "--out", tmp_path / "x.png", "--top", "0"), "--top")
    result = invoke("cases", "explain", path, "--out", tmp_path / "x.png", "--top", "1")
    assert result.exit_code == 0 and "(the 1 most used of 2 cases; 1 left out, see --top)" in result.stdout
