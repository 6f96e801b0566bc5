"""The manifest's journal: a finished task is never forgotten, even when the stage dies between two
rewrites of the manifest (D54)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

from sins_cli.run import journal, store

SMALL = ["experiment=single", "system=static15", "replications=6", "worlds=3", "executor=serial", "quiet=true"]


def test_replay_adds_complete_lines_and_skips_a_torn_one(tmp_path):
    journal.append(tmp_path, "a", {"config_hash": "1"})
    journal.append(tmp_path, "b", {"config_hash": "2"})
    journal.append(tmp_path, "a", {"config_hash": "3"})  # a later line wins
    with open(journal.journal_path(tmp_path), "ab") as fh:
        fh.write(b'{"task": "c", "entry": {"config_ha')  # killed during the append
    tasks: dict = {}
    assert journal.replay(tmp_path, tasks) == 3
    assert tasks == {"a": {"config_hash": "3"}, "b": {"config_hash": "2"}}


def test_a_rewrite_of_the_manifest_empties_the_journal(tmp_path):
    root = store.experiment_dir(tmp_path, "e")
    root.mkdir(parents=True)
    journal.append(root, "t", {"config_hash": "h"})
    assert "t" in store.load_manifest(tmp_path, "e", clean=False)["tasks"]
    store.save_manifest(tmp_path, "e", {"experiment": "e", "tasks": {}})
    assert not journal.journal_path(root).exists()
    assert store.load_manifest(tmp_path, "e")["tasks"] == {}


KILL_AFTER_THREE = textwrap.dedent("""
    import os, sys
    from sins_cli.run import stages
    stages.MANIFEST_INTERVAL_S = 1e9  # no rewrite after the first: every finished task is in the journal only
    n = {"done": 0}
    real = stages._Progress.advance
    def advance(self, worlds):
        real(self, worlds)
        n["done"] += 1
        if n["done"] == 3:
            os._exit(9)  # as SIGKILL: no clean-up, no final manifest
    stages._Progress.advance = advance
    stages.run_stage("single", sys.argv[1:], quiet=True)
""")


def test_a_stage_killed_between_rewrites_resumes_without_rerunning_what_it_finished(tmp_path):
    args = SMALL + [f"results_dir={tmp_path}"]
    res = subprocess.run([sys.executable, "-c", KILL_AFTER_THREE, *args], capture_output=True, text=True)
    assert res.returncode == 9, res.stderr[-2000:]
    root = store.experiment_dir(tmp_path, "single")
    assert journal.journal_path(root).is_file()
    on_disk = store.load_manifest(tmp_path, "single", clean=False)["tasks"]
    assert len(on_disk) == 3  # the journal's three, though the manifest itself lists none
    from sins_cli.run.stages import run_stage

    summary = run_stage("single", args, quiet=True)
    assert (summary.ran, summary.skipped) == (3, 3)
    assert not journal.journal_path(root).exists()
    assert len(store.load_manifest(tmp_path, "single")["tasks"]) == 6


def test_a_stage_with_nothing_to_run_leaves_its_manifest_as_it_was(tmp_path):
    from sins_cli.run.stages import run_stage

    args = SMALL + [f"results_dir={tmp_path}"]
    run_stage("single", args, quiet=True)
    path = store.experiment_dir(tmp_path, "single") / store.MANIFEST
    before = path.read_bytes()
    again = run_stage("single", args + ["quiet=false"], quiet=True)  # a setting outside the hash
    assert (again.ran, again.skipped) == (0, 6)
    assert path.read_bytes() == before  # provenance included: it says when the results were made
    fewer = run_stage("single", SMALL[:-3] + ["replications=5", "worlds=3", f"results_dir={tmp_path}"], quiet=True)
    assert fewer.ran == 0 and path.read_bytes() != before  # a changed plan is written down


def test_a_shared_composition_is_the_cached_one_and_a_plain_one_is_a_copy():
    from sins_cli.config import compose_config

    a = compose_config(["experiment=set1"], shared=True)
    assert compose_config(["experiment=set1"], shared=True) is a
    b = compose_config(["experiment=set1"])
    assert b is not a and b == a
