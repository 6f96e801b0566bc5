"""Read what SINS learned: a saved case library, case by case (section 2.4.2, Figure 3)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from sins_cli.inspection.worlds import check_image_path
from sins_cli.model.library import load_library, summarise


def library_summary(path: Path) -> tuple[str, pd.DataFrame | None]:
    """A headline and, per case, its length, uses, match statistics and mean recommendations."""
    lib = load_library(path)
    head = f"{lib.n_cases} cases (max_cases {lib.max_cases}, max_size {lib.max_size})"
    return head, (pd.DataFrame(summarise(lib)) if lib.n_cases else None)


def plot_library(path: Path, out: Path) -> str:
    """Draw each case's input and output vectors over its positions (like the paper's Figure 3)."""
    from sins_cli.report.figures import draw_cases  # matplotlib only when drawing

    check_image_path(out, "--out")
    draw_cases(load_library(path), out)
    return f"wrote {out}"
