"""Hostile inputs: a sweep whose names collide, devices, FIFOs and sparse giants as world files,
16-bit and malformed maps, two maps for one world file, a full disk under an animation, names and
paths too long for the file system, files a manifest no longer lists, and Ctrl-C twice.

Each is one line naming the problem and exit 2 (130 for the interrupt), before anything is
written, and nothing finished is lost. The slow ones (a tmpfs, two runs, a pool of workers) are
marked ``slow``. Hostile user code (packages, policies, controllers, a worker that dies) is tried in
tests/test_hostile_code.py."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from helpers import LINE, SINS, quick
from sins_cli.cli import app

SMALL = quick("static15", replications=None, max_steps=200)


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def one_line(result, code: int = 2) -> str:
    """Exit ``code``, exactly one line on stderr of the form 'error: <key>: <what>', no traceback."""
    assert result.exit_code == code, (result.exit_code, result.output, result.exception)
    assert "Traceback" not in result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and LINE.match(lines[0]), lines
    return lines[0]


def world_file(path: Path, seed: int = 1) -> Path:
    from sins_cli.model.simulate import world_at
    from sins_cli.model.world import save_world

    from helpers import settings_for

    save_world(world_at(settings_for("static15"), "single", "c15", 0, seed, 0.15)[1], path)
    return path


def where(tmp_path) -> list[str]:
    return [f"results_dir={tmp_path / 'res'}", f"reports_dir={tmp_path / 'rep'}"]


def test_sweep_values_that_give_one_name_are_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "w1").mkdir()
    world_file(tmp_path / "w1" / "x.json", 1)
    world_file(tmp_path / "w1-x.json", 2)
    line = one_line(invoke("run", "-m", *SMALL, "world.file=w1/x.json,w1-x.json", *where(tmp_path)))
    assert line.startswith("error: world.file: ") and "'w1/x.json'" in line and "'w1-x.json'" in line
    assert not (tmp_path / "res").exists()


@pytest.mark.parametrize("how", ["world.file", "suite list"])
def test_a_device_is_not_read_as_a_world(tmp_path, how):
    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero here")
    listed = tmp_path / "list.txt"
    listed.write_text("/dev/zero\n")
    setting = "world.file=/dev/zero" if how == "world.file" else f"world.suite={listed}"
    line = one_line(invoke("run", *SMALL, setting, *where(tmp_path)))
    assert "character device" in line and "regular file" in line
    assert not (tmp_path / "res").exists()


def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "w.json"
    os.mkfifo(fifo)
    old = signal.signal(signal.SIGALRM, lambda *a: pytest.fail("the FIFO's open blocked"))
    signal.alarm(20)
    try:
        line = one_line(invoke("run", *SMALL, f"world.file={fifo}", *where(tmp_path)))
        assert "FIFO" in line
        line = one_line(invoke("world", "show", "--file", fifo))
        assert "FIFO" in line
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def test_a_sparse_giant_in_a_suite_is_refused_before_it_is_read(tmp_path):
    import resource

    suite = tmp_path / "s"
    suite.mkdir()
    world_file(suite / "a.json")
    with open(suite / "b.json", "wb") as fh:
        fh.truncate(2 ** 30)  # 1 GB, sparse: nothing on the disk
    t0 = time.perf_counter()
    peak0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    line = one_line(invoke("run", *SMALL, f"world.suite={suite}", *where(tmp_path)))
    assert "b.json" in line and "more than" in line
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - peak0 < 200_000  # kB: never read
    assert time.perf_counter() - t0 < 10


def _map(tmp_path: Path, name: str, image: bytes, origin: str = "[0.0, 0.0, 0.0]", goal=(18.0, 10.0)) -> Path:
    (tmp_path / f"{name}.pgm").write_bytes(image)
    path = tmp_path / f"{name}.yaml"
    path.write_text(f"image: {name}.pgm\nresolution: 0.5\norigin: {origin}\noccupied_thresh: 0.65\n"
                    f"negate: 0\nstart: [2.0, 10.0]\ngoal: [{goal[0]}, {goal[1]}]\n")
    return path


def _pgm(maxval: int, free: int, wall: int) -> bytes:
    a = np.full((40, 40), free, dtype=">u2" if maxval > 255 else "u1")
    a[:, 18:22] = wall
    return f"P5\n40 40\n{maxval}\n".encode() + a.tobytes()


def test_a_16_bit_map_is_scaled_by_its_maxval(tmp_path):
    from sins_cli.model.importers import import_maps

    m16 = _map(tmp_path, "m16", _pgm(65535, 65535, 20000))  # (65535 - 20000) / 65535 = 0.695: occupied
    m8 = _map(tmp_path, "m8", _pgm(255, 254, 78))           # the same map in 8 bits
    [(_, w16)] = import_maps(m16, tmp_path / "m16.json")
    [(_, w8)] = import_maps(m8, tmp_path / "m8.json")
    assert len(w16.obs_x) == len(w8.obs_x) > 0
    np.testing.assert_array_equal(w16.obs_x, w8.obs_x)


@pytest.mark.parametrize("yaw", ["abc", "[1]", "{a: 1}", "true"])
def test_a_yaw_that_is_not_a_number_is_one_line(tmp_path, yaw):
    path = _map(tmp_path, "m", _pgm(255, 254, 0), origin=f"[0.0, 0.0, {yaw}]")
    line = one_line(invoke("world", "import", path, "--out", tmp_path / "m.json"))
    assert "origin yaw must be a number" in line
    assert not (tmp_path / "m.json").exists()


def test_two_maps_for_one_world_file_are_refused_before_writing(tmp_path):
    maps = tmp_path / "maps"
    maps.mkdir()
    _map(maps, "a", _pgm(255, 254, 0))
    (maps / "a.yml").write_text((maps / "a.yaml").read_text().replace("18.0", "6.0"))
    line = one_line(invoke("world", "import", maps, "--out", tmp_path / "out"))
    assert "a.yaml" in line and "a.yml" in line
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
@pytest.mark.parametrize("ext", ["html", "gif"])
def test_replay_onto_a_full_disk_leaves_nothing(tmp_path, ext):
    mnt = tmp_path / "tm"
    mnt.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root")
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=100k", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("mounting a tmpfs is not permitted here")
    try:
        world = world_file(tmp_path / "w.json")
        out = mnt / f"run.{ext}"
        line = one_line(invoke("world", "replay", "--file", world, "--out", out))
        assert str(out) in line and "No space left" in line
        assert list(mnt.iterdir()) == []
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


@pytest.mark.parametrize("what", ["label", "results_dir"])
def test_names_and_paths_too_long_are_refused_before_the_run(tmp_path, what):
    res = tmp_path / "res"
    if what == "label":
        label, system = "s" * 200, "b" * 60
        extra = [f"+experiment.sequences.{label}=[{{clutter:0.15,worlds:2}}]",
                 f"+systems.{system}={{kind:static,obstacle_gain:1.0,goal_gain:1.0,noise_gain:0.1,noise_persistence:2}}",
                 f"system.name={system}"]
    else:
        res = tmp_path.joinpath(*["d" * 200] * 20)
        extra = []
    line = one_line(invoke("run", *SMALL, *extra, f"results_dir={res}", f"reports_dir={tmp_path / 'rep'}"))
    assert ("results_dir" in line) == (what == "results_dir") and "the file system allows" in line
    assert not (tmp_path / "res").exists() and not (tmp_path / ("d" * 200)).exists()


@pytest.mark.slow
def test_files_a_manifest_drops_leave_the_dataset(tmp_path):
    import pandas as pd

    res = tmp_path / "res"
    common = ["run", *SMALL, "worlds=5", f"results_dir={res}", f"reports_dir={tmp_path / 'rep'}"]
    assert invoke(*common, "replications=2").exit_code == 0
    assert invoke(*common, "replications=1", "systems.static15.goal_gain=1.5").exit_code == 0
    manifest = json.loads((res / "metrics" / "experiment=single" / "_manifest.json").read_text())
    df = pd.read_parquet(res / "metrics")  # the README's plain reading
    assert sorted(df.config_hash.unique()) == sorted({e["config_hash"] for e in manifest["tasks"].values()})
    assert len(df.config_hash.unique()) == 1
    assert [p.name.rsplit("__", 1)[1] for p in (res / ".stale" / "metrics").rglob("*.parquet")] == ["r001.parquet"]


@pytest.mark.slow
def test_ctrl_c_twice_with_local_workers_exits_at_once(tmp_path):
    launch = ("import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); os.setsid(); "
              "os.execvp(sys.argv[1], sys.argv[1:])")
    proc = subprocess.Popen([sys.executable, "-c", launch, str(SINS), "run", "experiment=single", "system=sins",
                             "replications=4", "worlds=100000", "executor=local", "executor.workers=2",
                             f"results_dir={tmp_path / 'r'}", f"reports_dir={tmp_path / 'p'}", "quiet=true"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        def group() -> list[int]:
            out = subprocess.run(["ps", "-eo", "pid=,pgid=,stat=,args="], capture_output=True, text=True).stdout
            # a zombie (an orphan its new parent has not reaped yet) runs nothing: not left behind
            return [f for f in out.splitlines() if f.split()[1] == str(proc.pid) and not f.split()[2].startswith("Z")]

        t0 = time.perf_counter()
        while len(group()) < 3 and time.perf_counter() - t0 < 60:  # sins and its two workers
            time.sleep(0.5)
        time.sleep(3)  # the workers are running tasks
        os.killpg(proc.pid, signal.SIGINT)
        time.sleep(0.1)
        os.killpg(proc.pid, signal.SIGINT)
        t1 = time.perf_counter()
        _out, err = proc.communicate(timeout=30)
        assert time.perf_counter() - t1 < 10
        assert proc.returncode == 130 and err.strip().splitlines()[-1].startswith("interrupted:"), err
        assert "Traceback" not in err
        t2 = time.perf_counter()
        while group() and time.perf_counter() - t2 < 5:
            time.sleep(0.2)
        assert group() == []
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        for line in group() if proc.poll() is not None else []:
            os.kill(int(line.split()[0]), signal.SIGKILL)
