"""Random worlds (section 3.1) and the world file format.

A world is a rectangle [0, width] x [0, height] [u] with circular obstacles, a
start and a goal. ``generate_world`` follows MissionLab's world builder: radii
uniform in [radius_min, radius_max], centres uniform in the rectangle, added
until the summed obstacle area reaches the target covered area, giving up after
``max_attempts`` failed placements (D16-D18 in ``docs/decisions.md``).

File format (JSON, ``format`` = "sins-world", ``version`` = 1)::

    {"format": "sins-world", "version": 1, "width": 50.0, "height": 50.0,
     "start": [x, y], "goal": [x, y],
     "obstacles": [[x, y, r], ...],
     "clutter": 0.15, "achieved_clutter": 0.149, "seed": "..."}

``clutter``, ``achieved_clutter`` and ``seed`` are informational. An optional
``reference_length`` [u] is a benchmark's reference path length (for example the stored
A* path of a BARN world); with it a suite's table gains the BARN score
(``sins_cli.analysis.estimators.barn_scores``).

Bounds (D42): a world has at most ``MAX_OBSTACLES`` obstacles and a world file at most
``MAX_WORLD_FILE_BYTES`` bytes, both checked before anything is built from them;
``obstacle_bound`` gives the most obstacles a generated world can have and
``world_memory_bytes`` what a world of n obstacles may need.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sins_cli.model.files import InputFileError, check_regular, read_regular, write_text

FORMAT = "sins-world"
VERSION = 1
MAX_OBSTACLES = 100_000  # obstacles any world may have (generated or from a file)
# a world file's size: 100,000 obstacles as save_world writes them take about 7.7 MB
MAX_WORLD_FILE_BYTES = 16 * 2 ** 20


class WorldFileError(ValueError):
    """A world file that cannot be used; the message names the problem."""


@dataclass
class World:
    width: float
    height: float
    start: np.ndarray
    goal: np.ndarray
    obs_x: np.ndarray
    obs_y: np.ndarray
    obs_r: np.ndarray
    clutter: float = float("nan")
    achieved_clutter: float = float("nan")
    seed: str = ""
    meta: dict = field(default_factory=dict)
    reference_length: float = float("nan")  # a benchmark's reference path length [u], if it has one

    @property
    def optimal_distance(self) -> float:
        """The paper's optimal distance: Euclidean, start to goal [u]."""
        return float(math.hypot(self.goal[0] - self.start[0], self.goal[1] - self.start[1]))

    def to_dict(self) -> dict:
        return {
            "format": FORMAT,
            "version": VERSION,
            "width": float(self.width),
            "height": float(self.height),
            "start": [float(v) for v in self.start],
            "goal": [float(v) for v in self.goal],
            "obstacles": [[float(x), float(y), float(r)] for x, y, r in zip(self.obs_x, self.obs_y, self.obs_r)],
            "clutter": None if math.isnan(self.clutter) else float(self.clutter),
            "achieved_clutter": None if math.isnan(self.achieved_clutter) else float(self.achieved_clutter),
            "seed": self.seed,
            **({} if math.isnan(self.reference_length) else {"reference_length": float(self.reference_length)}),
        }


def covered_fraction(clutter: float, definition: str) -> float:
    """The fraction of the world's area to cover for a clutter level (D16).

    ``occupied_over_free``: clutter = occupied / free, so covered = c / (1 + c)
    (50% clutter covers a third of the world); ``occupied_over_total``:
    covered = c.
    """
    if definition == "occupied_over_free":
        return clutter / (1.0 + clutter)
    if definition == "occupied_over_total":
        return clutter
    raise ValueError(f"unknown clutter definition {definition!r}")


def clutter_of(covered: float, definition: str) -> float:
    if definition == "occupied_over_free":
        return covered / (1.0 - covered) if covered < 1 else math.inf
    return covered


def obstacle_bound(width: float, height: float, clutter: float, definition: str, radius_min: float) -> int:
    """The most obstacles ``generate_world`` can place in a width x height [u] world at ``clutter``.

    It adds obstacles, each of area at least pi radius_min^2, while their summed area is
    under the target, so it stops after at most floor(target / (pi radius_min^2)) + 1.
    """
    target = covered_fraction(clutter, definition) * width * height
    if target <= 0:
        return 0
    return int(math.floor(target / (math.pi * radius_min ** 2))) + 1


def world_memory_bytes(n: int, shortest_path: bool) -> int:
    """The most memory a world of n obstacles may need while it runs [bytes]: the kernel's
    obstacle arrays (x, y, r: ``run_world`` allocates nothing per obstacle), the generator's
    lists of Python floats (about 100 bytes an obstacle), and with ``shortest_path`` the
    shortest path's worst case (``kernels.shortest.shortest_memory_bound``)."""
    from sins_cli.kernels.shortest import shortest_memory_bound  # numba: only when asked

    return 3 * 8 * n + 100 * n + (shortest_memory_bound(n) if shortest_path else 0)


