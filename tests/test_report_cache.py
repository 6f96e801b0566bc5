"""The report cache (D53): a report is rebuilt only when its inputs (the manifests, the files they
list, the settings, the code) or its outputs changed; ``overwrite=true`` always rebuilds.

A cheap stand-in builder (it reads the results as the real ones do and writes a report.md and a
figure) counts the builds; ``pipelines.report.run`` is called with it in place of the paper's."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

import sins_cli.report.paper as paper
from pipelines import report as report_stage
from sins_cli.analysis.estimators import DEFAULT_SETTINGS
from sins_cli.report import cache
from sins_cli.report.results import load_results
from sins_cli.run import store
from sins_cli.run.stages import run_stage

GRID = ["experiment=set1", "worlds=10", "replications=2", "executor=serial", "quiet=true", "trace.worlds=[3]"]
SINS = "system=sins/c50__sins-mc10-ms10-ci4__r001.parquet"


@pytest.fixture(scope="module")
def clean(tmp_path_factory) -> Path:
    results = tmp_path_factory.mktemp("clean") / "results"
    assert run_stage("set1", GRID + [f"results_dir={results}"], quiet=True).ran == 20
    return results


@pytest.fixture
def results(clean, tmp_path) -> Path:
    out = tmp_path / "results"
    shutil.copytree(clean, out)
    return out


class Builder:
    """Counts its builds; writes report.md (a row count per experiment) and figures/f.png."""

    def __init__(self):
        self.calls = 0

    def __call__(self, results_dir, experiments, name, reports_dir="reports", interval="auto", *,
                 settings=DEFAULT_SETTINGS, formats=("png",)) -> Path:
        self.calls += 1
        res = load_results(results_dir, experiments)
        out = Path(reports_dir) / name
        (out / "figures").mkdir(parents=True, exist_ok=True)
        (out / "figures" / "f.png").write_bytes(b"png")
        lines = [f"{e}: {len(res.frames[e])} rows" for e in res.present()] + [f"formats {','.join(formats)}",
                                                                            f"ratio over {settings.ratio_over}"]
        (out / "report.md").write_text("\n".join(lines) + "\n")
        return out / "report.md"


@pytest.fixture
def builder(monkeypatch) -> Builder:
    b = Builder()
    monkeypatch.setattr(paper, "build_report", b)
    return b


def _report(results: Path, reports: Path, *extra: str) -> Path:
    return Path(report_stage.run([f"results_dir={results}", f"reports_dir={reports}", *extra],
                                 experiments=["set1"], name="paper"))


def test_unchanged_inputs_rebuild_nothing(results, tmp_path, builder):
    md = _report(results, tmp_path / "reports")
    stamp = md.stat().st_mtime_ns
    assert builder.calls == 1 and md.read_text().startswith("set1: 200 rows")
    assert _report(results, tmp_path / "reports") == md
    assert builder.calls == 1 and md.stat().st_mtime_ns == stamp  # not rewritten
    assert _report(results, tmp_path / "reports", "overwrite=true") == md
    assert builder.calls == 2  # overwrite=true rebuilds


def test_a_changed_result_file_rebuilds(results, tmp_path, builder, capsys):
    _report(results, tmp_path / "reports")
    path = results / "metrics" / "experiment=set1" / SINS
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    md = _report(results, tmp_path / "reports")
    assert builder.calls == 2 and md.read_text().startswith("set1: 190 rows")  # the build left it out
    assert "does not match the manifest" in capsys.readouterr().err
    _report(results, tmp_path / "reports")
    assert builder.calls == 3  # a store with a missing file is never served from the cache


def test_a_changed_manifest_rebuilds(results, tmp_path, builder):
    _report(results, tmp_path / "reports")
    path = store.experiment_dir(results, "set1") / store.MANIFEST
    manifest = json.loads(path.read_text())
    manifest["provenance"]["created"] = "2030-01-01T00:00:00+00:00"
    path.write_text(json.dumps(manifest))
    _report(results, tmp_path / "reports")
    assert builder.calls == 2


def test_the_ratio_setting_rebuilds(results, tmp_path, builder):
    md = _report(results, tmp_path / "reports")
    md = _report(results, tmp_path / "reports", "estimators.ratio_over=solved")
    assert builder.calls == 2 and md.read_text().endswith("ratio over solved\n")
    _report(results, tmp_path / "reports", "estimators.ratio_over=solved")
    assert builder.calls == 2
    _report(results, tmp_path / "reports")
    assert builder.calls == 3


def test_a_change_of_figure_formats_redraws(results, tmp_path, builder):
    _report(results, tmp_path / "reports")
    md = _report(results, tmp_path / "reports", "report.formats=[png,svg]")
    assert builder.calls == 2 and "formats png,svg\n" in md.read_text()
    _report(results, tmp_path / "reports", "report.formats=[png,svg]")
    assert builder.calls == 2
    md = _report(results, tmp_path / "reports")
    assert builder.calls == 3 and "formats png\n" in md.read_text()


def test_an_entry_in_the_manifests_journal_rebuilds(results, tmp_path, builder):
    from sins_cli.run import journal

    _report(results, tmp_path / "reports")
    root = store.experiment_dir(results, "set1")
    manifest = json.loads((root / store.MANIFEST).read_text())
    task = "c50__sins-mc10-ms10-ci4__r001"
    journal.append(root, task, {**manifest["tasks"][task], "wall_s": 99.0})  # a rerun, not yet in the manifest
    _report(results, tmp_path / "reports")
    assert builder.calls == 2

@pytest.mark.parametrize("damage", ["edit", "delete"])
def test_a_changed_output_rebuilds(results, tmp_path, builder, damage):
    md = _report(results, tmp_path / "reports")
    figure = md.parent / "figures" / "f.png"
    if damage == "edit":
        figure.write_bytes(b"edited")
    else:
        figure.unlink()
    _report(results, tmp_path / "reports")
    assert builder.calls == 2 and figure.read_bytes() == b"png"
    _report(results, tmp_path / "reports")
    assert builder.calls == 2


def test_another_reports_dir_is_its_own_report(results, tmp_path, builder):
    _report(results, tmp_path / "a")
    _report(results, tmp_path / "b")
    assert builder.calls == 2 and (tmp_path / "b" / "paper" / "report.md").is_file()
    _report(results, tmp_path / "a")
    _report(results, tmp_path / "b")
    assert builder.calls == 2


def test_changed_code_rebuilds(results, tmp_path, builder):
    _report(results, tmp_path / "reports")
    record_path = cache.record_path(results, "paper", tmp_path / "reports")
    record = json.loads(record_path.read_text())
    assert "sins_cli/report/cache.py" in record["code"] and "sins_cli/report/templates/paper_intro.md" in record["code"]
    record["code"]["sins_cli/report/cache.py"] = "0" * 64  # as if the file had been edited since
    record_path.write_text(json.dumps(record))
    _report(results, tmp_path / "reports")
    assert builder.calls == 2


def test_a_hit_repeats_the_missing_tasks_warning(results, tmp_path, builder, capsys):
    path = store.experiment_dir(results, "set1") / store.MANIFEST
    manifest = json.loads(path.read_text())
    del manifest["tasks"]["c50__sins-mc10-ms10-ci4__r001"]
    path.write_text(json.dumps(manifest))
    _report(results, tmp_path / "reports")
    first = capsys.readouterr().err
    assert "warning: set1: 1 of 20 tasks missing (c50__sins-mc10-ms10-ci4__r001)" in first
    _report(results, tmp_path / "reports")
    assert builder.calls == 1 and capsys.readouterr().err == first


def test_a_failed_build_leaves_no_record(results, tmp_path, builder, monkeypatch):
    _report(results, tmp_path / "reports")
    record_path = cache.record_path(results, "paper", tmp_path / "reports")
    assert record_path.is_file()

    def broken(*args, **kwargs):
        raise RuntimeError("half-way")

    monkeypatch.setattr(paper, "build_report", broken)
    with pytest.raises(RuntimeError):
        _report(results, tmp_path / "reports", "overwrite=true")
    assert not record_path.exists()


# --- the figures' two workers (parallel.Pending) ---------------------------------------------------------

def _job(value, pids=False):
    import os

    return lambda: (value, os.getpid()) if pids else value


def test_the_workers_return_the_jobs_results_in_order():
    import os

    from sins_cli.report.parallel import Pending

    with Pending([_job(i, pids=True) for i in range(6)], weights=[1, 1, 1, 3, 3, 2]) as pending:
        got = pending.results()
    assert [v for v, _ in got] == list(range(6))
    assert os.getpid() not in {pid for _, pid in got}  # drawn by the forked workers
    with Pending([_job(i, pids=True) for i in range(3)], workers=1) as pending:
        assert pending.results() == [(i, os.getpid()) for i in range(3)]  # one worker: here, in order


def test_a_failing_job_fails_the_report():
    from sins_cli.report.parallel import Pending

    def broken():
        raise ValueError("no figure")

    with pytest.raises(ValueError, match="no figure"):
        with Pending([_job(1), broken, _job(2)]) as pending:
            pending.results()


def test_the_workers_die_with_the_report_process(tmp_path):
    import os
    import subprocess
    import sys
    import time

    code = ("import os, time\nfrom sins_cli.report.parallel import Pending\n"
            "p = Pending([lambda: time.sleep(60)] * 3)\n"
            "print(' '.join(str(c.pid) for c in p._pool._pool), flush=True)\n"
            "os.kill(os.getpid(), 9)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60).stdout
    pids = [int(p) for p in out.split()]
    assert len(pids) == 2

    def alive(pid):  # a zombie (dead, not yet reaped by whoever adopted it) counts as dead
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        stat = Path(f"/proc/{pid}/stat")
        return not (stat.is_file() and stat.read_text().rsplit(")", 1)[-1].split()[0] == "Z")

    deadline = time.monotonic() + 20
    while any(alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(alive(p) for p in pids)  # they would otherwise draw on, holding the results lock
