"""Experiment set 2 (section 3.2) as a pipeline stage; its grid is conf/experiment/set2.yaml."""

from sins_cli.run.stages import StageSummary, run_stage

EXPERIMENT = "set2"


def run(overrides: list[str], quiet: bool | None = None) -> StageSummary:
    return run_stage(EXPERIMENT, overrides, quiet=quiet)
