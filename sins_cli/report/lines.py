"""Names and lines a report and its cache share, without pandas (a cached report's check imports no more)."""

from __future__ import annotations

import re

from sins_cli.run.store import missing_tasks


def missing_line(experiment: str, manifest: dict) -> str | None:
    """The warning naming the planned tasks a manifest from ``read_verified`` lacks; None if it lacks none."""
    missing, planned = missing_tasks(manifest)
    if not missing:
        return None
    shown = ", ".join(missing[:3]) + (f" and {len(missing) - 3} more" if len(missing) > 3 else "")
    return f"warning: {experiment}: {len(missing)} of {planned} tasks missing ({shown}); the report shows what is there"


def safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", str(name)).strip("_") or "x"