def place_start_goal(rng: np.random.Generator, width: float, height: float, distance: float, border: float):
    """A start and a goal ``distance`` [u] apart, in a random direction, both at
    least ``border`` from the world's edge."""
    for _ in range(1000):
        angle = rng.uniform(0.0, 2.0 * math.pi)
        hx = 0.5 * distance * math.cos(angle)
        hy = 0.5 * distance * math.sin(angle)
        lo_x, hi_x = border + abs(hx), width - border - abs(hx)
        lo_y, hi_y = border + abs(hy), height - border - abs(hy)
        if lo_x <= hi_x and lo_y <= hi_y:
            cx = rng.uniform(lo_x, hi_x)
            cy = rng.uniform(lo_y, hi_y)
            return np.array([cx - hx, cy - hy]), np.array([cx + hx, cy + hy])
    raise ValueError(f"start_goal_distance {distance} does not fit in a {width} x {height} world")


def generate_world(seed_sequence: np.random.SeedSequence, wcfg) -> World:
    """A random world for the clutter level ``wcfg.clutter`` from one seed."""
    rng = np.random.Generator(np.random.PCG64(seed_sequence))
    width, height = float(wcfg.width), float(wcfg.height)
    start, goal = place_start_goal(rng, width, height, float(wcfg.start_goal_distance), float(wcfg.border))
    target = covered_fraction(float(wcfg.clutter), wcfg.clutter_definition) * width * height
    clearance = float(wcfg.start_goal_clearance)
    xs: list[float] = []
    ys: list[float] = []
    rs: list[float] = []
    area = 0.0
    failures = 0
    while area < target and failures < int(wcfg.max_attempts):
        r = rng.uniform(float(wcfg.radius_min), float(wcfg.radius_max))
        x = rng.uniform(0.0, width)
        y = rng.uniform(0.0, height)
        ok = (math.hypot(x - start[0], y - start[1]) >= r + clearance
              and math.hypot(x - goal[0], y - goal[1]) >= r + clearance)
        if ok and not wcfg.allow_overlap:
            for ox, oy, orad in zip(xs, ys, rs):
                if math.hypot(x - ox, y - oy) < r + orad:
                    ok = False
                    break
        if not ok:
            failures += 1
            continue
        xs.append(x)
        ys.append(y)
        rs.append(r)
        area += math.pi * r * r
    achieved = clutter_of(area / (width * height), wcfg.clutter_definition)
    return World(width, height, start, goal, np.array(xs, dtype=np.float64), np.array(ys, dtype=np.float64),
                 np.array(rs, dtype=np.float64), clutter=float(wcfg.clutter), achieved_clutter=achieved,
                 seed=str(seed_sequence.spawn_key) + "@" + str(seed_sequence.entropy))


def save_world(world: World, path: str | Path) -> None:
    write_text(Path(path), json.dumps(world.to_dict(), indent=1) + "\n", make_parents=False)


