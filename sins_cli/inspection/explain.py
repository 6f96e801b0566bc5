"""Cases in words: what environment each case captures, what policy it recommends, and
which cases are alike (the paper's section 4 finds cases "not easy to interpret").

Every value of an association is in [0, 1] (section 2.4.1; the outputs are the schema
parameters normalised by their ranges). A case is described by each value's mean over its
positions and its trend, the change from its first to its last position:

- level: ``low`` below ``LOW`` (1/3), ``high`` from ``HIGH`` (2/3) on, ``medium`` between;
- trend: ``rising`` when the change exceeds ``TREND`` (0.2), ``falling`` when it is below
  -``TREND``, else nothing (a case of one association has no trend).

Each input's level has its own words (``INPUT_WORDS``; Motion-Towards-Goal is 0.5 for no
progress, D7, so its medium band is "no progress"); each output reads "<level> <parameter>".
Alike cases are clustered by average linkage on their mean 8-vectors, with the RMS
difference per value as the distance, cut at ``CLUSTER_DISTANCE`` (0.15, under half a
level band). ``docs/cases.md`` tells the words and thresholds next to what the paper says
cases capture.
"""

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


def explain(path: Path, out: Path | None = None, fmt: str = "text") -> tuple[str, str | None]:
    """A case library in words (``fmt`` text, csv or json) and, with ``out``, its figure: the text to
    print and the "wrote" line (None without ``out``). Every input is checked before anything is written."""
    from sins_cli.config import ConfigError

    if fmt not in FORMATS:
        raise ConfigError(f"--format: {fmt!r} must be one of {', '.join(FORMATS)}")
    check_image_path(out, "--out")
    lib = load_library(path)
    cases = explain_library(lib, f"case library {str(path)!r}")
    body = as_text(lib, cases) if fmt == "text" else as_csv(cases) if fmt == "csv" else \
        json.dumps(rows(cases), indent=1)
    if out is not None:
        draw_explained(cases, out, f"{Path(path).name}: {lib.n_cases} cases in "
                                   f"{len(clusters_of(cases))} clusters (inputs | outputs)")
    return body, (f"wrote {out}" if out is not None else None)
