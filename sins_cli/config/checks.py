"""Checks of a composed config: each value against its field in ``schema.py``, then the
relations between keys.

``check_value`` reads a field's type (int, float, bool, str, Optional, List, Dict or a
section) and its metadata (range, choices, kind of string) and checks a plain value
strictly: an integer is not a bool, a number is not a string, a float key takes an integer
(and the config stores it as a float, see ``float_keys``). OmegaConf's own conversion
would accept ``overwrite=2`` or ``worlds='1e3'``; a mistyped value should fail instead.
``cross_checks`` holds the relations (ranges min < max, static systems inside them, the
start-goal distance fits the world, the experiment's systems, grid and stages exist).
"""

from __future__ import annotations

import dataclasses
import math
import re
import typing
from functools import lru_cache

from sins_cli.config.errors import ConfigError, show, suggest
from sins_cli.config.schema import (GRID_KEYS, MAX_OBSTACLES, MIN_DIRECTIONS, PARAM_NAMES, SinsConfig,
                                    SinsSettings, required)


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v) -> bool:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+\-\[\]=,]{0,199}$")


def check_name(v, key: str) -> None:
    """A label that becomes part of a file or directory name."""
    if not isinstance(v, str) or not _NAME.match(v):
        raise ConfigError(f"{key}: must be a name of letters, digits and . _ + - [ ] = , (starting with a "
                          f"letter or digit, at most 200 characters), got {show(v)}")


class Name:
    """``Name()(value, key)``: the older spelling of ``check_name(value, key)``."""

    def __call__(self, v, key):
        check_name(v, key)


_ADDRESS = re.compile(r"^(?:(?P<scheme>[A-Za-z][A-Za-z0-9+.\-]*)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[^\s/:\[\]]+)"
                      r"(?::(?P<port>\d{1,5}))?$")
DASK_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")
DASK_PORT = 8786


def parse_address(text, key: str = "executor.address") -> tuple[str, str, int]:
    """A dask scheduler address ``[scheme://]host[:port]`` as (scheme, host, port): the scheme
    defaults to tcp and the port to dask's 8786; an IPv6 host is written in brackets
    (``tcp://[::1]:8786``) and returned without them. ConfigError('<key>: ...') otherwise."""
    m = _ADDRESS.match(text) if isinstance(text, str) else None
    scheme = (m.group("scheme") or "tcp") if m else ""
    port = int(m.group("port")) if m and m.group("port") is not None else DASK_PORT
    if m is None or scheme not in DASK_SCHEMES or not 0 < port < 65536:
        raise ConfigError(f"{key}: must be a dask scheduler address like tcp://host:8786, or null, got {show(text)}")
    return scheme, m.group("host").strip("[]"), port


def _check_string(meta: dict, v, key: str, optional: bool) -> None:
    kind, choices = meta.get("kind"), meta.get("choices")
    if choices:
        if not isinstance(v, str) or v not in choices:
            raise ConfigError(f"{key}: must be one of {', '.join(choices)}, got {show(v)}"
                              f"{suggest(v, choices) if isinstance(v, str) else ''}")
    elif kind == "name":
        check_name(v, key)
    elif kind == "address":
        parse_address(v, key)
    elif kind == "path":
        if not isinstance(v, str) or not v.strip() or "\0" in v:
            raise ConfigError(f"{key}: must be a non-empty path{' or null' if optional else ''}, got {show(v)}")
    elif not isinstance(v, str):
        raise ConfigError(f"{key}: must be a string, got {show(v)}")


def _range_text(meta: dict) -> str:
    low = f">= {meta['lo']}" if "lo" in meta else f"> {meta['gt']}" if "gt" in meta else ""
    high = f"<= {meta['hi']}" if "hi" in meta else ""
    return " and ".join(t for t in (low, high) if t)


def _check_bounds(meta: dict, v, key: str) -> None:
    if ("lo" in meta and v < meta["lo"]) or ("gt" in meta and v <= meta["gt"]) or ("hi" in meta and v > meta["hi"]):
        raise ConfigError(f"{key}: must be {_range_text(meta)}, got {v}")


