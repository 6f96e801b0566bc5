"""Regenerate tests/data/reference_metrics.csv, the regression reference.

A REGRESSION REFERENCE, not an independent truth: the metric columns of a small seeded
grid as produced by the kernels before they were optimised. test_reference.py checks that
the current code still produces them exactly. Regenerate it only on a deliberate
behaviour change, and say so in the commit message:

    python tests/make_reference.py
"""

from pathlib import Path

import pandas as pd

from sins_cli.config import compose_config
from sins_cli.run.tasks import plan_tasks, run_task

# The reference was produced before the calibration fitted every static cell: pin the geometry, the
# parameter ranges and the static systems it was made with, so the reference keeps guarding the kernels
# whatever the calibrated defaults are.
PINNED = ["world.radius_min=3.0", "world.radius_max=8.0", "world.width=50.0", "world.height=50.0",
          "robot.safety_margin=0.3", "robot.sphere_of_influence=2.0", "robot.collision_distance=null",
          "params.obstacle_gain=[0.5,5.0]", "params.goal_gain=[0.1,2.0]", "params.noise_gain=[0.0,2.0]",
          "params.noise_persistence=[1.0,15.0]",
          "systems.static15.obstacle_gain=4.0", "systems.static15.goal_gain=2.0",
          "systems.static15.noise_gain=1.0", "systems.static15.noise_persistence=10",
          "systems.static50.obstacle_gain=4.0", "systems.static50.goal_gain=2.0",
          "systems.static50.noise_gain=1.5", "systems.static50.noise_persistence=15",
          "systems.staticH.obstacle_gain=4.0", "systems.staticH.goal_gain=0.3",
          "systems.staticH.noise_gain=0.5", "systems.staticH.noise_persistence=6",
          # the learning readings it was made with (the ablation later moved good_motion)
          "sins.good_motion=0.2", "sins.explore_range=full", "sins.create_min_uses=1", "sins.replacement=none"]
OVERRIDES = ["experiment=set1", "worlds=15", "replications=2", "seed=11", "trace.worlds=[]"] + PINNED
COLUMNS = ["sequence", "point", "replication", "world_index", "world_seed", "solved", "steps", "distance",
           "virtual_collisions", "retrievals", "created", "reinforced", "explored", "extended", "n_cases",
           "mean_case_length"]
PATH = Path(__file__).parent / "data" / "reference_metrics.csv"


def reference_frame(extra: list[str] | None = None) -> pd.DataFrame:
    overrides = OVERRIDES + list(extra or [])
    cfg = compose_config(overrides)
    frames = [run_task(t).rows for t in plan_tasks(cfg, overrides)]
    df = pd.concat(frames, ignore_index=True)[COLUMNS]
    return df.sort_values(["sequence", "point", "replication", "world_index"]).reset_index(drop=True)


if __name__ == "__main__":
    df = reference_frame()
    df.to_csv(PATH, index=False, float_format="%.17g")
    print(f"wrote {PATH} ({len(df)} rows)")
