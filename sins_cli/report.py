"""Placeholder, replaced by the report module."""

from pathlib import Path


def build_report(results_dir, experiments, name, reports_dir="reports"):
    out = Path(reports_dir) / name
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.md").write_text("report pending\n")
    return out / "report.md"
