"""Helpers the tests share: configs composed the way the CLI composes them, small histories and
libraries, good world files and case libraries to corrupt, the CLI in-process and in a subprocess.
Each helper imports the project itself: conftest's hooks import this module in every run."""

from __future__ import annotations

import re
import sys
from collections import Counter
from pathlib import Path

import numpy as np

# a user's mistake costs one line: "error: <key or file>: <what is wrong>"
LINE = re.compile(r"^error: \S.*?: .+$")
# the installed entry point, for runs in a subprocess (signals reach it as they reach a shell's)
SINS = Path(sys.executable).parent / "sins"


def quick(system: str | None = "sins", *, worlds: int = 2, replications: int | None = 1, max_steps: int | None = 300,
          executor: str | None = "serial", quiet: bool = True) -> list[str]:
    """The quick-run overrides: one system on one short sequence of ``experiment=single``, seconds
    rather than hours. A variant names its system, step limit or executor; None leaves that key to
    the config (as a test that never set it), quiet=False leaves the progress lines on."""
    out = ["experiment=single"] + ([f"system={system}"] if system is not None else []) + [f"worlds={worlds}"]
    out += [f"replications={replications}"] if replications is not None else []
    out += [f"max_steps={max_steps}"] if max_steps is not None else []
    out += [f"executor={executor}"] if executor is not None else []
    return out + (["quiet=true"] if quiet else [])


# the quick run itself (the fixtures' cfg): SINS on 2 worlds of at most 300 steps, serial, quiet
QUICK = quick()


def settings_for(system: str, *extra: str) -> dict:
    from sins_cli.config import compose_config, settings_of

    return settings_of(compose_config(["experiment=single", f"system={system}", *extra]))


def make_history(E, capacity=None):
    """A circular history buffer holding E (E[0] newest), as perception keeps it."""
    E = np.asarray(E, dtype=float)
    cap = capacity or max(1, len(E))
    hist = np.zeros((cap, 8))
    meta = np.array([len(E) - 1 if len(E) else cap - 1, len(E)], dtype=np.int64)
    for i, row in enumerate(E):
        hist[(meta[0] - i) % cap] = row
    return hist, meta


def make_library(cases_list, max_cases=None, max_size=None):
    from sins_cli.model.library import new_library

    mc = max_cases or max(1, len(cases_list))
    ms = max_size or max([len(c) for c in cases_list] + [1])
    lib = new_library(mc, ms)
    for n, c in enumerate(cases_list):
        c = np.asarray(c, dtype=float)
        lib.cases[n, : len(c)] = c
        lib.lengths[n] = len(c)
    lib.meta[0] = len(cases_list)
    return lib



def random_values(rng, coarse: bool):
    """values(shape): uniform in [0, 1], or rounded to quarters with ``coarse`` (so that ties are common)."""
    def values(shape):
        v = rng.uniform(size=shape)
        return np.round(v * 4) / 4 if coarse else v
    return values


def random_library(rng, values, max_cases: int, max_size: int):
    """A library partly filled (0 to max_cases cases) with cases of random lengths and ``values``."""
    n0 = int(rng.integers(0, max_cases + 1))
    return make_library([values((rng.integers(1, max_size + 1), 8)) for _ in range(n0)], max_cases=max_cases,
                        max_size=max_size)


def push_association(hist, meta, row) -> None:
    """The next interval's E(0): the circular history one row on, as ``perceive`` moves it."""
    cap = hist.shape[0]
    meta[0] = (meta[0] + 1) % cap
    meta[1] = min(meta[1] + 1, cap)
    hist[meta[0]] = row

# --- the CLI, in-process ---------------------------------------------------------------------------

def invoke(*args):
    from typer.testing import CliRunner

    from sins_cli.cli import app

    return CliRunner().invoke(app, [str(a) for a in args])


def assert_one_line_error(result, contains: str | None = None) -> str:
    """Exit 2, no traceback, and exactly one line 'error: <key>: ...' on stderr (returned)."""
    assert result.exit_code == 2, (result.exit_code, result.output[-2000:], result.exception)
    assert "Traceback" not in result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and LINE.match(lines[0]), lines
    if contains is not None:
        assert contains in lines[0], lines[0]
    return lines[0]


class Ran(Exception):
    """Raised instead of running a stage (the ``no_run`` fixture): the inputs were accepted."""


def check(kind: str, result, results_dir: Path | None = None) -> None:
    """The outcome of one random input: accepted, or exactly one line 'error: <key>: ...' and exit 2
    (and then nothing written to results_dir); tallied by kind for the terminal summary."""
    if isinstance(result.exception, Ran) or (result.exit_code == 0 and result.exception is None):
        TRIED.record(kind, "accepted")
        return
    if result.exit_code == 2 and not result.stderr.strip() and "Usage" in result.stdout:
        TRIED.record(kind, "help shown")  # a command group given no command prints its help
        return
    assert "Traceback" not in result.output, result.output[-3000:]
    assert result.exit_code == 2, (kind, result.exit_code, repr(result.exception), result.output[-3000:])
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and LINE.match(lines[0]), (kind, lines)
    if results_dir is not None:
        assert not results_dir.exists()
    TRIED.record(kind, "rejected")


