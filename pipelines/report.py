"""The report stage: regenerate the paper's tables and figures from the Parquet results alone."""

from __future__ import annotations


def run(overrides: list[str], experiments: list[str], name: str) -> str:
    from sins_cli.config import compose_config
    from sins_cli.analysis.estimators import use_ratio_over
    from sins_cli.report.paper import build_report

    cfg = compose_config([o for o in overrides if not o.startswith("experiment=")])
    use_ratio_over(str(cfg.estimators.ratio_over))
    return str(build_report(cfg.results_dir, experiments, name, reports_dir=cfg.reports_dir))
