"""File stamps (D89): a resumed stage trusts a results file its stage wrote and nothing touched since
(same size, mtime, ctime and inode as recorded in ``_stamps.json``) without reading its bytes; any
other file is hashed as before, and one that does not match its manifest is quarantined and rerun."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import pytest

from helpers import CRASH_GRID
from sins_cli.run import store
from sins_cli.run.stages import run_stage

GRID = CRASH_GRID + ["executor=serial", "worlds=10"]


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    results = tmp_path_factory.mktemp("stamps") / "results"
    run_stage("set1", GRID + [f"results_dir={results}"], quiet=True)
    return results


def _copy(ran, tmp_path) -> Path:
    """A copy of the run's results whose files keep their stamps' meaning: the stamps are re-taken of the
    copies (a copy is another file: new inode and ctime), as the stage would have written them."""
    results = tmp_path / "results"
    shutil.copytree(ran, results)
    path = store.experiment_dir(results, "set1") / store.STAMPS
    stamps = json.loads(path.read_text())
    path.write_text(json.dumps({rel: [v[0], *store.stamp(results / rel)] for rel, v in stamps.items()}))
    return results


def _reads(monkeypatch) -> list:
    """The results files whose bytes a check reads."""
    seen = []
    real = Path.read_bytes

    def read_bytes(self):
        if self.suffix == ".parquet":
            seen.append(self.name)
        return real(self)

    monkeypatch.setattr(Path, "read_bytes", read_bytes)
    return seen


def test_a_stage_records_a_stamp_of_every_file_its_manifest_lists(ran):
    man = store.load_manifest(ran, "set1", drop_missing=False)
    stamps = store.load_stamps(ran, "set1")
    listed = {rel: rec for e in man["tasks"].values() for _k, rel, rec in store.entry_files("set1", e)}
    assert len(listed) > 20  # metrics, traces and case libraries
    assert set(stamps) == set(listed)
    for rel, rec in listed.items():
        assert stamps[rel][0] == rec["sha256"] == store.digest((ran / rel).read_bytes())
        assert stamps[rel][1:] == store.stamp(ran / rel)


def test_a_rerun_with_nothing_to_do_reads_no_results_file(ran, tmp_path, monkeypatch):
    results = _copy(ran, tmp_path)
    seen = _reads(monkeypatch)
    summary = run_stage("set1", GRID + [f"results_dir={results}"], quiet=True)
    assert summary.ran == 0 and summary.skipped == 20
    assert seen == []


def test_without_stamps_every_file_is_hashed_and_nothing_reruns(ran, tmp_path, monkeypatch):
    results = _copy(ran, tmp_path)
    (store.experiment_dir(results, "set1") / store.STAMPS).unlink()
    seen = _reads(monkeypatch)
    summary = run_stage("set1", GRID + [f"results_dir={results}"], quiet=True)
    assert summary.ran == 0
    listed = sum(len(store.entry_files("set1", e)) for e in
                 store.load_manifest(results, "set1", drop_missing=False)["tasks"].values())
    assert len(seen) == listed


def test_a_file_changed_in_place_is_hashed_caught_and_rerun(ran, tmp_path, capsys):
    """The same size, other bytes: its ctime moved, so its stamp no longer holds and the digest decides.
    (A change within the file system's timestamp granularity of the write itself, a few ms, would keep
    the stamp: D89 says so; the report's reads hash every file whatever its stamp.)"""
    results = _copy(ran, tmp_path)
    man = store.load_manifest(results, "set1", drop_missing=False)
    task, entry = sorted(man["tasks"].items())[3]
    path = results / f"metrics/experiment=set1/{entry['file']}"
    time.sleep(0.05)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    summary = run_stage("set1", GRID + [f"results_dir={results}"], quiet=True)
    assert summary.ran == 1
    assert "sha256 differs" in capsys.readouterr().err
    assert (results / store.QUARANTINE / f"metrics/experiment=set1/{entry['file']}").is_file()


def test_a_stamp_that_lies_is_not_trusted_over_the_digest(ran, tmp_path, monkeypatch):
    """A stamps file whose digest is not the manifest's: every file is hashed, and they verify."""
    results = _copy(ran, tmp_path)
    path = store.experiment_dir(results, "set1") / store.STAMPS
    stamps = json.loads(path.read_text())
    path.write_text(json.dumps({rel: ["0" * 64, *v[1:]] for rel, v in stamps.items()}))
    seen = _reads(monkeypatch)
    summary = run_stage("set1", GRID + [f"results_dir={results}"], quiet=True)
    assert summary.ran == 0 and len(seen) == len(stamps)


def test_a_checkout_is_dirty_when_its_code_changed_not_when_only_its_generated_reports_did(tmp_path):
    import subprocess

    from sins_cli.run.store import git_info

    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    git("init", "-q")
    (tmp_path / "reports").mkdir()
    (tmp_path / "reports" / "report.md").write_text("a\n")
    (tmp_path / "code.py").write_text("a = 1\n")
    git("add", "-A")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "x")
    assert git_info(tmp_path)["dirty"] is False
    (tmp_path / "reports" / "report.md").write_text("b\n")  # a run redrew its report
    assert git_info(tmp_path)["dirty"] is False
    (tmp_path / "code.py").write_text("a = 2\n")
    info = git_info(tmp_path)
    assert info["dirty"] is True and len(info["commit"]) == 40
