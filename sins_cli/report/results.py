"""The results of one report: the Parquet rows and manifests of its experiments, and the paper's Tables 2-3.

A report reads nothing else: ``load_results`` reads the rows and manifests through
``sins_cli.run.store``, every file checked against its manifest entry (a file that does not
verify is quarantined and its task left out, decision D43); ``paper_tables`` reads the paper's
published values (``sins_cli/data/paper_tables.csv``). An experiment named ``set1__<swept key>-<value>`` (a
sweep point) plays set 1, and so on.
"""

from __future__ import annotations

import io
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import pandas as pd

from sins_cli.analysis.worlds import SINS_POINT, sins_points
from sins_cli.model.files import write_text
from sins_cli.report.lines import missing_line, safe_name  # noqa: F401  (public here too)
from sins_cli.run.store import StoreError, missing_tasks, read_verified, warn  # noqa: F401

ROLES = ("set1", "set2", "set3", "set4", "set1_twin", "timing")  # timing: the CPU times C10 reads (D65)
PAPER_SYSTEMS = ("static15", "static50", "staticH", "random", "sins")


def role_of(experiment: str) -> str:
    """set1-set4 for an experiment of that grid (also a sweep point: 'set2__max_cases-30'), else ''."""
    base = re.split(r"__|\[", str(experiment), maxsplit=1)[0]
    return base if base in ROLES else ""


@dataclass
class Results:
    """The result rows and manifests of the experiments of one report."""

    results_dir: Path
    experiments: list
    frames: dict = field(default_factory=dict)
    manifests: dict = field(default_factory=dict)

    def present(self) -> list:
        return [e for e in self.experiments if len(self.frames.get(e, ())) > 0]

    def by_role(self) -> dict:
        """role -> rows of the first experiment of that role with results."""
        out = {}
        for e in self.present():
            r = role_of(e)
            if r and r not in out:
                out[r] = self.frames[e]
        return out

    def experiment_of(self, role: str) -> str | None:
        for e in self.present():
            if role_of(e) == role:
                return e
        return None


def load_results(results_dir, experiments) -> Results:
    """The verified rows and manifests of ``experiments``: one line names the tasks missing from an
    experiment's plan (the report shows what is there); StoreError when none of them has a row."""
    res = Results(Path(results_dir), [str(e) for e in experiments])
    lines = []
    for e in res.experiments:
        res.manifests[e], res.frames[e] = read_verified(results_dir, e)
        lines.append(missing_line(e, res.manifests[e]))
    if not res.present():
        raise StoreError(f"results_dir: no usable results of {', '.join(res.experiments)} under "
                         f"{str(results_dir)!r} (run `sins run` to compute them)")
    for line in lines:
        if line:
            warn(line)
    return res


def open_report(results_dir, experiments, reports_dir, name, formats=("png",)) -> tuple:
    """A report's results and its directories: (results, reports/<name>, its figures/ with the ``formats`` its
    figures are written in, its tables/)."""
    from sins_cli.report.figures import FigureDir  # matplotlib only once a report is drawn (not on a cache hit)

    res = load_results(results_dir, experiments)
    out = Path(reports_dir) / name
    figures, tables = FigureDir(out / "figures", formats), out / "tables"
    figures.path.mkdir(parents=True, exist_ok=True)
    tables.mkdir(parents=True, exist_ok=True)
    return res, out, figures, tables


def paper_tables() -> pd.DataFrame:
    """The paper's Tables 2 and 3 (long form: table, clutter, estimator, one column per system)."""
    text = (resources.files("sins_cli") / "data" / "paper_tables.csv").read_text()
    return pd.read_csv(io.StringIO(text))


def point_key(point: str):
    """Baselines in the paper's order, then SINS points by (max_cases, max_size, control_interval)."""
    point = str(point)
    if point in PAPER_SYSTEMS[:4]:
        return (0, PAPER_SYSTEMS.index(point), 0, 0, 0, point)
    m = SINS_POINT.match(point)
    if m:
        return (1, 0, int(m["mc"]), int(m["ms"]), int(m["ci"]), point)
    return (2, 0, 0, 0, 0, point)


def sorted_points(df: pd.DataFrame) -> list:
    return sorted(df["point"].unique(), key=point_key) if len(df) else []


def set1_systems(df: pd.DataFrame) -> dict:
    """The paper's five system names (Tables 2-3) -> the set-1 point that plays each (sins: its one SINS point)."""
    present = set(df["point"].unique())
    out = {s: s for s in PAPER_SYSTEMS[:4] if s in present}
    pts = sins_points(df)
    if pts:
        out["sins"] = pts[0]
    return out


def write_csv(df: pd.DataFrame, path: Path) -> None:
    """A table as CSV, byte-stable (10 significant digits, LF line ends)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text(path, df.to_csv(index=False, float_format="%.10g", lineterminator="\n"))