def _check_range(meta: dict, v, key: str) -> None:
    """A [min, max] parameter range (``params.*``): min < max, min >= the field's floor."""
    if not (isinstance(v, list) and len(v) == 2 and all(_is_num(x) for x in v)):
        raise ConfigError(f"{key}: must be [min, max] of two finite numbers, got {show(v)}")
    if not v[0] < v[1]:
        raise ConfigError(f"{key}: min must be < max, got [{v[0]}, {v[1]}]")
    if v[0] < meta["floor"]:
        raise ConfigError(f"{key}: min must be >= {meta['floor']}, got {v[0]}")


def _unknown(value: dict, known, key: str, what: str = "key") -> None:
    prefix = f"{key}." if key else ""
    for k in value:
        if k not in known:
            raise ConfigError(f"{prefix}{k}: unknown {what}{suggest(k, list(known))}")


def check_section(cls, value, key: str = "") -> None:
    """A section (a dataclass of schema.py): a mapping with exactly its fields, each checked."""
    fields = dataclasses.fields(cls)
    if not isinstance(value, dict):
        names = [f.name for f in fields]
        listed = ", ".join(names[:4]) + (", ..." if len(names) > 4 else "")
        raise ConfigError(f"{key}: must be a mapping (of {listed}), got {show(value)}")
    _unknown(value, [f.name for f in fields], key)
    prefix = f"{key}." if key else ""
    for f in fields:
        if f.name not in value:
            if required(f):
                raise ConfigError(f"{prefix}{f.name}: missing")
            continue
        check_value(hints(cls)[f.name], dict(f.metadata), value[f.name], f"{prefix}{f.name}")


@lru_cache(maxsize=None)
def hints(cls) -> dict:
    """The resolved type of each field of a schema dataclass."""
    return typing.get_type_hints(cls)


