"""Experiment set 4 (section 3.2) as a pipeline stage; its grid is conf/experiment/set4.yaml."""

from sins_cli.run.stages import StageSummary, run_stage

EXPERIMENT = "set4"


def run(overrides: list[str], quiet: bool | None = None) -> StageSummary:
    return run_stage(EXPERIMENT, overrides, quiet=quiet)
