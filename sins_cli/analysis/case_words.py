"""Cases in words (the words of ``sins cases explain`` and the paper report): what environment each case captures, what policy it recommends, and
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

from dataclasses import dataclass

import numpy as np

from sins_cli.model.library import CaseFileError, Library
from sins_cli.model.names import INPUT_NAMES, PARAM_NAMES, VALUE_NAMES  # noqa: F401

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
