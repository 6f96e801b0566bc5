"""Impossible requests run and say so: a clutter the world generator cannot reach is run, warned
about once and recorded (``achieved_clutter`` beside the requested ``clutter``); a world whose goal
is sealed off ends at max_steps, unsolved, for every system.
"""

from __future__ import annotations

import json
import math

from helpers import invoke, quick
from sins_cli.run import store


def test_unreachable_clutter_runs_warns_and_records_achieved(tmp_path):
    results = tmp_path / "results"
    r = invoke("run", "experiment=single", "system=static15", "world.clutter=0.9",
               "world.clutter_definition=occupied_over_total", "world.allow_overlap=false",
               "world.max_attempts=2000", "worlds=3", "max_steps=100", "executor=serial", f"results_dir={results}")
    assert r.exit_code == 0, r.output
    warnings = [ln for ln in r.stderr.splitlines() if ln.startswith("warning:")]
    assert len(warnings) == 1 and "clutter 0.9" in warnings[0] and "achieved_clutter" in warnings[0]
    df = store.read_metrics(results, "single")
    assert len(df) == 3 and (df["clutter"] == 0.9).all()
    assert (df["achieved_clutter"] < 0.9).all() and (df["achieved_clutter"] > 0.3).all()
    # a reachable clutter gives no warning
    r = invoke("run", *quick("static15", replications=None, max_steps=50, quiet=False), "world.clutter=0.5",
               f"results_dir={tmp_path / 'r2'}")
    assert r.exit_code == 0 and "warning" not in r.stderr


def ring_world(n=14, ring=6.0, r=2.0) -> dict:
    """A world file whose goal is ringed by n obstacles of radius r at distance ring from it."""
    gx, gy = 38.0, 38.0
    obstacles = [[gx + ring * math.cos(2 * math.pi * k / n), gy + ring * math.sin(2 * math.pi * k / n), r]
                 for k in range(n)]
    return {"format": "sins-world", "version": 1, "width": 50.0, "height": 50.0, "start": [8.0, 8.0],
            "goal": [gx, gy], "obstacles": obstacles}


def test_enclosed_goal_ends_at_max_steps_unsolved(tmp_path):
    # neighbouring obstacles overlap (spacing 2 pi 6 / 14 = 2.7 < 2 r), so the goal is sealed off
    p = tmp_path / "ring.json"
    p.write_text(json.dumps(ring_world()))
    results = tmp_path / "results"
    for system in ("static15", "sins", "random"):
        r = invoke("run", "experiment=single", f"system={system}", f"world.file={p}", "worlds=3", "max_steps=300",
                   "executor=serial", "overwrite=true", f"results_dir={results}")
        assert r.exit_code == 0, r.output
        df = store.read_metrics(results, "single")
        assert len(df) == 3
        assert not df["solved"].any() and (df["steps"] == 300).all()
        assert r.stdout.count("0.00") >= 1  # percent solved 0
