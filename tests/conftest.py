"""Shared fixtures: configs composed the way the CLI composes them, shrunk to quick runs (helpers
are in tests/helpers.py; nothing imports this file)."""

import copy
import socket

import pytest


@pytest.fixture(scope="session")
def cfg_global():
    """The quick config (helpers.QUICK), composed and checked once per session; do not change it (use ``cfg``)."""
    from helpers import QUICK
    from sins_cli.config import compose_config

    return compose_config(QUICK)


@pytest.fixture
def cfg(cfg_global, tmp_path):
    """A copy of the quick config for one test, writing its results and reports under tmp_path."""
    cfg = copy.deepcopy(cfg_global)
    cfg.results_dir = str(tmp_path / "results")
    cfg.reports_dir = str(tmp_path / "reports")
    return cfg


@pytest.fixture
def no_run(monkeypatch, tmp_path):
    """The CLI checks its inputs but runs nothing (a stage raises Ran) and reaches no Dask scheduler;
    the current directory is tmp_path, which is returned."""
    import sins_cli.run.stages
    from helpers import Ran

    def ran(*a, **k):
        raise Ran()

    def refused(*a, **k):
        raise ConnectionRefusedError(111, "Connection refused")

    monkeypatch.setattr(sins_cli.run.stages, "run_stage", ran)
    monkeypatch.setattr(socket, "create_connection", refused)
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted run of the crash grid (in-process, serial), once per module that asks: the
    interrupted runs of that module are compared with it."""
    from helpers import resume_set1

    results = tmp_path_factory.mktemp("reference") / "results"
    resume_set1(results)
    return results


# --- the inputs the reliability tests tried, in pytest's terminal summary (also under xdist) ------------
# (helpers is imported inside the hooks and fixtures, so that a broken import fails only the tests
# that need it, not the collection of every file)

def pytest_sessionfinish(session):
    from helpers import TRIED

    if hasattr(session.config, "workeroutput"):  # an xdist worker: hand the tally to the controller
        session.config.workeroutput["sins_tried"] = TRIED.to_data()


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error):
    from helpers import TRIED

    data = getattr(node, "workeroutput", {}).get("sins_tried")
    if data:
        TRIED.merge(data)


def pytest_terminal_summary(terminalreporter):
    from helpers import TRIED

    lines = TRIED.summary_lines()
    if lines:
        terminalreporter.section("reliability: inputs tried")
        for line in lines:
            terminalreporter.write_line(line)
