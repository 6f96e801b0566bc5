"""The report stage: regenerate a report (the paper's, or SINS against its peers) from the Parquet
results alone. Which one is the experiment's ``experiment.report``. A report whose inputs and outputs are
unchanged since its last build is not rebuilt (``sins_cli.report.cache``); ``overwrite=true`` rebuilds it."""

from __future__ import annotations


def run(overrides: list[str], experiments: list[str], name: str) -> str:
    from sins_cli.config import compose_config

    base = name.split("__")[0]  # a sweep point (peers__seed-3) writes its experiment's kind of report
    own = [o for o in overrides if not o.startswith("experiment=")]
    cfg = compose_config(own + [f"experiment={base}"] if base in _groups() else own)
    kind = "peers" if str(cfg.experiment.report) == "peers" else "paper"

    def build(results_dir, experiments, name, reports_dir):  # imported only when the report is rebuilt
        from sins_cli.analysis.estimators import EstimatorSettings

        settings = EstimatorSettings.of(cfg.estimators)
        formats = tuple(cfg.report.formats)
        if kind == "peers":
            from sins_cli.report.peers import build_peers_report as builder
        else:
            from sins_cli.report.paper import build_report as builder
        if kind == "peers":
            return builder(results_dir, experiments, name, reports_dir=reports_dir, settings=settings, formats=formats)
        return builder(results_dir, experiments, name, reports_dir=reports_dir, interval=str(cfg.claims.interval),
                       settings=settings, formats=formats)

    from sins_cli.report.cache import cached_report  # rebuilt only when its inputs or outputs changed (D53)
    from sins_cli.run.phases import phase, wall

    with wall("report"), phase("report.cache"):  # the report's sections are phases of their own (report.*)
        return str(cached_report(build, cfg.results_dir, experiments, name, reports_dir=cfg.reports_dir,
                                 settings={"report": kind, "estimators": dict(cfg.estimators),
                                           "claims": dict(cfg.claims), "report_formats": list(cfg.report.formats),
                                           "beside": _beside_digests(cfg)},
                                 fresh=bool(cfg.overwrite)))


def _beside_digests(cfg) -> dict:
    """What the paper report reads beside the experiments' results, by content (sha256): the robustness grid's
    files (its summary, pooled verdicts, attribution), the reachability search's, and the calibration's stored
    search (docs/calibration.json, its residuals section). A change to any of them rebuilds the report."""
    import hashlib
    from pathlib import Path

    out = {}
    for store in ("robustness", "reachability"):
        for path in sorted((Path(cfg.results_dir) / store).glob("*.parquet")):
            out[f"{store}/{path.name}"] = hashlib.sha256(path.read_bytes()).hexdigest()
    calibration = Path("docs") / "calibration.json"
    if calibration.is_file():
        out["calibration.json"] = hashlib.sha256(calibration.read_bytes()).hexdigest()
    return out


def _groups() -> set[str]:
    from sins_cli.config import group_options

    return set(group_options("experiment"))