def _number(value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise WorldFileError(f"{what} must be a number, got {_show(value)}")
    try:
        v = float(value)
    except OverflowError:
        v = math.inf
    if not math.isfinite(v):
        raise WorldFileError(f"{what} must be finite, got {_show(value)}")
    return v


def _show(value, limit: int = 40) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _point(value, what: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != 2:
        raise WorldFileError(f"{what} must be [x, y], got {_show(value)}")
    return np.array([_number(value[0], f"{what}[0]"), _number(value[1], f"{what}[1]")])


KEYS = ("format", "version", "width", "height", "start", "goal", "obstacles", "clutter", "achieved_clutter", "seed",
        "reference_length")


def world_from_dict(data) -> World:
    """Check and build a world from its JSON form; raises WorldFileError.

    Checked: a JSON object with only the keys of the format, ``format`` and
    ``version``, finite positive width and height, start and goal as [x, y]
    inside the world and apart, obstacles as a list of [x, y, r] with finite
    values, r > 0 and the centre inside the world, start and goal not inside
    any obstacle, and the informational clutter values null or finite >= 0.
    """
    if not isinstance(data, dict):
        raise WorldFileError(f"a world file must hold a JSON object, got {type(data).__name__}")
    if data.get("format") != FORMAT:
        raise WorldFileError(f"format must be {FORMAT!r}, got {_show(data.get('format'))}")
    version = data.get("version")
    if isinstance(version, bool) or version != VERSION:
        raise WorldFileError(f"unsupported world format version {_show(version)} (expected {VERSION})")
    for key in data:
        if key not in KEYS:
            raise WorldFileError(f"unknown key {_show(key)}")
    for key in ("width", "height", "start", "goal", "obstacles"):
        if key not in data:
            raise WorldFileError(f"missing key {key!r}")
    width = _number(data["width"], "width")
    height = _number(data["height"], "height")
    if width <= 0 or height <= 0:
        raise WorldFileError("width and height must be positive")
    start = _point(data["start"], "start")
    goal = _point(data["goal"], "goal")
    obstacles = data["obstacles"]
    if not isinstance(obstacles, list):
        raise WorldFileError(f"obstacles must be a list of [x, y, r], got {_show(obstacles)}")
    if len(obstacles) > MAX_OBSTACLES:
        raise WorldFileError(f"holds {len(obstacles)} obstacles, more than the {MAX_OBSTACLES} a world may have")
    xs, ys, rs = [], [], []
    for i, ob in enumerate(obstacles):
        if not isinstance(ob, list) or len(ob) != 3:
            raise WorldFileError(f"obstacles[{i}] must be [x, y, r], got {_show(ob)}")
        x, y, r = (_number(v, f"obstacles[{i}]") for v in ob)
        if r <= 0:
            raise WorldFileError(f"obstacles[{i}] has a non-positive radius {r}")
        if not (0 <= x <= width and 0 <= y <= height):
            raise WorldFileError(f"obstacles[{i}] centre ({x}, {y}) is outside the world")
        xs.append(x)
        ys.append(y)
        rs.append(r)
    for name, p in (("start", start), ("goal", goal)):
        if not (0 <= p[0] <= width and 0 <= p[1] <= height):
            raise WorldFileError(f"{name} ({p[0]}, {p[1]}) is outside the world")
        for i, (x, y, r) in enumerate(zip(xs, ys, rs)):
            if math.hypot(p[0] - x, p[1] - y) < r:
                raise WorldFileError(f"{name} is inside obstacles[{i}]")
    if math.hypot(goal[0] - start[0], goal[1] - start[1]) <= 0:
        raise WorldFileError("start and goal are the same point")
    info = {}
    for key in ("clutter", "achieved_clutter"):
        v = data.get(key)
        if v is not None:
            v = _number(v, key)
            if v < 0:
                raise WorldFileError(f"{key} must be >= 0, got {v}")
        info[key] = float("nan") if v is None else v
    reference = data.get("reference_length")
    if reference is not None:
        reference = _number(reference, "reference_length")
        if reference <= 0:
            raise WorldFileError(f"reference_length must be > 0, got {reference}")
    seed = data.get("seed", "")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (str, int))):
        raise WorldFileError(f"seed must be a string, got {_show(seed)}")
    return World(width, height, start, goal, np.array(xs, dtype=np.float64), np.array(ys, dtype=np.float64),
                 np.array(rs, dtype=np.float64), clutter=info["clutter"], achieved_clutter=info["achieved_clutter"],
                 seed="" if seed is None else str(seed),
                 reference_length=float("nan") if reference is None else float(reference))


def world_from_bytes(raw: bytes, name: str = "<world>") -> World:
    """Parse and check a world file's bytes; raises WorldFileError('world file <name>: ...')."""
    where = f"world file {str(name)!r}"
    if len(raw) > MAX_WORLD_FILE_BYTES:
        raise WorldFileError(f"{where}: {_too_big(len(raw))}")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise WorldFileError(f"{where}: not UTF-8 text (byte {exc.start})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise WorldFileError(f"{where}: not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno})") \
            from None
    except RecursionError:
        raise WorldFileError(f"{where}: not a world (JSON nested too deeply)") from None
    try:
        return world_from_dict(data)
    except WorldFileError as exc:
        raise WorldFileError(f"{where}: {exc}") from None
    except RecursionError:
        raise WorldFileError(f"{where}: nested too deeply") from None


def _too_big(size: int) -> str:
    return (f"{size} bytes, more than the {MAX_WORLD_FILE_BYTES} a world file may have (a world holds at most "
            f"{MAX_OBSTACLES} obstacles)")


def _refused(path, exc: InputFileError) -> WorldFileError:
    detail = _too_big(exc.size) if exc.size is not None else str(exc)
    return WorldFileError(f"world file {str(path)!r}: {detail}")


def check_world_file_size(path: str | Path) -> int:
    """A world file's size; WorldFileError unless it is a regular file of at most ``MAX_WORLD_FILE_BYTES``,
    from its metadata, before it is read (a device or a FIFO is refused, never opened)."""
    try:
        return check_regular(path, MAX_WORLD_FILE_BYTES)
    except InputFileError as exc:
        raise _refused(path, exc) from None


def read_world_bytes(path: str | Path) -> bytes:
    """A world file's bytes: a regular file, its size checked before it is read (D42)."""
    try:
        return read_regular(path, MAX_WORLD_FILE_BYTES)
    except InputFileError as exc:
        raise _refused(path, exc) from None


def load_world(path: str | Path) -> World:
    """Load and check a world file (JSON only, never pickle); raises WorldFileError naming the problem."""
    return world_from_bytes(read_world_bytes(path), str(path))
