"""The report stage: regenerate a report (the paper's, or SINS against its peers) from the Parquet
results alone. Which one is the experiment's ``experiment.report``."""

from __future__ import annotations


def run(overrides: list[str], experiments: list[str], name: str) -> str:
    from sins_cli.config import compose_config
    from sins_cli.analysis.estimators import use_estimators

    base = name.split("__")[0]  # a sweep point (peers__seed-3) writes its experiment's kind of report
    own = [o for o in overrides if not o.startswith("experiment=")]
    cfg = compose_config(own + [f"experiment={base}"] if base in _groups() else own)
    use_estimators(cfg.estimators)
    if str(cfg.experiment.report) == "peers":
        from sins_cli.report.peers import build_peers_report as build
    else:
        from sins_cli.report.paper import build_report as build
    return str(build(cfg.results_dir, experiments, name, reports_dir=cfg.reports_dir))


def _groups() -> set[str]:
    from sins_cli.config import group_options

    return set(group_options("experiment"))
