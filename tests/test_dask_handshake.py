"""A dask address must complete dask's handshake within executor.timeout, before anything is
created: a port that answers but is no scheduler is one line, not a hang."""

from __future__ import annotations

import socket
import threading
import time

import pytest
from typer.testing import CliRunner

from sins_cli.cli import app
from sins_cli.run.executors import ExecutorError
from sins_cli.run.plan import check_dask_handshake

from helpers import LINE, quick


@pytest.fixture
def silent_listener():
    """A TCP port that accepts connections, reads whatever comes and never answers."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    stop = threading.Event()
    conns = []

    def serve():
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                conn, _ = server.accept()
                conns.append(conn)
            except OSError:
                continue

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    stop.set()
    t.join()
    for c in conns:
        c.close()
    server.close()


def test_a_listener_that_is_no_scheduler_is_one_line_and_creates_nothing(tmp_path, silent_listener):
    results = tmp_path / "results"
    t0 = time.perf_counter()
    res = CliRunner().invoke(app, ["run", *quick("static15", replications=None, max_steps=None, executor="dask", quiet=False),
                                   f"executor.address={silent_listener}", "executor.timeout=1",
                                   f"results_dir={results}", f"reports_dir={tmp_path / 'reports'}"])
    assert res.exit_code == 2
    line = res.output.strip().splitlines()[-1]
    assert LINE.match(line) and line.startswith("error: executor.address:") and "handshake" in line
    assert time.perf_counter() - t0 < 60
    assert not results.exists() and not (tmp_path / "reports").exists()


def test_a_real_scheduler_completes_the_handshake():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp", dashboard_address=None) as cluster:
        check_dask_handshake(cluster.scheduler_address, 20.0)
    with pytest.raises(ExecutorError, match="handshake"):
        check_dask_handshake("tcp://127.0.0.1:1", 2.0)  # nothing listens on port 1
