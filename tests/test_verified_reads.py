"""Verified reads: every results file is checked against its manifest entry (its sha256, its row
count, the config hash it carries) before a run skips its task or a report reads it. A foreign,
swapped or damaged metrics file, trace or case library is moved to ``results_dir/.quarantine/``
with one ``warning:`` line, the next run recomputes its task, and the results then equal a clean
run's in every metric column but ``time_ms``. A report over a partial manifest says in one line
which tasks are missing and shows the rest, or, with nothing usable, is one line and exit 2.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest

from helpers import METRIC_SORT, assert_one_line_error, invoke
from sins_cli.model.library import CONTENT, load_library
from sins_cli.run import store
from sins_cli.run.stages import run_stage

# set1's 20 tasks (2 sequences x 5 systems x 2 replications) of 20 worlds, with traces and libraries
GRID = ["experiment=set1", "worlds=20", "replications=2", "executor=serial", "quiet=true", "trace.worlds=[3]"]
SINS = "system=sins/c50__sins-mc10-ms10-ci4__r001.parquet"
METRICS = f"metrics/experiment=set1/{SINS}"
TRACE = f"traces/experiment=set1/{SINS}"
CASES = "cases/experiment=set1/c50__sins-mc10-ms10-ci4__r001.parquet"


def _run(results: Path):
    return run_stage("set1", GRID + [f"results_dir={results}"], quiet=True)


@pytest.fixture(scope="module")
def clean(tmp_path_factory) -> Path:
    results = tmp_path_factory.mktemp("clean") / "results"
    assert _run(results).ran == 20
    return results


@pytest.fixture
def results(clean, tmp_path) -> Path:
    """A copy of the clean results to damage."""
    out = tmp_path / "results"
    shutil.copytree(clean, out)
    return out


def _metrics(results: Path) -> pd.DataFrame:
    df = store.read_metrics(results, "set1")
    return df.drop(columns=["time_ms"]).sort_values(METRIC_SORT).reset_index(drop=True)


def _files(results: Path, sub: str) -> dict:
    root = results / sub / "experiment=set1"
    return {p.relative_to(root).as_posix(): p for p in sorted(root.rglob("*.parquet"))}


def _one_warning(err: str, rel: str) -> str:
    lines = [line for line in err.strip().splitlines() if line]
    assert len(lines) == 1 and lines[0].startswith(f"warning: {rel}: "), lines
    return lines[0]


def _rerun_equals_clean(results: Path, clean: Path, capsys, rel: str, there: bool = True) -> str:
    """Run again: one warning naming ``rel``, the file (if ``there``) in .quarantine/, its task (only)
    recomputed, and every metric, trace and case library equal to the clean run's."""
    s = _run(results)
    line = _one_warning(capsys.readouterr().err, rel)
    assert (s.ran, s.skipped) == (1, 19), line
    assert (results / store.QUARANTINE / rel).exists() == there, line
    pd.testing.assert_frame_equal(_metrics(results), _metrics(clean))
    for name, p in _files(clean, "traces").items():
        pd.testing.assert_frame_equal(pd.read_parquet(_files(results, "traces")[name]), pd.read_parquet(p))
    for name, p in _files(clean, "cases").items():
        got, want = load_library(_files(results, "cases")[name]), load_library(p)
        assert all((getattr(got, k) == getattr(want, k)).all() for k in CONTENT)
    s = _run(results)  # and then nothing is left to do, silently
    assert (s.ran, capsys.readouterr().err) == (0, "")
    return line


def test_entries_record_rows_and_digests_of_every_file(clean):
    man = json.loads((store.experiment_dir(clean, "set1") / store.MANIFEST).read_text())
    entry = man["tasks"]["c50__sins-mc10-ms10-ci4__r001"]
    assert entry["rows"] == 20 and entry["trace"]["file"] == TRACE and entry["cases"]["file"] == CASES
    for rel, record in ((METRICS, entry), (TRACE, entry["trace"]), (CASES, entry["cases"])):
        assert record["sha256"] == store.digest((clean / rel).read_bytes())
        assert record["rows"] == pd.read_parquet(clean / rel).shape[0]
    assert "cases" not in man["tasks"]["c50__static15__r001"] and len(man["planned"]) == 20


def test_file_of_another_experiment_is_quarantined_and_recomputed(results, clean, tmp_path, capsys):
    other = tmp_path / "set2"
    run_stage("set2", ["worlds=20", "replications=2", "executor=serial", "experiment.systems=[sins]",
                       "experiment.sins_grid={sins.max_cases:[10],sins.max_size:[10],sins.control_interval:[4]}",
                       f"results_dir={other}"], quiet=True)
    shutil.copy(store.experiment_dir(other, "set2") / SINS, results / METRICS)
    line = _rerun_equals_clean(results, clean, capsys, METRICS)
    assert "sha256 differs" in line and "its task runs again" in line