def check_value(tp, meta: dict, v, key: str, optional: bool = False) -> None:
    """Check one value against a field's type ``tp`` and metadata; ConfigError('<key>: ...')."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is typing.Union and type(None) in args:  # Optional[X]
        if v is None:
            return
        inner = next(a for a in args if a is not type(None))
        return check_value(inner, meta, v, key, optional=True)
    if dataclasses.is_dataclass(tp):
        return check_section(tp, v, key)
    if tp is bool:
        if not isinstance(v, bool):
            raise ConfigError(f"{key}: must be true or false, got {show(v)}")
    elif tp is int:
        if not _is_int(v):
            raise ConfigError(f"{key}: must be an integer, got {show(v)}")
        _check_bounds(meta, v, key)
    elif tp is float:
        if not _is_num(v):
            raise ConfigError(f"{key}: must be a finite number{' or null' if optional else ''}, got {show(v)}")
        _check_bounds(meta, v, key)
    elif tp is str:
        _check_string(meta, v, key, optional)
    elif origin is list and meta.get("kind") == "range":
        _check_range(meta, v, key)
    elif origin is list:
        if not isinstance(v, list):
            raise ConfigError(f"{key}: must be {meta.get('what', 'a list')}, got {show(v)}")
        if meta.get("nonempty") and not v:
            raise ConfigError(f"{key}: must not be empty")
        if meta.get("length") and len(v) != meta["length"]:
            raise ConfigError(f"{key}: must be {meta.get('what', 'a list')} ({meta['length']} values), got {show(v)}")
        for i, x in enumerate(v):
            check_value(args[0], meta.get("item", {}), x, f"{key}[{i}]")
    elif origin is dict:
        if not isinstance(v, dict):
            raise ConfigError(f"{key}: must be {meta.get('what', 'a mapping')}, got {show(v)}")
        for k, x in v.items():
            if not meta.get("any_keys"):
                check_name(k, f"{key} (key {show(k)})")
            item = meta.get("item", {})
            if item.get("system"):
                check_system(x, f"{key}.{k}")
            else:
                check_value(args[1], item, x, f"{key}.{k}")
    elif meta.get("scalar") and (isinstance(v, (dict, list)) or v is None):
        raise ConfigError(f"{key}: must be a single value, got {show(v)}")


def check_sins_setting(name: str, v, key: str) -> None:
    """One ``sins.<name>`` value (a grid value, a system's own setting) against its field."""
    meta = {f.name: dict(f.metadata) for f in dataclasses.fields(SinsSettings)}
    check_value(hints(SinsSettings)[name], meta[name], v, key)


def _section_schema(section: str):
    """The structured config of a root section (``sins`` -> SinsSettings), None if it is not one."""
    tp = hints(SinsConfig).get(section)
    return tp if dataclasses.is_dataclass(tp) else None


def check_system(v, key: str) -> None:
    """A system spec: its kind decides its keys (a static system has the four parameters; a SINS
    variant may pin sins.* settings, e.g. a frozen learner; a peer variant its own lm.* or bandit.*).
    The kinds, and the keys each allows, are the registry's (``sins_cli.model.kinds``)."""
    from sins_cli.model.kinds import kinds, listed, names

    if not isinstance(v, dict):
        raise ConfigError(f"{key}: must be a mapping with a kind, got {show(v)}")
    kind = v.get("kind")
    if kind not in names():
        raise ConfigError(f"{key}.kind: must be a system kind: {listed()}, got {show(kind)}"
                          f"{suggest(kind, list(names())) if isinstance(kind, str) else ''}")
    spec_keys = kinds()[kind].spec_keys
    _unknown(v, {"kind", *spec_keys}, key, f"key for a {kind} system")
    for section in [k for k in spec_keys if _section_schema(k) is not None and v.get(k) is not None]:
        # a variant's own settings of its section (a frozen learner's sins.learning, an lm variant's start)
        pinned, schema = v[section], _section_schema(section)
        if not isinstance(pinned, dict):
            raise ConfigError(f"{key}.{section}: must be a mapping of {section} settings, got {show(pinned)}")
        _unknown(pinned, hints(schema), f"{key}.{section}", f"{section} setting")
        for k, x in pinned.items():
            if section == "sins":
                check_sins_setting(k, x, f"{key}.sins.{k}")
            else:
                meta = {f.name: dict(f.metadata) for f in dataclasses.fields(schema)}
                check_value(hints(schema)[k], meta[k], x, f"{key}.{section}.{k}")
    if kind == "static":
        for p in PARAM_NAMES:
            if p not in v:
                raise ConfigError(f"{key}.{p}: missing (a static system needs all four parameters)")
            if not _is_num(v[p]):
                raise ConfigError(f"{key}.{p}: must be a finite number, got {show(v[p])}")


def float_keys(cls=SinsConfig, prefix: str = "") -> list[str]:
    """The float keys reached through sections alone (``world.width``, ``params.goal_gain``, ...).

    An integer given for one of them (world.width=60) is stored as a float, so it hashes like
    the default it replaces. Values inside mappings of records (``systems``,
    ``experiment.sequences``) are stored as written, as the results store's hashes always had them.
    """
    out = []
    for f in dataclasses.fields(cls):
        tp = hints(cls)[f.name]
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if dataclasses.is_dataclass(tp):
            out += float_keys(tp, f"{prefix}{f.name}.")
        elif tp is float or (typing.get_origin(tp) in (typing.Union, list) and args == [float]):
            out.append(f"{prefix}{f.name}")
    return out


# --- relations between keys --------------------------------------------------------------------------

def _check_plugins(sections: dict) -> None:
    """``plugins.<name>``: the settings of a registered controller, each a key of its defaults and of
    their type (a number where the default is a number)."""
    from sins_cli.model.kinds import kinds

    for name, section in sections.items():
        kind = kinds().get(name)
        if kind is None or kind.controller is None:
            known = [k.name for k in kinds().values() if k.controller is not None]
            raise ConfigError(f"plugins.{name}: no installed package registers a system {show(name)} (installed: "
                              f"{', '.join(known) or 'none'})")
        if not isinstance(section, dict):
            raise ConfigError(f"plugins.{name}: must be a mapping of its settings, got {show(section)}")
        defaults = kind.controller.settings
        _unknown(section, defaults, f"plugins.{name}", f"setting of {name}")
        for k, v in section.items():
            d = defaults[k]
            if isinstance(d, bool) != isinstance(v, bool) or (_is_num(d) and not _is_num(v)) or \
                    (isinstance(d, str) and not isinstance(v, str)):
                raise ConfigError(f"plugins.{name}.{k}: must be a {type(d).__name__} like its default "
                                  f"{show(d)}, got {show(v)}")


def cross_checks(c: dict, experiments: list[str]) -> None:
    """The checks between keys of a config (plain data) whose every value passed check_section."""
    w, params = c["world"], c["params"]
    if w["radius_min"] > w["radius_max"]:
        raise ConfigError(f"world.radius_min: must be <= world.radius_max ({w['radius_max']}), got {w['radius_min']}")
    for sname, spec in c["systems"].items():
        if spec["kind"] == "static":
            for p in PARAM_NAMES:
                lo, hi = params[p]
                if not lo <= spec[p] <= hi:
                    raise ConfigError(f"systems.{sname}.{p}: must lie in params.{p} [{lo}, {hi}], got {spec[p]}")
    _check_plugins(c.get("plugins") or {})
    systems = c["systems"]
    if c["system"]["name"] not in systems:
        from sins_cli.model.plugins import left_out

        raise ConfigError(left_out(c["system"]["name"]) or
                          f"system: unknown system {show(c['system']['name'])} (known: {', '.join(systems)})")
    runs = {c["system"]["name"], *((c.get("experiment") or {}).get("systems") or [])}  # the systems this run plays
    for where, sins in [(f"systems.{n}.sins" if (systems[n].get("sins") or {}) else "sins",
                         {**c["sins"], **(systems[n].get("sins") or {})})
                        for n in sorted(runs) if n in systems and systems[n].get("kind") == "sins"]:
        if sins.get("create_copies", "one") == "history" and sins.get("memory", "flat") != "flat":
            raise ConfigError(f"{where}.create_copies: history needs sins.memory=flat (the other memories index "
                              f"cases that grow one association at a time), got memory={sins['memory']}")
    init = c["sins"]["initial_system"]
    if init not in systems or systems[init]["kind"] != "static":
        raise ConfigError(f"sins.initial_system: must name a static system, got {show(init)}")
    for i, name in enumerate(c["bandit"]["arms"]):
        if name not in systems or systems[name]["kind"] != "static":
            raise ConfigError(f"bandit.arms[{i}]: must name a static system, got {show(name)}")
    if not c["bandit"]["arms"] and not c["bandit"]["grid"]:
        raise ConfigError("bandit.arms: empty, and so is bandit.grid; the bandit has no arm to play")
    if c["sins"]["control_interval"] > c["max_steps"]:
        raise ConfigError(f"sins.control_interval: must be <= max_steps ({c['max_steps']}), "
                          f"got {c['sins']['control_interval']}")
    formats = c["report"]["formats"]
    if "png" not in formats:
        raise ConfigError(f"report.formats: must list png (the report shows and embeds it), got {show(formats)}")
    if len(set(formats)) != len(formats):
        raise ConfigError(f"report.formats: lists a format twice, got {show(formats)}")
    exe = c["executor"]
    if exe["address"] is not None and exe["name"] != "dask":
        raise ConfigError(f"executor.address: only used with executor=dask (executor is {exe['name']})")
    _check_experiment(c, experiments)
    if w["file"] is None:
        _check_random_worlds(c)


def _check_random_worlds(c: dict) -> None:
    """A random world of this geometry can be generated (start and goal fit, a bounded obstacle count)."""
    w = c["world"]
    span_x, span_y = w["width"] - 2 * w["border"], w["height"] - 2 * w["border"]
    d = w["start_goal_distance"]
    if span_x < 0 or span_y < 0:
        raise ConfigError(f"world.border: leaves no room in a {w['width']} x {w['height']} world, got {w['border']}")
    # place_start_goal draws a random direction and needs |dx| <= span_x and |dy| <= span_y
    lo = math.acos(min(1.0, span_x / d))
    hi = math.asin(min(1.0, span_y / d))
    fraction = max(0.0, hi - lo) / (math.pi / 2)
    if fraction < MIN_DIRECTIONS:
        most = math.hypot(span_x, span_y)
        raise ConfigError(f"world.start_goal_distance: {d} does not fit in the {w['width']} x {w['height']} world "
                          f"with border {w['border']} (keep it well under {most:.1f})")
    from sins_cli.model.world import obstacle_bound

    clutter = max([w["clutter"]] + [seg["clutter"] for segs in c["experiment"]["sequences"].values() for seg in segs])
    n = obstacle_bound(w["width"], w["height"], clutter, w["clutter_definition"], w["radius_min"])
    check_obstacle_count(n, w, "world.radius_min", f"{w['radius_min']} is too small for a {w['width']} x "
                         f"{w['height']} world at clutter {clutter}: it would need up to")


def check_obstacle_count(n: int, w: dict, key: str, what: str) -> None:
    """A world of n obstacles fits what a world may have (D42): ``MAX_OBSTACLES``, and with
    ``world.shortest_path`` ``world.shortest_max_obstacles``; ConfigError('<key>: <what> n
    obstacles, more than ...') otherwise. Checked before a world is generated or built."""
    from sins_cli.model.world import world_memory_bytes

    if n > MAX_OBSTACLES:
        raise ConfigError(f"{key}: {what} {n} obstacles, more than the {MAX_OBSTACLES} a world may have")
    limit = w["shortest_max_obstacles"]
    if w["shortest_path"] and n > limit:
        gb = world_memory_bytes(n, True) / 1e9
        raise ConfigError(f"{key}: {what} {n} obstacles, more than the {limit} a world may have with "
                          f"world.shortest_path=true (its shortest path could need {gb:.3g} GB and takes time as "
                          f"n^3; set world.shortest_path=false or raise world.shortest_max_obstacles)")


def _check_experiment(c: dict, experiments: list[str]) -> None:
    exp = c["experiment"]
    systems = c["systems"]
    resolved = []
    for i, name in enumerate(exp["systems"]):
        if name != "selected" and name not in systems:
            raise ConfigError(f"experiment.systems[{i}]: unknown system {show(name)} (known: selected, "
                              f"{', '.join(systems)}){suggest(name, list(systems))}")
        resolved.append(c["system"]["name"] if name == "selected" else name)
    for name in resolved:
        if resolved.count(name) > 1:
            raise ConfigError(f"experiment.systems: {name} is listed twice")
    for k, values in exp["sins_grid"].items():
        if k not in GRID_KEYS:
            raise ConfigError(f"experiment.sins_grid: only {', '.join(GRID_KEYS)} can be crossed (sweep other keys "
                              f"with `sins run -m`), got {show(k)}")
        for v in values:
            if values.count(v) > 1:
                raise ConfigError(f"experiment.sins_grid.{k}: value {show(v)} is listed twice")
            check_sins_setting(k.split(".", 1)[1], v, f"experiment.sins_grid.{k}")
            if k == "sins.control_interval" and v > c["max_steps"]:
                raise ConfigError(f"experiment.sins_grid.{k}: {v} is more than max_steps ({c['max_steps']})")
    stages = exp["stages"]
    if stages:
        known = [g for g in experiments if g != exp["name"]]
        for i, stage in enumerate(stages):
            if stage not in known or stage == exp["name"]:
                raise ConfigError(f"experiment.stages[{i}]: unknown experiment {show(stage)} (known: "
                                  f"{', '.join(known)}){suggest(stage, known)}")
            if stages.count(stage) > 1:
                raise ConfigError(f"experiment.stages: {stage} is listed twice")
    else:
        if not exp["sequences"]:
            raise ConfigError("experiment.sequences: empty; there is nothing to run")
        if not exp["systems"]:
            raise ConfigError("experiment.systems: empty; there is nothing to run")
