"""Experiment set 1 (section 3.2) as a pipeline stage; its grid is conf/experiment/set1.yaml."""

from sins_cli.run.stages import StageSummary, run_stage

EXPERIMENT = "set1"


def run(overrides: list[str], quiet: bool | None = None) -> StageSummary:
    return run_stage(EXPERIMENT, overrides, quiet=quiet)
