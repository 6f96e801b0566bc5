"""Every file the project writes goes through one atomic writer: a reader never sees a partial
report, figure or table, and a full disk gives one line naming the file."""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from sins_cli.model import files  # noqa: E402

from helpers import LINE, SINS  # noqa: E402

GRID = ["experiment=set1", "worlds=20", "replications=2", "executor=serial", "quiet=true"]


def test_a_failed_write_names_the_file_keeps_the_old_one_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "report.md"
    files.write_text(target, "old\n")

    def full(tmp):
        Path(tmp).write_text("partial")
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OSError) as info:
        files.atomic_write_bytes(target, full)
    assert info.value.filename == str(target) and info.value.errno == errno.ENOSPC
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.md"]


def test_figures_are_written_whole_in_the_format_of_their_name(tmp_path):
    for name in ("f.png", "f.svg", "f.pdf"):
        fig, ax = plt.subplots()
        ax.plot([0, 1], [1, 0])
        files.save_figure_file(fig, tmp_path / name)
        plt.close(fig)
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"
    assert b"<svg" in (tmp_path / "f.svg").read_bytes()[:400]
    assert (tmp_path / "f.pdf").read_bytes()[:4] == b"%PDF"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.pdf", "f.png", "f.svg"]


@pytest.fixture
def tiny_disk(tmp_path):
    """A 1 MB tmpfs (skipped where mounting is not permitted)."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root")
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("mounting a tmpfs is not permitted here")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


@pytest.mark.slow
def test_a_full_disk_leaves_no_partial_report_and_names_the_file(tmp_path, tiny_disk):
    results = tmp_path / "results"
    full = subprocess.run([str(SINS), "run", *GRID, f"results_dir={results}", f"reports_dir={tmp_path / 'good'}"],
                          capture_output=True, text=True, timeout=600)
    assert full.returncode == 0, full.stderr
    res = subprocess.run([str(SINS), "report", "--experiment", "set1", f"results_dir={results}",
                          f"reports_dir={tiny_disk}"], capture_output=True, text=True, timeout=600)
    assert res.returncode == 2, res.stdout + res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and LINE.match(lines[0]) and "No space left on device" in lines[0]
    named = lines[0].split(": ")[1]
    assert named.startswith(str(tiny_disk)), lines[0]
    written = [p for p in tiny_disk.rglob("*") if p.is_file()]
    assert written, "the disk filled before the first file"
    for p in written:  # every file there is whole: the same bytes as the report on a roomy disk
        assert not p.name.startswith("."), f"temporary left behind: {p}"
        assert p.read_bytes() == (tmp_path / "good" / p.relative_to(tiny_disk)).read_bytes(), p
