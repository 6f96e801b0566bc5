"""Configuration: Hydra's Compose API plus a typed check of every value.

``compose_config(overrides)`` builds the config from ``conf/`` and the shell's
overrides, the way ``sins run experiment=set2 sins.max_cases=30`` gives them,
and checks it completely before anything runs:

1. each override's syntax (Hydra's own parser), its key (no ``~`` deletions, no
   ``hydra.*``, no sweep without ``-m``) and, for a group (``world``, ``robot``,
   ``system``, ``experiment``, ``executor``), that the option exists;
2. the composition itself (unknown keys, ``+`` on an existing key, ...);
3. every interpolation resolves;
4. ``validate``: the resolved config against ``SCHEMA`` (every key known, of its
   type and in its range; nothing missing) and the checks between keys
   (parameter ranges min < max, static systems inside them, the start-goal
   distance fits the world, the experiment's systems, grid and stages exist...);
5. ``check_inputs``: the world file (``world.file``) and the initial case library
   (``sins.initial_cases``) are loaded and checked here, in the parent, so a bad
   file fails before any task runs.

Every failure raises ``ConfigError`` with ``<key>: <what is wrong>``; the CLI
prints ``error: <that>`` on one line and exits 2. The documented ranges are the
constants below (``MAX_*``, ``CLUTTER_MAX``).
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import json
import math
import re
from importlib import resources
from pathlib import Path

from omegaconf import DictConfig, OmegaConf, open_dict


class ConfigError(ValueError):
    """A configuration a user got wrong; str() is '<key>: <what is wrong>'."""


# documented ranges (README "What is validated, and how to resume")
CLUTTER_MAX = 0.9          # world.clutter and every sequence's clutter lie in [0, 0.9]
MAX_WORLDS = 1_000_000     # worlds per segment
MAX_REPLICATIONS = 10_000
MAX_STEPS = 1_000_000      # max_steps (a trace buffer holds max_steps + 1 rows)
MAX_CASES = 1_000          # sins.max_cases and sins.max_size
MAX_CONTROL_INTERVAL = 1_000
MAX_ATTEMPTS = 10_000_000  # world.max_attempts
MAX_WORKERS = 1_024        # executor.workers
MAX_OBSTACLES = 100_000    # obstacles a random world may need at the largest clutter
MIN_DIRECTIONS = 0.05      # fraction of directions in which start and goal must fit
GROUPS = ("world", "robot", "system", "experiment", "executor")
PARAM_NAMES = ("obstacle_gain", "goal_gain", "noise_gain", "noise_persistence")
GRID_KEYS = ("sins.max_cases", "sins.max_size", "sins.control_interval")


def conf_dir() -> Path:
    """The ``conf/`` directory: the repository's own when run from a checkout,
    else the copy installed with the package."""
    here = Path(__file__).resolve().parents[2] / "conf"
    if (here / "config.yaml").is_file():
        return here
    return Path(str(resources.files("sins_cli.conf")))


def group_options(group: str) -> list[str]:
    """The options of a config group (``conf/<group>/*.yaml``)."""
    return sorted(p.stem for p in (conf_dir() / group).glob("*.yaml"))


def _show(value, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def label(text) -> str:
    """How a user's argument is named in a message: as typed, or quoted when it is empty,
    has spaces at its ends or characters that do not print."""
    text = str(text)
    if text and text == text.strip() and text.isprintable() and len(text) <= 60:
        return text
    return _show(text)


def _first_line(text: str) -> str:
    lines = [ln.strip() for ln in str(text).strip().splitlines() if ln.strip()]
    return lines[0] if lines else ""


def _suggest(word: str, options) -> str:
    close = difflib.get_close_matches(str(word), [str(o) for o in options], n=1)
    return f" (did you mean {close[0]}?)" if close else ""


# --- overrides -------------------------------------------------------------------------------------

_PARSER = []


def _parser():
    from hydra.core.override_parser.overrides_parser import OverridesParser

    if not _PARSER:
        _PARSER.append(OverridesParser.create())
    return _PARSER[0]


def parse_override(text: str):
    """Hydra's parse of one override; raises ConfigError('<key>: ...') when malformed."""
    if not isinstance(text, str):
        raise ConfigError(f"overrides: {_show(text)} is not a key=value string")
    key_text = text.split("=", 1)[0]
    if "=" not in text:
        raise ConfigError(f"{label(text)}: not a key=value override")
    if not key_text.strip().lstrip("+~"):
        raise ConfigError(f"{label(text)}: no key before '='")
    try:
        return _parser().parse_override(text)
    except Exception as exc:  # Hydra's grammar errors come in several types
        detail = _first_line(exc) or type(exc).__name__
        raise ConfigError(f"{label(key_text)}: cannot parse the override {_show(text)} ({detail})") from None


def check_overrides(overrides: list[str], sweep: bool = False) -> None:
    """Check each override before composing (see the module docstring, step 1)."""
    for text in overrides:
        ov = parse_override(text)
        key = ov.key_or_group
        if ov.is_delete():
            raise ConfigError(f"{key}: deleting a setting (~) is not supported; set it instead")
        if ov.package is not None:
            raise ConfigError(f"{key}: package overrides (@) are not supported")
        if key == "hydra" or key.startswith(("hydra.", "hydra/")):
            raise ConfigError(f"{key}: sins does not use Hydra's own settings (hydra.*)")
        if ov.is_sweep_override() and not sweep:
            raise ConfigError(f"{key}: {_show(text.split('=', 1)[1])} is a sweep; sweeps run with `sins run -m`")
        if key in GROUPS:
            options = group_options(key)
            if ov.is_sweep_override():
                values = list(ov.sweep_string_iterator())
            else:
                values = [ov.value()]
            for v in values:
                if not isinstance(v, str) or v not in options:
                    raise ConfigError(f"{key}: unknown {key} {_show(v)} (known: {', '.join(options)})"
                                      f"{_suggest(v, options)}")


def _compose_error(exc: Exception, overrides: list[str]) -> ConfigError:
    text = str(exc)
    cause = str(exc.__cause__ or "")
    key = _override_key_of(exc, overrides)
    m = re.search(r"Key '([^']*)' is not in struct", cause + " " + text)
    if m:
        full = re.search(r"full_key: (\S+)", cause)
        k = full.group(1) if full else key
        parent = k.rsplit(".", 1)[0] if "." in k else ""
        return ConfigError(f"{k}: unknown key{_suggest_key(k, parent)}")
    m = re.search(r"An item is already at '([^']*)'", text)
    if m:
        return ConfigError(f"{m.group(1)}: already exists; set it without the '+' prefix")
    msg = _first_line(text) or type(exc).__name__
    detail = _first_line(cause)
    if detail and detail not in msg:
        msg = f"{msg} ({detail})"
    return ConfigError(f"{key}: {msg}")


def _suggest_key(full_key: str, parent: str) -> str:
    try:
        cfg = _compose_raw([])
        node = OmegaConf.select(cfg, parent) if parent else cfg
        if isinstance(node, DictConfig):
            leaf = full_key.rsplit(".", 1)[-1]
            close = difflib.get_close_matches(leaf, [str(k) for k in node.keys()], n=1)
            if close:
                return f" (did you mean {parent + '.' if parent else ''}{close[0]}?)"
    except Exception:  # a suggestion is a nicety, never a second error
        pass
    return ""


def _override_key_of(exc: Exception, overrides: list[str]) -> str:
    text = str(exc) + " " + str(exc.__cause__ or "")
    for ov in overrides:
        key = ov.split("=", 1)[0].lstrip("+~")
        if key and (f"'{key}'" in text or f"{key}=" in text or f" {key}" in text):
            return key
    for ov in overrides:
        key = ov.split("=", 1)[0].lstrip("+~")
        if key.split(".")[-1] and key.split(".")[-1] in text:
            return key
    return "overrides"


def _hydra_compose(overrides: list[str]) -> DictConfig:
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
            return compose(config_name="config", overrides=list(overrides))
    finally:
        GlobalHydra.instance().clear()


_GROUP_CFG: dict[tuple, DictConfig] = {}


def _split_groups(overrides: list[str]) -> tuple[tuple, list[str]]:
    """(the group overrides, last one per group, in a canonical order; the other overrides in order)."""
    groups: dict[str, str] = {}
    rest = []
    for o in overrides:
        k = o.split("=", 1)[0]
        if k.lstrip("+~") in GROUPS or "/" in k:
            groups[k] = o
        else:
            rest.append(o)
    return tuple(sorted(groups.values())), rest


def _plain_option(group: str, option) -> dict | None:
    """A group option file that is plain data for its own node (no defaults list, no @package)."""
    if not isinstance(option, str) or group == "experiment":
        return None
    path = conf_dir() / group / f"{option}.yaml"
    try:
        text = path.read_text()
    except OSError:
        return None
    if "@package" in text:
        return None
    data = OmegaConf.to_container(OmegaConf.create(text))
    return data if isinstance(data, dict) and "defaults" not in data else None


_DEFAULTS: dict[str, str] = {}


def _default_choices() -> dict:
    if not _DEFAULTS:
        for entry in OmegaConf.to_container(OmegaConf.load(conf_dir() / "config.yaml")).get("defaults", []):
            if isinstance(entry, dict):
                _DEFAULTS.update({str(k): v for k, v in entry.items()})
    return _DEFAULTS


def _group_config(groups: tuple) -> DictConfig:
    """Hydra's composition for these group choices, cached. A choice of a plain group (such as
    system=static15, a file holding only its own node) is applied by replacing that node when the
    rest of the composition left the node exactly as the default option wrote it: the same
    result as Hydra's, without composing again for every system of a grid."""
    if groups in _GROUP_CFG:
        return _GROUP_CFG[groups]
    rest, swaps = [], []
    for g in groups:
        ov = _parser().parse_override(g)
        group = g.split("=", 1)[0]
        option = ov.value() if group in GROUPS else None
        data = _plain_option(group, option)
        default = _plain_option(group, _default_choices().get(group)) if data is not None else None
        if data is not None and default is not None:
            swaps.append((group, data, default))
        else:
            rest.append(g)
    if tuple(rest) not in _GROUP_CFG:
        _GROUP_CFG[tuple(rest)] = _hydra_compose(rest)
    base = _GROUP_CFG[tuple(rest)]
    if not swaps:
        return base
    cfg = copy.deepcopy(base)
    for group, data, default in swaps:
        if OmegaConf.to_container(cfg[group], resolve=False) != default:
            cfg = _hydra_compose(list(groups))  # another group touched the node: let Hydra merge
            break
        with open_dict(cfg):
            cfg[group] = data
    OmegaConf.set_struct(cfg, True)
    _GROUP_CFG[groups] = cfg
    return cfg


def _compose_raw(overrides: list[str]) -> DictConfig:
    """What Hydra's compose gives for these overrides. Hydra composes the defaults list from
    the group choices, then applies the other overrides to it; the first part is cached per
    group choice (a compose costs ~0.1 s and a grid plan needs dozens), the second is Hydra's
    own code."""
    groups, rest = _split_groups(overrides)
    try:
        from hydra._internal.config_loader_impl import ConfigLoaderImpl
    except ImportError:  # pragma: no cover - another Hydra layout: compose every time
        return _hydra_compose(overrides)
    cfg = copy.deepcopy(_group_config(groups))
    if rest:
        ConfigLoaderImpl._apply_overrides_to_config(_parser().parse_overrides(rest), cfg)
    return cfg


_CACHE: dict[tuple, DictConfig] = {}


def compose_config(overrides: list[str] | None = None) -> DictConfig:
    """Compose the config from ``conf/`` with Hydra overrides and check it all
    (values and input files); raises ConfigError('<key>: <what is wrong>')."""
    overrides = list(overrides or [])
    key = tuple(overrides)
    cfg = _CACHE.get(key)
    if cfg is None:
        check_overrides(overrides)
        try:
            cfg = _compose_raw(overrides)
        except ConfigError:
            raise
        except Exception as exc:  # Hydra and OmegaConf raise many types for bad compositions
            raise _compose_error(exc, overrides) from None
        _resolve(cfg, overrides)
        validate(cfg, _base_of(overrides))
        if len(_CACHE) > 256:
            _CACHE.clear()
        _CACHE[key] = cfg
    cfg = copy.deepcopy(cfg)
    check_inputs(cfg, explicit=_explicit_keys(overrides))
    return cfg


_BASE_CACHE: dict[tuple, dict] = {}


def _base_of(overrides: list[str]) -> dict:
    """The config with the same group choices and no other override, as plain data."""
    groups, _ = _split_groups(overrides)
    if groups not in _BASE_CACHE:
        _BASE_CACHE[groups] = OmegaConf.to_container(_group_config(groups), resolve=False)
    return _BASE_CACHE[groups]


def _explicit_keys(overrides: list[str]) -> set[str]:
    return {o.split("=", 1)[0].lstrip("+~") for o in overrides if isinstance(o, str)}


def _resolve(cfg: DictConfig, overrides: list[str] = ()) -> None:
    try:
        OmegaConf.resolve(cfg)
    except Exception as exc:  # OmegaConf's errors, or a resolver's own
        key = getattr(exc, "full_key", None)
        if not key:
            keys = [o.split("=", 1)[0].lstrip("+") for o in overrides if "${" in o.split("=", 1)[-1]]
            key = keys[0] if keys else "config"
        detail = _first_line(exc) or type(exc).__name__
        raise ConfigError(f"{key}: cannot resolve an interpolation ({detail})") from None


# --- the schema ------------------------------------------------------------------------------------

def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v) -> bool:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


class Int:
    def __init__(self, lo: int, hi: int | None = None):
        self.lo, self.hi = lo, hi

    def __call__(self, v, key):
        if not _is_int(v):
            raise ConfigError(f"{key}: must be an integer, got {_show(v)}")
        if v < self.lo or (self.hi is not None and v > self.hi):
            rng = f">= {self.lo}" + (f" and <= {self.hi}" if self.hi is not None else "")
            raise ConfigError(f"{key}: must be {rng}, got {v}")


class Num:
    def __init__(self, lo: float, hi: float | None = None, incl: bool = True, optional: bool = False):
        self.lo, self.hi, self.incl, self.optional = lo, hi, incl, optional

    def __call__(self, v, key):
        if v is None and self.optional:
            return
        if not _is_num(v):
            raise ConfigError(f"{key}: must be a finite number{' or null' if self.optional else ''}, got {_show(v)}")
        if (v < self.lo if self.incl else v <= self.lo) or (self.hi is not None and v > self.hi):
            rng = f"{'>=' if self.incl else '>'} {self.lo}" + (f" and <= {self.hi}" if self.hi is not None else "")
            raise ConfigError(f"{key}: must be {rng}, got {v}")


class Bool:
    def __call__(self, v, key):
        if not isinstance(v, bool):
            raise ConfigError(f"{key}: must be true or false, got {_show(v)}")


class Choice:
    def __init__(self, *options: str):
        self.options = options

    def __call__(self, v, key):
        if not isinstance(v, str) or v not in self.options:
            raise ConfigError(f"{key}: must be one of {', '.join(self.options)}, got {_show(v)}"
                              f"{_suggest(v, self.options) if isinstance(v, str) else ''}")


_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+\-\[\]=,]{0,199}$")


class Name:
    """A label that becomes part of a file or directory name."""

    def __call__(self, v, key):
        if not isinstance(v, str) or not _NAME.match(v):
            raise ConfigError(f"{key}: must be a name of letters, digits and . _ + - [ ] = , (starting with a "
                              f"letter or digit, at most 200 characters), got {_show(v)}")


class PathStr:
    def __init__(self, optional: bool = False):
        self.optional = optional

    def __call__(self, v, key):
        if v is None and self.optional:
            return
        if not isinstance(v, str) or not v.strip() or "\0" in v:
            raise ConfigError(f"{key}: must be a non-empty path{' or null' if self.optional else ''}, got {_show(v)}")


_ADDRESS = re.compile(r"^(?:(?P<scheme>tcp|tls|ws|wss|ucx|inproc)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[^\s/:\[\]]+)"
                      r"(?::(?P<port>\d{1,5}))?$")


class Address:
    def __call__(self, v, key):
        if v is None:
            return
        m = _ADDRESS.match(v) if isinstance(v, str) else None
        if m is None or (m.group("port") is not None and not 0 < int(m.group("port")) < 65536):
            raise ConfigError(f"{key}: must be a dask scheduler address like tcp://host:8786, or null, got {_show(v)}")


class Range:
    def __call__(self, v, key):
        if not (isinstance(v, list) and len(v) == 2 and all(_is_num(x) for x in v)):
            raise ConfigError(f"{key}: must be [min, max] of two finite numbers, got {_show(v)}")
        if not v[0] < v[1]:
            raise ConfigError(f"{key}: min must be < max, got [{v[0]}, {v[1]}]")


class ListOf:
    def __init__(self, item, nonempty: bool = False, what: str = "a list"):
        self.item, self.nonempty, self.what = item, nonempty, what

    def __call__(self, v, key):
        if not isinstance(v, list):
            raise ConfigError(f"{key}: must be {self.what}, got {_show(v)}")
        if self.nonempty and not v:
            raise ConfigError(f"{key}: must not be empty")
        for i, x in enumerate(v):
            _walk(self.item, x, f"{key}[{i}]")


class MapOf:
    def __init__(self, value, name=None, what: str = "a mapping"):
        self.value, self.name, self.what = value, name or Name(), what

    def __call__(self, v, key):
        if not isinstance(v, dict):
            raise ConfigError(f"{key}: must be {self.what}, got {_show(v)}")
        for k, x in v.items():
            self.name(k, f"{key} (key {_show(k)})")
            _walk(self.value, x, f"{key}.{k}")


class Scalar:
    def __call__(self, v, key):
        if isinstance(v, (dict, list)) or v is None:
            raise ConfigError(f"{key}: must be a single value, got {_show(v)}")


class Any_:
    def __call__(self, v, key):
        return None


class SystemSpec:
    def __call__(self, v, key):
        if not isinstance(v, dict):
            raise ConfigError(f"{key}: must be a mapping with a kind, got {_show(v)}")
        kind = v.get("kind")
        if kind not in ("static", "random", "sins"):
            raise ConfigError(f"{key}.kind: must be static, random or sins, got {_show(kind)}")
        allowed = {"kind", *PARAM_NAMES} if kind == "static" else ({"kind", "sins"} if kind == "sins" else {"kind"})
        for k in v:
            if k not in allowed:
                raise ConfigError(f"{key}.{k}: unknown key for a {kind} system{_suggest(k, allowed)}")
        if kind == "sins" and v.get("sins") is not None:
            # a SINS variant: sins.* settings this system always runs with (e.g. a frozen learner)
            pinned = v["sins"]
            if not isinstance(pinned, dict):
                raise ConfigError(f"{key}.sins: must be a mapping of sins settings, got {_show(pinned)}")
            for k, x in pinned.items():
                if k not in SCHEMA["sins"]:
                    raise ConfigError(f"{key}.sins.{k}: unknown sins setting{_suggest(k, list(SCHEMA['sins']))}")
                _walk(SCHEMA["sins"][k], x, f"{key}.sins.{k}")
        if kind == "static":
            for p in PARAM_NAMES:
                if p not in v:
                    raise ConfigError(f"{key}.{p}: missing (a static system needs all four parameters)")
                if not _is_num(v[p]):
                    raise ConfigError(f"{key}.{p}: must be a finite number, got {_show(v[p])}")


_SEGMENT = {"clutter": Num(0.0, CLUTTER_MAX), "worlds": Int(1, MAX_WORLDS)}

SCHEMA = {
    "seed": Int(0),
    "worlds": Int(1, MAX_WORLDS),
    "replications": Int(1, MAX_REPLICATIONS),
    "max_steps": Int(1, MAX_STEPS),
    "results_dir": PathStr(),
    "reports_dir": PathStr(),
    "overwrite": Bool(),
    "quiet": Bool(),
    "params": {name: Range() for name in PARAM_NAMES},
    "systems": MapOf(SystemSpec(), what="a mapping of system name -> {kind, ...}"),
    "sins": {
        "max_cases": Int(1, MAX_CASES), "max_size": Int(1, MAX_CASES),
        "control_interval": Int(1, MAX_CONTROL_INTERVAL),
        "alpha": Num(0.0), "beta": Num(0.0), "lam": Num(0.0, 1.0),
        "rho_velocity": Choice("text", "literal"), "reinforce_weights": Choice("printed", "recency"),
        "reinforce_align": Choice("next", "printed"), "good_motion": Num(0.0, 1.0),
        "learning": Bool(), "initial_cases": PathStr(optional=True), "initial_system": Name(),
        "retrieval": Choice("incremental", "exhaustive"), "save_cases": Bool(),
        "explore": Bool(), "extend": Bool(), "explore_range": Choice("case", "full"),
        "create_min_uses": Int(1, MAX_STEPS), "replacement": Choice("none", "least_used"),
    },
    "estimators": {"ratio_over": Choice("solved", "all")},
    "trace": {"worlds": ListOf(Int(0), what="a list of world indices")},
    "world": {
        "clutter": Num(0.0, CLUTTER_MAX),
        "clutter_definition": Choice("occupied_over_free", "occupied_over_total"),
        "width": Num(0.0, incl=False), "height": Num(0.0, incl=False),
        "start_goal_distance": Num(0.0, incl=False), "border": Num(0.0),
        "start_goal_clearance": Num(0.0), "radius_min": Num(0.0, incl=False), "radius_max": Num(0.0, incl=False),
        "allow_overlap": Bool(), "max_attempts": Int(1, MAX_ATTEMPTS), "file": PathStr(optional=True),
    },
    "robot": {
        "max_step": Num(0.0, incl=False), "safety_margin": Num(0.0), "sphere_of_influence": Num(0.0, incl=False),
        "goal_radius": Num(0.0, incl=False), "sensor_range": Num(0.0), "density_norm": Num(0.0, incl=False),
        "collision_distance": Num(0.0, optional=True),
    },
    "system": {"name": Name()},
    "experiment": {
        "name": Name(),
        "sequences": MapOf(ListOf(_SEGMENT, nonempty=True, what="a list of {clutter, worlds} segments"),
                           what="a mapping of sequence label -> segments"),
        "systems": ListOf(Name(), what="a list of system names"),
        "sins_grid": MapOf(ListOf(Scalar(), nonempty=True, what="a list of values"), name=Any_(),
                           what="a mapping of key -> list of values"),
        "world_stream": PathStr(optional=True),
        "stages": ListOf(Name(), what="a list of experiment names"),
    },
    "executor": {"name": Choice("serial", "local", "dask"), "workers": Int(0, MAX_WORKERS), "address": Address()},
}


_OPEN = object()  # a schema leaf: any value (its own checker decides)


def _walk(schema, value, key: str, base=_OPEN) -> None:
    """Check ``value`` against ``schema``; keys the schema does not name are checked against
    ``base`` (the config composed from conf/ with the same groups but no other override):
    known there, of the same type; absent there, unknown."""
    if isinstance(schema, dict):
        if not isinstance(value, dict):
            keys = list(schema)
            names = ", ".join(keys[:4]) + (", ..." if len(keys) > 4 else "")
            raise ConfigError(f"{key}: must be a mapping (of {names}), got {_show(value)}")
        prefix = f"{key}." if key else ""
        for k in value:
            if k not in schema and (base is _OPEN or not isinstance(base, dict) or k not in base):
                if base is _OPEN:
                    continue
                known = list(schema) + [b for b in (base if isinstance(base, dict) else {}) if b not in schema]
                raise ConfigError(f"{prefix}{k}: unknown key{_suggest(k, known)}")
        for k, sub in schema.items():
            if k not in value:
                raise ConfigError(f"{prefix}{k}: missing")
            _walk(sub, value[k], f"{prefix}{k}", base.get(k, _OPEN) if isinstance(base, dict) else _OPEN)
        if isinstance(base, dict):
            for k in value:
                if k not in schema:
                    _like(base[k], value[k], f"{prefix}{k}")
    else:
        schema(value, key)


def _like(default, v, key: str) -> None:
    """A key the schema does not name (added to conf/ by another part of the project): the type of its default."""
    if default is None:
        return
    if isinstance(default, bool):
        Bool()(v, key)
    elif isinstance(default, int):
        if not _is_int(v):
            raise ConfigError(f"{key}: must be an integer, got {_show(v)}")
    elif isinstance(default, float):
        if not _is_num(v):
            raise ConfigError(f"{key}: must be a finite number, got {_show(v)}")
    elif isinstance(default, str):
        if not isinstance(v, str):
            raise ConfigError(f"{key}: must be a string, got {_show(v)}")
    elif isinstance(default, list):
        if not isinstance(v, list):
            raise ConfigError(f"{key}: must be a list, got {_show(v)}")
    elif isinstance(default, dict):
        if not isinstance(v, dict):
            raise ConfigError(f"{key}: must be a mapping, got {_show(v)}")
        for k in v:
            if k not in default:
                raise ConfigError(f"{key}.{k}: unknown key{_suggest(k, list(default))}")
        for k in default:
            if k not in v:
                raise ConfigError(f"{key}.{k}: missing")
            _like(default[k], v[k], f"{key}.{k}")


# float-typed keys: an integer given for them (world.width=60) is stored as a float, so it hashes
# like the default it replaces
_FLOAT_KEYS = tuple(f"{sect}.{k}" for sect in ("world", "robot", "sins") for k, c in SCHEMA[sect].items()
                    if isinstance(c, Num))


def validate(cfg, base: dict | None = None) -> None:
    """Check every value and the relations between them; raises ConfigError('<key>: <what is wrong>').

    ``base`` is the config composed with the same groups and no other override
    (plain data); with it, keys conf/ does not define are unknown and keys the
    schema does not name are type-checked against their default."""
    if isinstance(cfg, DictConfig):
        try:
            data = OmegaConf.to_container(cfg, resolve=True)
        except Exception as exc:
            raise ConfigError(f"{getattr(exc, 'full_key', None) or 'config'}: {_first_line(exc)}") from None
    else:
        data = cfg
    _walk(SCHEMA, data, "", _OPEN if base is None else base)
    _cross_checks(data)
    if isinstance(cfg, DictConfig):
        for key in _FLOAT_KEYS:
            sect, k = key.split(".")
            if _is_int(data[sect][k]):
                OmegaConf.update(cfg, key, float(data[sect][k]), force_add=False)
        for name in PARAM_NAMES:
            rng = data["params"][name]
            if any(_is_int(x) for x in rng):
                OmegaConf.update(cfg, f"params.{name}", [float(x) for x in rng], force_add=False)


def _cross_checks(c: dict) -> None:
    w, params = c["world"], c["params"]
    if w["radius_min"] > w["radius_max"]:
        raise ConfigError(f"world.radius_min: must be <= world.radius_max ({w['radius_max']}), got {w['radius_min']}")
    for name in ("obstacle_gain", "goal_gain", "noise_gain"):
        if params[name][0] < 0:
            raise ConfigError(f"params.{name}: min must be >= 0, got {params[name][0]}")
    if params["noise_persistence"][0] < 1:
        raise ConfigError("params.noise_persistence: min must be >= 1 step")
    for sname, spec in c["systems"].items():
        if spec["kind"] == "static":
            for p in PARAM_NAMES:
                lo, hi = params[p]
                if not lo <= spec[p] <= hi:
                    raise ConfigError(f"systems.{sname}.{p}: must lie in params.{p} [{lo}, {hi}], got {spec[p]}")
    systems = c["systems"]
    if c["system"]["name"] not in systems:
        raise ConfigError(f"system: unknown system {_show(c['system']['name'])} (known: {', '.join(systems)})")
    init = c["sins"]["initial_system"]
    if init not in systems or systems[init]["kind"] != "static":
        raise ConfigError(f"sins.initial_system: must name a static system, got {_show(init)}")
    if c["sins"]["control_interval"] > c["max_steps"]:
        raise ConfigError(f"sins.control_interval: must be <= max_steps ({c['max_steps']}), "
                          f"got {c['sins']['control_interval']}")
    exe = c["executor"]
    if exe["address"] is not None and exe["name"] != "dask":
        raise ConfigError(f"executor.address: only used with executor=dask (executor is {exe['name']})")
    _check_experiment(c)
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
    from sins_cli.model.world import covered_fraction

    clutters = [w["clutter"]] + [seg["clutter"] for segs in c["experiment"]["sequences"].values() for seg in segs]
    covered = covered_fraction(max(clutters), w["clutter_definition"])
    n = covered * w["width"] * w["height"] / (math.pi * w["radius_min"] ** 2)
    if n > MAX_OBSTACLES:
        raise ConfigError(f"world.radius_min: {w['radius_min']} is too small for a {w['width']} x {w['height']} "
                          f"world at clutter {max(clutters)}: up to {n:.3g} obstacles (at most {MAX_OBSTACLES})")


def _check_experiment(c: dict) -> None:
    exp = c["experiment"]
    systems = c["systems"]
    resolved = []
    for i, name in enumerate(exp["systems"]):
        if name != "selected" and name not in systems:
            raise ConfigError(f"experiment.systems[{i}]: unknown system {_show(name)} (known: selected, "
                              f"{', '.join(systems)}){_suggest(name, list(systems))}")
        resolved.append(c["system"]["name"] if name == "selected" else name)
    for name in resolved:
        if resolved.count(name) > 1:
            raise ConfigError(f"experiment.systems: {name} is listed twice")
    for k, values in exp["sins_grid"].items():
        if k not in GRID_KEYS:
            raise ConfigError(f"experiment.sins_grid: only {', '.join(GRID_KEYS)} can be crossed (sweep other keys "
                              f"with `sins run -m`), got {_show(k)}")
        for v in values:
            if values.count(v) > 1:
                raise ConfigError(f"experiment.sins_grid.{k}: value {_show(v)} is listed twice")
            SCHEMA["sins"][k.split(".", 1)[1]](v, f"experiment.sins_grid.{k}")
            if k == "sins.control_interval" and v > c["max_steps"]:
                raise ConfigError(f"experiment.sins_grid.{k}: {v} is more than max_steps ({c['max_steps']})")
    stages = exp["stages"]
    if stages:
        known = [g for g in group_options("experiment") if g != exp["name"]]
        for i, stage in enumerate(stages):
            if stage not in known or stage == exp["name"]:
                raise ConfigError(f"experiment.stages[{i}]: unknown experiment {_show(stage)} (known: "
                                  f"{', '.join(known)}){_suggest(stage, known)}")
            if stages.count(stage) > 1:
                raise ConfigError(f"experiment.stages: {stage} is listed twice")
    else:
        if not exp["sequences"]:
            raise ConfigError("experiment.sequences: empty; there is nothing to run")
        if not exp["systems"]:
            raise ConfigError("experiment.systems: empty; there is nothing to run")


# --- input files ------------------------------------------------------------------------------------

_INPUT_CACHE: dict[tuple, object] = {}


def _file_digest(path: str, key: str) -> str:
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ConfigError(f"{key}: cannot read {path!r}: {exc.strerror or exc}") from None
    return hashlib.sha256(data).hexdigest()


def check_inputs(cfg, explicit: set[str] | frozenset = frozenset()) -> None:
    """Load and check ``world.file`` and ``sins.initial_cases`` (in this process, before any task).

    A world file brings its own size: ``world.width`` / ``world.height`` are set from it
    unless given explicitly, in which case they must agree.
    """
    wf = cfg.world.file
    if wf is not None:
        world = load_world_checked(wf)
        for dim in ("width", "height"):
            have, want = float(getattr(world, dim)), float(cfg.world[dim])
            if have != want:
                if f"world.{dim}" in explicit:
                    raise ConfigError(f"world.{dim}: the world file {wf!r} has {dim} {have}, not {want}")
                OmegaConf.update(cfg, f"world.{dim}", have, force_add=False)
    ic = cfg.sins.initial_cases
    if ic is not None:
        load_library_checked(ic, int(cfg.sins.max_cases), int(cfg.sins.max_size))


def load_world_checked(path: str):
    """load_world for ``world.file``: ConfigError on any problem; cached by content."""
    from sins_cli.model.world import WorldFileError, world_from_bytes

    digest = _file_digest(path, "world.file")
    key = ("world", digest)
    if key not in _INPUT_CACHE:
        try:
            _INPUT_CACHE[key] = world_from_bytes(Path(path).read_bytes(), path)
        except WorldFileError as exc:
            raise ConfigError(f"world.file: {exc}") from None
        except OSError as exc:
            raise ConfigError(f"world.file: cannot read {path!r}: {exc.strerror or exc}") from None
    return _INPUT_CACHE[key]


def load_library_checked(path: str, max_cases: int, max_size: int):
    """load_library for ``sins.initial_cases``: ConfigError on any problem."""
    from sins_cli.model.library import CaseFileError, load_library

    key = ("cases", _file_digest(path, "sins.initial_cases"), max_cases, max_size)
    if key not in _INPUT_CACHE:
        try:
            _INPUT_CACHE[key] = load_library(path, max_cases, max_size)
        except CaseFileError as exc:
            raise ConfigError(f"sins.initial_cases: {exc}") from None
    if len(_INPUT_CACHE) > 64:
        _INPUT_CACHE.clear()
    return _INPUT_CACHE.get(key)


def settings_of(cfg) -> dict:
    """The resolved config as plain Python data (what the workers receive).

    With a world file or an initial case library, the file's sha256 rides along
    (``world.file_sha256``, ``sins.initial_cases_sha256``), so a task's config
    hash changes when the file's content does.
    """
    data = OmegaConf.to_container(cfg, resolve=True)
    data["system"] = {"name": cfg.system.name, **data["systems"][cfg.system.name]}
    # a SINS variant's own sins settings win over the shared ones (and over an experiment's grid)
    data["sins"].update(data["system"].get("sins") or {})
    if data["world"].get("file"):
        data["world"]["file_sha256"] = _file_digest(data["world"]["file"], "world.file")
    if data["sins"].get("initial_cases"):
        data["sins"]["initial_cases_sha256"] = _file_digest(data["sins"]["initial_cases"], "sins.initial_cases")
    return data


def config_hash(data) -> str:
    """A short stable hash of plain config data."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