def test_static15_file_in_a_sins_files_place(results, clean, capsys):
    shutil.copy(results / "metrics/experiment=set1/system=static15/c50__static15__r001.parquet", results / METRICS)
    _rerun_equals_clean(results, clean, capsys, METRICS)


def test_case_library_in_a_metrics_files_place(results, clean, capsys):
    shutil.copy(results / CASES, results / METRICS)
    _rerun_equals_clean(results, clean, capsys, METRICS)


def test_truncated_metrics_file(results, clean, capsys):
    data = (results / METRICS).read_bytes()
    (results / METRICS).write_bytes(data[: len(data) // 2])
    _rerun_equals_clean(results, clean, capsys, METRICS)


@pytest.mark.parametrize("damage", ["truncated", "deleted"])
def test_damaged_trace_is_regenerated(results, clean, capsys, damage):
    if damage == "deleted":
        (results / TRACE).unlink()
    else:
        (results / TRACE).write_bytes((results / TRACE).read_bytes()[:100])
    line = _rerun_equals_clean(results, clean, capsys, TRACE, there=damage != "deleted")
    assert (damage == "deleted") == ("missing" in line), line


def test_truncated_case_library_is_regenerated(results, clean, capsys):
    (results / CASES).write_bytes((results / CASES).read_bytes()[:-30])
    _rerun_equals_clean(results, clean, capsys, CASES)


def test_manifest_without_digests_checks_rows_and_config_hash(results, clean, capsys):
    """A manifest written before digests were recorded: a foreign file is still caught (by its config
    hash), and the run records the digests it did not have, hashing each file once."""
    path = store.experiment_dir(results, "set1") / store.MANIFEST
    man = json.loads(path.read_text())
    man.pop("planned")
    for entry in man["tasks"].values():
        for k in ("sha256", "trace", "cases"):
            entry.pop(k, None)
    path.write_text(json.dumps(man))
    shutil.copy(results / "metrics/experiment=set1/system=sins/c15__sins-mc10-ms10-ci4__r001.parquet",
                results / METRICS)
    line = _rerun_equals_clean(results, clean, capsys, METRICS)
    assert "config hash" in line
    got = json.loads(path.read_text())["tasks"]
    want = json.loads((store.experiment_dir(clean, "set1") / store.MANIFEST).read_text())["tasks"]
    for task, entry in got.items():
        assert entry["sha256"] == store.digest((store.experiment_dir(results, "set1") / entry["file"]).read_bytes())
        assert (entry["trace"], entry.get("cases")) == (want[task]["trace"], want[task].get("cases")), task


def test_the_report_reads_no_unverified_file(results, capsys):
    shutil.copy(results / CASES, results / METRICS)
    (results / TRACE).write_bytes(b"PAR1")
    df = store.read_metrics(results, "set1")
    _one_warning(capsys.readouterr().err, METRICS)
    assert len(df) == 19 * 20 and not (results / METRICS).exists()
    entry = store.load_manifest(results, "set1")["tasks"]["c50__sins-mc10-ms10-ci4__r001"]
    assert store.read_trace(results, "set1", entry) is None
    _one_warning(capsys.readouterr().err, TRACE)
    assert (results / store.QUARANTINE / TRACE).read_bytes() == b"PAR1"


def test_report_over_a_partial_manifest(results, clean, tmp_path, capsys):
    path = store.experiment_dir(results, "set1") / store.MANIFEST
    man = json.loads(path.read_text())
    whole = dict(man["tasks"])
    man["tasks"] = {k: v for k, v in whole.items() if not k.startswith("c50__sins") and k != "c15__random__r001"}
    path.write_text(json.dumps(man))
    r = invoke("report", "--experiment", "set1", f"results_dir={results}", f"reports_dir={tmp_path / 'rep'}")
    assert r.exit_code == 0, (r.output[-2000:], r.exception)
    assert r.stderr.strip().splitlines() == [
        "warning: set1: 3 of 20 tasks missing (c15__random__r001, c50__sins-mc10-ms10-ci4__r000, "
        "c50__sins-mc10-ms10-ci4__r001); the report shows what is there"]
    tasks = pd.read_csv(tmp_path / "rep" / "set1" / "tables" / "tasks_set1.csv")
    assert len(tasks) == 17
    man["tasks"] = {}
    path.write_text(json.dumps(man))
    assert_one_line_error(invoke("report", "--experiment", "set1", f"results_dir={results}",
                                 f"reports_dir={tmp_path / 'rep2'}"), "no usable results")
    capsys.readouterr()
    s = _run(results)
    assert (s.ran, s.skipped) == (20, 0)
    pd.testing.assert_frame_equal(_metrics(results), _metrics(clean))
