"""``sins cases explain``: a case library in words (text, csv or json) and its figure. The words, their
thresholds and the clustering are ``sins_cli.analysis.case_words``; the figure is the report's
(``sins_cli.report.cases_section.explained_figure``); ``docs/cases.md`` tells them beside the paper."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from sins_cli.analysis.case_words import (CLUSTER_DISTANCE, FORMATS, HIGH, INPUT_WORDS, LEVELS, LOW, TREND,  # noqa: F401
                                          Cluster, Explained, cluster_labels, clusters_of, environment_words,
                                          explain_case, explain_library, level, policy_words, trend)
from sins_cli.inspection.worlds import check_image_path
from sins_cli.model.library import Library, load_library
from sins_cli.model.names import VALUE_NAMES
from sins_cli.report.cases_section import draw_explained  # noqa: F401  (the figure is the report's)

def rows(cases: list[Explained]) -> list[dict]:
    """One flat dict per case, for csv and json."""
    return [{"case": c.case, "cluster": c.cluster, "length": c.length, "uses": c.uses,
             "environment": c.environment, "policy": c.policy,
             **{f"mean_{name}": round(float(c.means[d]), 6) for d, name in enumerate(VALUE_NAMES)}}
            for c in cases]


def as_csv(cases: list[Explained]) -> str:
    table = rows(cases)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(table[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(table)
    return buf.getvalue().rstrip("\n")


def as_text(lib: Library, cases: list[Explained]) -> str:
    """The clusters, each with its one-line type and its members' words."""
    groups = clusters_of(cases)
    lines = [f"{lib.n_cases} cases (max_cases {lib.max_cases}, max_size {lib.max_size}) in {len(groups)} "
             f"cluster{'s' if len(groups) != 1 else ''} (mean values alike within RMS {CLUSTER_DISTANCE:g}); "
             f"levels: low < {LOW:.2f} <= medium < {HIGH:.2f} <= high; rising / falling: first to last "
             f"position changes by more than {TREND:g}"]
    by_case = {c.case: c for c in cases}
    for g in groups:
        lines += ["", f"cluster {g.number}: {len(g.members)} case{'s' if len(g.members) != 1 else ''}, "
                      f"{g.uses} uses: {g.environment} -> {g.policy}"]
        for n in g.members:
            c = by_case[n]
            lines += [f"  case {c.case} (length {c.length}, used {c.uses})",
                      f"    environment: {c.environment}",
                      f"    policy:      {c.policy}"]
    return "\n".join(lines)


# the figure draws at most this many cases (one row each, about 60 px): the most used, so that a library of any
# size draws in seconds into an image of bounded size (a row per case of a 1,000-case library was 46,641 px tall)
TOP_DRAWN = 40


def most_used(cases: list[Explained], top: int) -> list[Explained]:
    """The ``top`` most used cases (ties: the lower case number), in case order."""
    chosen = sorted(cases, key=lambda c: (-int(c.uses), int(c.case)))[:top]
    return sorted(chosen, key=lambda c: int(c.case))


def explain(path: Path, out: Path | None = None, fmt: str = "text",
            top: int | None = None) -> tuple[str, str | None]:
    """A case library in words (``fmt`` text, csv or json) and, with ``out``, its figure of the ``top`` most
    used cases: the text to print and the "wrote" line (None without ``out``), which says how many cases the
    figure left out. Every input is checked before anything is written."""
    from sins_cli.config import ConfigError

    if fmt not in FORMATS:
        raise ConfigError(f"--format: {fmt!r} must be one of {', '.join(FORMATS)}")
    top = TOP_DRAWN if top is None else top
    if top < 1:
        raise ConfigError(f"--top: {top} must be at least 1")
    check_image_path(out, "--out")
    lib = load_library(path)
    cases = explain_library(lib, f"case library {str(path)!r}")
    body = as_text(lib, cases) if fmt == "text" else as_csv(cases) if fmt == "csv" else \
        json.dumps(rows(cases), indent=1)
    if out is None:
        return body, None
    drawn = most_used(cases, top)
    left = len(cases) - len(drawn)
    which = f"the {len(drawn)} most used of {lib.n_cases:,} cases" if left else f"{lib.n_cases} cases"
    draw_explained(drawn, out, f"{Path(path).name}: {which} in {len(clusters_of(cases))} clusters "
                               f"(inputs | outputs)")
    return body, f"wrote {out}" + (f" ({which}; {left:,} left out, see --top)" if left else "")
