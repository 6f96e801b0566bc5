"""The timing run (decision D65) as a pipeline stage; its grid is conf/experiment/timing.yaml, its tasks
``sins_cli/run/timing.py`` (one per clutter, every set-1 system timed by CPU time in one process)."""

from sins_cli.run.stages import StageSummary, run_stage

EXPERIMENT = "timing"


def run(overrides: list[str], quiet: bool | None = None) -> StageSummary:
    return run_stage(EXPERIMENT, overrides, quiet=quiet)
