"""Occupancy maps into ``sins-world`` files: ROS ``map_server`` maps and occupancy arrays.

A ``map_server`` map is a YAML file (``image``, ``resolution`` [m/cell], ``origin``
[x, y, yaw], ``occupied_thresh``, ``negate``) beside a PGM or PNG image; an occupancy
array is a ``.npy`` grid (BARN ships its worlds so), non-zero (or above 0.5) meaning
occupied, row 0 at the top as in an image.

Circles from cells: SINS senses circular obstacles (section 2.2). Every occupied cell on
the border of the occupied region (a 4-neighbour free or outside the map) becomes one
circle through the cell's corners: centre at the cell's centre, radius ``s / sqrt 2`` for
a cell of side ``s``. Interior cells are left out: a point robot cannot reach one without
first entering a border circle (the circles of the cells around a corner cover it). So
the obstacles are the occupied cells grown by at most ``(sqrt 2 - 1) / 2 * s``
(0.21 cells) and never shrunk: no free path appears that the map does not have, and a
gap between occupied cells narrower than about 0.41 cells closes.

Coordinates: the world's lower-left corner is the map's lower-left corner; a point given
in the map's frame (metres, as ``origin``) maps to ``(p - origin) * scale``.
"""

from __future__ import annotations

import io
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sins_cli.model.files import InputFileError, check_regular, read_regular
from sins_cli.model.world import World, WorldFileError, world_from_dict

MAP_SUFFIXES = (".yaml", ".yml", ".npy")
MAX_CELLS = 4_000_000  # cells of a map we agree to read (2000 x 2000)
MAX_TEXT_BYTES = 1 * 2 ** 20  # a map's YAML or a sidecar
MAX_IMAGE_BYTES = 64 * 2 ** 20  # a map's image file: 4,000,000 cells of 16 bytes (RGBA, 16 bits a channel)


class MapError(WorldFileError):
    """A map that cannot be imported; the message names the file and the problem."""


@dataclass
class Grid:
    """An occupancy grid: ``occupied[row, col]``, row 0 at the top; cells of side ``resolution``;
    ``origin`` is the map-frame position of the lower-left corner."""

    occupied: np.ndarray
    resolution: float
    origin: tuple[float, float] = (0.0, 0.0)
    start: tuple[float, float] | None = None
    goal: tuple[float, float] | None = None
    reference_length: float | None = None  # a reference path's length [map metres], if the map gives one


