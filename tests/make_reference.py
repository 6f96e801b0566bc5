"""Regenerate tests/data/reference_metrics.csv, the regression reference of issue 6.

A REGRESSION REFERENCE, not an independent truth: the metric columns of a small seeded
grid as produced by the kernels before they were optimised. test_reference.py checks that
the current code still produces them exactly. Regenerate it only on a deliberate
behaviour change, and say so in the commit message:

    python tests/make_reference.py
"""

from pathlib import Path

import pandas as pd

from sins_cli.config import compose_config
from sins_cli.tasks import plan_tasks, run_task

OVERRIDES = ["experiment=set1", "worlds=15", "replications=2", "seed=11", "trace.worlds=[]"]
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
