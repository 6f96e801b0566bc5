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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sins_cli.inspection.worlds import check_image_path
from sins_cli.model.library import CaseFileError, Library, load_library
from sins_cli.model.names import INPUT_NAMES, PARAM_NAMES, VALUE_NAMES

LOW = 1 / 3             # a mean below this is low
HIGH = 2 / 3            # a mean from this on is high
TREND = 0.2             # |last - first| above this is rising / falling
CLUSTER_DISTANCE = 0.15  # RMS difference of mean values under which cases are alike (average linkage)
LEVELS = ("low", "medium", "high")
FORMATS = ("text", "csv", "json")

# each input's (low, medium, high) words (section 2.4.1; the sensors are D7's)
INPUT_WORDS = {
    "obstacle_density": ("open space", "some obstacles", "dense obstacles"),
    "absolute_motion": ("little motion", "some motion", "fast motion"),
    "relative_motion": ("little net displacement", "some net displacement", "straight-line displacement"),
    "motion_towards_goal": ("moving away from the goal", "no progress towards the goal",
                            "progress towards the goal"),
}


@dataclass
class Explained:
    """One case: its length, uses, mean and trend of each value, and the words for them."""

    case: int
    length: int
    uses: int
    means: np.ndarray   # float64[8], VALUE_NAMES' order
    trends: np.ndarray  # float64[8]: last position minus first
    environment: str
    policy: str
    cluster: int = 0


def level(value: float) -> str:
    """``low`` / ``medium`` / ``high`` of a value in [0, 1] by the fixed thresholds."""
    return LEVELS[0] if value < LOW else LEVELS[2] if value >= HIGH else LEVELS[1]


def trend(change: float) -> str:
    """``rising`` / ``falling`` / "" of a change from the first position to the last."""
    return "rising" if change > TREND else "falling" if change < -TREND else ""


def _with_trend(words: str, change: float) -> str:
    t = trend(change)
    return f"{words} ({t})" if t else words


def environment_words(means, trends) -> str:
    """The environment type of mean inputs and their trends, e.g. "dense obstacles, little motion, ..."."""
    return ", ".join(_with_trend(INPUT_WORDS[name][LEVELS.index(level(means[j]))], trends[j])
                     for j, name in enumerate(INPUT_NAMES))


def policy_words(means, trends) -> str:
    """The parameter policy of mean outputs and their trends, e.g. "high obstacle gain, low goal gain, ..."."""
    k0 = len(INPUT_NAMES)
    return ", ".join(_with_trend(f"{level(means[k0 + k])} {name.replace('_', ' ')}", trends[k0 + k])
                     for k, name in enumerate(PARAM_NAMES))


def explain_case(lib: Library, n: int) -> Explained:
    """Case ``n`` of a library in words."""
    length = int(lib.lengths[n])
    values = lib.cases[n, :length]
    means = values.mean(axis=0)
    trends = values[-1] - values[0]
    return Explained(n, length, int(lib.used[n, 0]), means, trends,
                     environment_words(means, trends), policy_words(means, trends))


def cluster_labels(means: np.ndarray, distance: float = CLUSTER_DISTANCE) -> np.ndarray:
    """Cluster numbers 1.. of rows of mean values (average linkage, RMS distance cut at ``distance``),
    numbered in the order of each cluster's first row so that the numbering is stable."""
    from scipy.cluster.hierarchy import fcluster, linkage

    if len(means) < 2:
        return np.ones(len(means), dtype=np.int64)
    rms = np.asarray(means, dtype=np.float64) / np.sqrt(means.shape[1])
    raw = fcluster(linkage(rms, method="average", metric="euclidean"), t=distance, criterion="distance")
    order: dict[int, int] = {}
    for r in raw:
        order.setdefault(int(r), len(order) + 1)
    return np.array([order[int(r)] for r in raw], dtype=np.int64)


def explain_library(lib: Library, where: str = "case library") -> list[Explained]:
    """Every case of a library in words, each with its cluster; an empty library is refused."""
    if lib.n_cases == 0:
        raise CaseFileError(f"{where}: holds no cases")
    cases = [explain_case(lib, n) for n in range(lib.n_cases)]
    for c, label in zip(cases, cluster_labels(np.stack([c.means for c in cases]))):
        c.cluster = int(label)
    return cases


@dataclass
class Cluster:
    """Alike cases: their numbers, total uses, and the type their mean values and trends tell."""

    number: int
    members: list[int]
    uses: int
    environment: str
    policy: str


def clusters_of(cases: list[Explained]) -> list[Cluster]:
    """The clusters of explained cases, each typed by its members' mean means and mean trends."""
    out = []
    for number in sorted({c.cluster for c in cases}):
        members = [c for c in cases if c.cluster == number]
        means = np.mean([c.means for c in members], axis=0)
        trends = np.mean([c.trends for c in members], axis=0)
        out.append(Cluster(number, [c.case for c in members], sum(c.uses for c in members),
                           environment_words(means, trends), policy_words(means, trends)))
    return out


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


def draw_explained(cases: list[Explained], out: Path, title: str) -> None:
    """One row per case, sorted by cluster: a heatmap of its mean inputs and outputs, each cell its
    level (an arrow for a trend), the words beside it; clusters are parted by lines."""
    import matplotlib.pyplot as plt

    from sins_cli.report.figures import save_figure  # matplotlib only when drawing

    order = sorted(cases, key=lambda c: (c.cluster, c.case))
    grid = np.stack([c.means for c in order])
    n = len(order)
    fig, ax = plt.subplots(figsize=(15, 1.8 + 0.42 * n), constrained_layout=True)
    im = ax.imshow(grid, cmap="viridis", vmin=0.0, vmax=1.0, aspect="auto")
    arrows = {"rising": " \u2191", "falling": " \u2193", "": ""}
    short = {"low": "low", "medium": "med", "high": "high"}
    for i, c in enumerate(order):
        for d in range(grid.shape[1]):
            ax.text(d, i, short[level(c.means[d])] + arrows[trend(c.trends[d])], ha="center", va="center",
                    fontsize=7, color="black" if c.means[d] >= 0.5 else "white")
        ax.text(grid.shape[1] - 0.3, i, f"{c.environment}\n-> {c.policy}", ha="left", va="center", fontsize=6,
                clip_on=False)
    for i in range(1, n):
        if order[i].cluster != order[i - 1].cluster:
            ax.axhline(i - 0.5, color="white", lw=2)
    ax.set_xticks(range(grid.shape[1]), [v.replace("_", "\n") for v in VALUE_NAMES], fontsize=7)
    ax.set_yticks(range(n), [f"cluster {c.cluster} · case {c.case} (len {c.length}, used {c.uses})"
                             for c in order], fontsize=7)
    ax.axvline(len(INPUT_NAMES) - 0.5, color="white", lw=2)
    fig.colorbar(im, ax=ax, shrink=0.4, aspect=40, location="bottom", label="mean value over the case's positions")
    ax.set_title(title, fontsize=9)
    save_figure(fig, out)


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