def _positive(value, what: str, where: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise MapError(f"{where}: {what} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise MapError(f"{where}: {what} must be a positive number, got {value!r}")
    return v


def _reference(value, what: str, where: str) -> float | None:
    """A reference path length [map metres]: None when not given, else a positive finite number."""
    if value is None:
        return None
    if isinstance(value, bool):
        raise MapError(f"{where}: {what} must be a number, got {value!r}")
    return _positive(value, what, where)


def _point(value, what: str, where: str) -> tuple[float, float]:
    if isinstance(value, str):
        value = value.split(",")
    try:
        x, y = (float(v) for v in value)
    except (TypeError, ValueError):
        raise MapError(f"{where}: {what} must be two numbers x,y, got {value!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise MapError(f"{where}: {what} must be finite, got {value!r}")
    return x, y


def _read(path: Path, limit: int, what: str = "") -> bytes:
    """A map's file (a regular file within ``limit``, checked before it is read); MapError naming it."""
    try:
        return read_regular(path, limit)
    except InputFileError as exc:
        raise MapError(f"{path}: {what}{exc}") from None


def _sidecar(path: Path) -> dict:
    """Start, goal, a reference length (and for an array its resolution) from ``<stem>.json`` or ``<stem>.yaml`` beside it."""
    import yaml

    for cand in (path.with_suffix(".json"), path.with_suffix(".yaml"), path.with_suffix(".yml")):
        if cand.is_file() and cand != path:
            try:
                text = _read(cand, MAX_TEXT_BYTES, "the sidecar: ").decode("utf-8")
                data = json.loads(text) if cand.suffix == ".json" else yaml.safe_load(text)
            except (ValueError, yaml.YAMLError, RecursionError) as exc:
                raise MapError(f"{cand}: cannot read the sidecar ({exc})") from None
            return data if isinstance(data, dict) else {}
    return {}


def read_map_server(path: Path) -> Grid:
    """Read a ROS ``map_server`` map (its YAML and image), as ``map_server`` reads it (trinary mode)."""
    import yaml
    from PIL import Image, UnidentifiedImageError

    where = str(path)
    raw = _read(path, MAX_TEXT_BYTES)
    try:
        meta = yaml.safe_load(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise MapError(f"{where}: not UTF-8 text (byte {exc.start})") from None
    except RecursionError:
        raise MapError(f"{where}: not a map (YAML nested too deeply)") from None
    except yaml.YAMLError as exc:
        raise MapError(f"{where}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(meta, dict):
        raise MapError(f"{where}: a map_server YAML must be a mapping (image, resolution, origin, ...)")
    for key in ("image", "resolution"):
        if key not in meta:
            raise MapError(f"{where}: missing key {key!r}")
    resolution = _positive(meta["resolution"], "resolution", where)
    origin = meta.get("origin", [0.0, 0.0, 0.0])
    if not isinstance(origin, list) or len(origin) < 2:
        raise MapError(f"{where}: origin must be [x, y, yaw], got {origin!r}")
    ox, oy = _point(origin[:2], "origin", where)
    if len(origin) > 2:
        yaw = origin[2]
        try:
            ok = not isinstance(yaw, bool) and math.isfinite(float(yaw))
        except (TypeError, ValueError, OverflowError):
            ok = False
        if not ok:
            raise MapError(f"{where}: origin yaw must be a number, got {yaw!r:.40}")
        if float(yaw) != 0.0:
            raise MapError(f"{where}: origin yaw {yaw} is not supported (rotate the image instead)")
    thresh = meta.get("occupied_thresh", 0.65)
    try:
        thresh = float(thresh)
    except (TypeError, ValueError):
        thresh = float("nan")
    if not 0.0 <= thresh <= 1.0:
        raise MapError(f"{where}: occupied_thresh must lie in [0, 1], got {meta.get('occupied_thresh')!r}")
    negate = meta.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise MapError(f"{where}: negate must be 0 or 1, got {negate!r}")
    image = path.parent / str(meta["image"])
    if not image.exists():
        raise MapError(f"{where}: image {str(meta['image'])!r} not found beside it")
    data = _read(image, MAX_IMAGE_BYTES)
    try:
        with Image.open(io.BytesIO(data)) as im:
            if im.width * im.height > MAX_CELLS:
                raise MapError(f"{image}: {im.width} x {im.height} cells is more than {MAX_CELLS:,}")
            value = _lightness(im, image)
    except (UnidentifiedImageError, OSError, ValueError) as exc:
        raise MapError(f"{image}: not a readable image ({exc})") from None
    occupancy = value if negate else 1.0 - value
    side = _sidecar(path) if "start" not in meta else {}
    start = meta.get("start", side.get("start"))
    goal = meta.get("goal", side.get("goal"))
    reference = meta.get("reference_length", side.get("reference_length"))
    return Grid(occupancy > thresh, resolution, (ox, oy),
                None if start is None else _point(start, "start", where),
                None if goal is None else _point(goal, "goal", where),
                _reference(reference, "reference_length", where))


def _lightness(im, where) -> np.ndarray:
    """Each pixel's lightness in [0, 1], scaled by the image's own range: a 16-bit image (a PGM of
    maxval above 255, which Pillow reads scaled to 0-65535, or a 16-bit PNG) by 65535, any other by 255."""
    if im.mode in ("I", "I;16", "I;16B", "I;16L", "I;16N"):
        pixels = np.asarray(im, dtype=np.float64)
        if pixels.size and (pixels.min() < 0 or pixels.max() > 65535):
            raise MapError(f"{where}: pixel values outside 0-65535 (a 32-bit image is not an occupancy map)")
        return pixels / 65535.0
    if im.mode == "F":
        raise MapError(f"{where}: a floating-point image is not an occupancy map (save it as 8 or 16 bits)")
    return np.asarray(im.convert("L"), dtype=np.float64) / 255.0


def read_array(path: Path, resolution: float | None) -> Grid:
    """Read an occupancy array (``.npy``); ``resolution`` from the argument or the sidecar."""
    where = str(path)
    try:
        check_regular(path)  # a FIFO would block the open, a device would be read without end
    except InputFileError as exc:
        raise MapError(f"{where}: {exc}") from None
    try:
        with open(path, "rb") as fh:
            version = np.lib.format.read_magic(fh)  # the header alone, before any data is read
            read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                           else np.lib.format.read_array_header_2_0)
            shape, _, dtype = read_header(fh)
    except OSError as exc:
        raise MapError(f"{where}: cannot read it ({exc.strerror or exc})") from None
    except ValueError as exc:
        raise MapError(f"{where}: not a .npy array ({exc})") from None
    if len(shape) != 2 or min(shape) < 1:
        raise MapError(f"{where}: an occupancy grid must be 2-D, got shape {shape}")
    if shape[0] * shape[1] > MAX_CELLS:
        raise MapError(f"{where}: {shape[0]} x {shape[1]} cells is more than {MAX_CELLS:,}")
    if dtype.kind not in "biuf":
        raise MapError(f"{where}: an occupancy grid must be numeric, got {dtype}")
    try:
        grid = np.load(path, allow_pickle=False)
    except ValueError as exc:
        raise MapError(f"{where}: not a numeric .npy array ({exc})") from None
    if grid.dtype.kind == "f" and not np.isfinite(grid).all():
        raise MapError(f"{where}: the grid holds NaN or infinite values")
    side = _sidecar(path)
    if resolution is None:
        if "resolution" not in side:
            raise MapError(f"{where}: no resolution (give --resolution, or a sidecar {path.stem}.json with one)")
        resolution = side["resolution"]
    res = _positive(resolution, "resolution", where)
    occupied = grid > 0.5 if grid.dtype.kind == "f" else grid != 0
    start, goal = side.get("start"), side.get("goal")
    return Grid(occupied, res, (0.0, 0.0), None if start is None else _point(start, "start", where),
                None if goal is None else _point(goal, "goal", where),
                _reference(side.get("reference_length"), "reference_length", where))


def border_cells(occupied: np.ndarray) -> np.ndarray:
    """Occupied cells with a 4-neighbour that is free or outside the map."""
    padded = np.pad(occupied, 1, constant_values=False)
    interior = padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:]
    return occupied & ~interior


def grid_to_world(grid: Grid, start=None, goal=None, scale: float = 1.0, name: str = "<map>",
                  reference_length: float | None = None) -> World:
    """The world of an occupancy grid (circles as in the module's docstring); start and goal in the
    map's frame, a reference path length (the argument's, else the map's) in map metres. Raises MapError when start or goal is missing, outside the map or inside an obstacle."""
    rows, cols = grid.occupied.shape
    s = grid.resolution * scale
    width, height = cols * s, rows * s
    r_idx, c_idx = np.nonzero(border_cells(grid.occupied))
    xs = (c_idx + 0.5) * s
    ys = (rows - r_idx - 0.5) * s
    radius = s / math.sqrt(2.0)
    points = {}
    for what, given, default in (("start", start, grid.start), ("goal", goal, grid.goal)):
        p = given if given is not None else default
        if p is None:
            raise MapError(f"{name}: no {what} (give --{what} X,Y in the map's frame, or a sidecar with one)")
        x, y = (p[0] - grid.origin[0]) * scale, (p[1] - grid.origin[1]) * scale
        if not (0 <= x <= width and 0 <= y <= height):
            raise MapError(f"{name}: {what} ({p[0]}, {p[1]}) is outside the map")
        col, row = min(int(x / s), cols - 1), min(int((height - y) / s), rows - 1)
        inside = grid.occupied[row, col] or (len(xs) and bool((np.hypot(xs - x, ys - y) < radius).any()))
        if inside:
            raise MapError(f"{name}: {what} ({p[0]}, {p[1]}) is inside an obstacle")
        points[what] = [x, y]
    data = {"format": "sins-world", "version": 1, "width": width, "height": height, "start": points["start"],
            "goal": points["goal"], "obstacles": [[float(x), float(y), radius] for x, y in zip(xs, ys)],
            "clutter": None, "achieved_clutter": float(grid.occupied.mean()), "seed": f"import:{Path(name).name}"}
    reference = reference_length if reference_length is not None else grid.reference_length
    if reference is not None:
        data["reference_length"] = reference * scale
    try:
        return world_from_dict(data)
    except WorldFileError as exc:
        raise MapError(f"{name}: {exc}") from None


def import_map(path: Path, resolution: float | None = None, start=None, goal=None, scale: float = 1.0,
               reference_length: float | None = None) -> World:
    """One map file (``.yaml``/``.yml`` map_server, or ``.npy`` array) as a world."""
    if path.suffix.lower() == ".npy":
        grid = read_array(path, resolution)
    elif path.suffix.lower() in (".yaml", ".yml"):
        grid = read_map_server(path)
    else:
        raise MapError(f"{path}: not a map (expected a map_server .yaml or an occupancy .npy)")
    return grid_to_world(grid, start, goal, _positive(scale, "--scale", str(path)), str(path),
                         _reference(reference_length, "--reference-length", str(path)))


def maps_in(path: Path) -> list[Path]:
    """The maps to import: the file itself, or every map of a directory in name order."""
    if path.is_dir():
        found = sorted(p for p in path.iterdir() if p.suffix.lower() in MAP_SUFFIXES and p.is_file()
                       and not (p.suffix.lower() in (".yaml", ".yml") and p.with_suffix(".npy").is_file()))
        if not found:
            raise MapError(f"{path}: no maps (.yaml or .npy) in this directory")
        return found
    if not path.exists():
        raise MapError(f"{path}: no such file or directory")
    return [path]


def import_maps(path: Path, out: Path | None, resolution: float | None = None, start=None, goal=None,
                scale: float = 1.0, reference_length: float | None = None) -> list[tuple[Path, World]]:
    """Import a map or a directory of maps (a directory gives a directory of world files).
    Every map is read and checked before the first file is written. ``reference_length`` [map metres],
    like ``start`` and ``goal``, applies to every map and overrides the maps' own."""
    from sins_cli.model.world import save_world

    maps = maps_in(path)
    start = None if start is None else _point(start, "--start", str(path))
    goal = None if goal is None else _point(goal, "--goal", str(path))
    reference_length = _reference(reference_length, "--reference-length", str(path))
    worlds = [import_map(p, resolution, start, goal, scale, reference_length) for p in maps]
    if path.is_dir():
        target_dir = out if out is not None else path.with_name(path.name + "_worlds")
        if target_dir.exists() and not target_dir.is_dir():
            raise MapError(f"--out: {target_dir} is a file, and a directory of maps needs a directory")
        targets = [target_dir / f"{p.stem}.json" for p in maps]
    else:
        target = out if out is not None else path.with_suffix(".world.json")
        if target.is_dir():
            target = target / f"{path.stem}.json"
        targets = [target]
    check_targets(maps, targets)
    for target, world in zip(targets, worlds):
        target.parent.mkdir(parents=True, exist_ok=True)
        save_world(world, target)
    return list(zip(targets, worlds))


def check_targets(maps: list[Path], targets: list[Path]) -> None:
    """Before anything is written: no two maps may write one world file (a.yaml and a.yml, a.npy and
    a.NPY), and no world file may replace a map or an array's sidecar."""
    inputs = {os.path.abspath(c) for p in maps
              for c in ((p, p.with_suffix(".json"), p.with_suffix(".yaml"), p.with_suffix(".yml"))
                        if p.suffix.lower() == ".npy" else (p,))}
    seen: dict[str, Path] = {}
    for p, target in zip(maps, targets):
        key = os.path.abspath(target)
        if key in seen:
            raise MapError(f"{p}: would write {target}, which {seen[key]} writes too; rename one of the two maps")
        if key in inputs and Path(key).exists():
            raise MapError(f"{p}: its world file {target} would replace an input file; give another --out")
        seen[key] = p