def run_config(cfg):
    """Run (or resume) the stage of a composed experiment=single config, as ``sins run`` would."""
    from sins_cli.run.stages import run_planned
    from sins_cli.run.tasks import plan_tasks

    return run_planned(cfg, plan_tasks(cfg, []), quiet=True)


# --- good inputs, to corrupt ------------------------------------------------------------------------

def good_world() -> dict:
    """A valid world file: three obstacles, one of them reaching past the world's corner."""
    return {"format": "sins-world", "version": 1, "width": 50.0, "height": 50.0, "start": [5.0, 5.0],
            "goal": [45.0, 45.0], "obstacles": [[25.0, 25.0, 5.0], [10.0, 30.0, 3.0], [49.0, 1.0, 4.0]],
            "clutter": 0.15, "achieved_clutter": 0.149, "seed": "s"}


DROP = object()


def world_with(**changes) -> dict:
    """good_world() with some keys changed (or removed: key=DROP)."""
    d = good_world()
    for k, v in changes.items():
        if v is DROP:
            del d[k]
        else:
            d[k] = v
    return d


def good_library(n_cases=3, max_cases=5, max_size=4, seed=0):
    """A valid case library of random cases, statistics and use counts."""
    from sins_cli.model.library import new_library

    rng = np.random.default_rng(seed)
    lib = new_library(max_cases, max_size)
    for n in range(n_cases):
        length = int(rng.integers(1, max_size + 1))
        lib.cases[n, :length] = rng.uniform(0, 1, (length, 8))
        lib.lengths[n] = length
        lib.stats[n] = rng.uniform(0, 1, 4)
        lib.used[n] = rng.integers(0, 9, 2)
    lib.meta[0] = n_cases
    return lib


# --- what the reliability tests tried, for pytest's terminal summary (tests/conftest.py) ---------------

class Tally:
    """Inputs tried by kind, their outcomes, and one line per interruption trial."""

    def __init__(self):
        self.counts: Counter = Counter()
        self.outcomes: Counter = Counter()
        self.log: list[str] = []

    def record(self, kind: str, outcome: str) -> None:
        self.counts[kind] += 1
        self.outcomes[(kind, outcome)] += 1

    def to_data(self) -> dict:
        """Plain lists, to travel from an xdist worker to the controller."""
        return {"counts": [[k, n] for k, n in self.counts.items()],
                "outcomes": [[k, o, n] for (k, o), n in self.outcomes.items()], "log": list(self.log)}

    def merge(self, data: dict) -> None:
        for k, n in data["counts"]:
            self.counts[k] += n
        for k, o, n in data["outcomes"]:
            self.outcomes[(k, o)] += n
        self.log.extend(data["log"])

    def summary_lines(self) -> list[str]:
        out = []
        for kind, n in sorted(self.counts.items()):
            rejected, accepted = self.outcomes[(kind, "rejected")], self.outcomes[(kind, "accepted")]
            helped = self.outcomes[(kind, "help shown")]
            out.append(f"{kind:<56} {n:>5}  (one-line error {rejected}, accepted {accepted}"
                       + (f", help shown {helped})" if helped else ")"))
        if self.counts:
            out.append(f"{'total':<56} {sum(self.counts.values()):>5}")
        return out + self.log


TRIED = Tally()


# --- crash safety: a small set1 run, started in a subprocess and interrupted ---------------------------

# set1's 20 tasks (2 sequences x 5 systems x 2 replications) of 40 worlds: long enough to be interrupted
CRASH_GRID = ["experiment=set1", "worlds=40", "replications=2", "quiet=true"]
METRIC_SORT = ["system", "point", "sequence", "replication", "world_index"]


def set1_metrics(results):
    """Every metric column of a set1 results directory except the wall time, in a fixed row order."""
    from sins_cli.run import store

    df = store.read_metrics(results, "set1")
    return df.drop(columns=["time_ms"]).sort_values(METRIC_SORT).reset_index(drop=True)


def start_sins_run(args, results):
    """``sins run ARGS`` in a subprocess, in its own process group (as a shell job is)."""
    import subprocess

    import signal

    # as a shell starts a job: SIGINT at its default, whatever this test process has it at (an ignored
    # signal stays ignored across exec, and the run would never see Ctrl-C)
    return subprocess.Popen([str(SINS), "run", *args, f"results_dir={results}",
                             f"reports_dir={results.parent / 'reports'}"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def tasks_done(results) -> int:
    """How many set1 tasks the manifest and its journal list as finished (a read that writes nothing)."""
    from sins_cli.run import store

    try:
        return len(store.load_manifest(results, "set1", clean=False)["tasks"])
    except (FileNotFoundError, store.StoreError):  # a manifest being replaced at this very moment
        return 0


def resume_set1(results):
    """Resume the crash grid in this process (serial): the stage ``sins run`` would run next."""
    from sins_cli.run.stages import run_stage

    return run_stage("set1", CRASH_GRID + ["executor=serial", f"results_dir={results}"], quiet=True)
