"""Configuration: Hydra's Compose API over ``conf/``, then a typed check of every value.

``compose_config(overrides)`` builds the config from ``conf/`` and the shell's
overrides, the way ``sins run experiment=set2 sins.max_cases=30`` gives them,
and checks it completely before anything runs:

1. each override's syntax (Hydra's own parser), its key (no ``~`` deletions, no
   ``hydra.*``, no sweep without ``-m``) and, for a group (``world``, ``robot``,
   ``system``, ``experiment``, ``executor``), that the option exists;
2. the composition itself (unknown keys, ``+`` on an existing key, ...);
3. every interpolation resolves;
4. ``validate``: the resolved config against the fields of ``schema.py`` (every key
   known, of its type and in its range; nothing missing) and the checks between keys
   (``checks.py``);
5. ``check_inputs``: the world file (``world.file``) and the initial case library
   (``sins.initial_cases``) are loaded and checked here, in the parent, so a bad
   file fails before any task runs (``inputs.py``).

Every failure raises ``ConfigError`` with ``<key>: <what is wrong>``; the CLI
prints ``error: <that>`` on one line and exits 2.
"""

from __future__ import annotations

import copy
import hashlib
import json
import re
from importlib import resources
from pathlib import Path

from omegaconf import DictConfig, ListConfig, OmegaConf, open_dict

from sins_cli.config.checks import _is_int, check_section, cross_checks, float_keys
from sins_cli.config.errors import ConfigError, first_line, label, show, suggest
from sins_cli.config.inputs import check_inputs, file_digest, load_suite_checked
from sins_cli.config.schema import GROUPS, SinsConfig, register


def conf_dir() -> Path:
    """The ``conf/`` directory: the repository's own when run from a checkout,
    else the copy installed with the package."""
    here = Path(__file__).resolve().parents[2] / "conf"
    if (here / "config.yaml").is_file():
        return here
    return Path(str(resources.files("sins_cli.conf")))


def group_options(group: str) -> list[str]:
    """The options of a config group (``conf/<group>/*.yaml``; for ``system``, also the systems the
    installed packages register, ``model.plugins``)."""
    found = {p.stem for p in (conf_dir() / group).glob("*.yaml")}
    if group == "system":
        found |= set(_plugin_defaults())
    return sorted(found)


def _plugin_defaults() -> dict:
    """{system name: its settings' defaults} of every controller an installed package registers."""
    from sins_cli.model.kinds import kinds

    return {k.name: dict(k.controller.settings) for k in kinds().values() if k.controller is not None}


def _with_plugins(cfg: DictConfig) -> DictConfig:
    """A composed config with every registered controller's system (``systems.<name>: {kind: <name>}``)
    and its settings' defaults (``plugins.<name>``), unless the config has its own."""
    extra = _plugin_defaults()
    if not extra:
        return cfg
    with open_dict(cfg):
        for name, defaults in extra.items():
            if name not in cfg.systems:
                cfg.systems[name] = {"kind": name}
            if name not in cfg.plugins:
                cfg.plugins[name] = defaults
            # a peers experiment compares SINS with every navigator installed
            if cfg.experiment.get("report") == "peers" and cfg.experiment.get("systems") is not None \
                    and name not in cfg.experiment.systems:
                cfg.experiment.systems.append(name)
    return cfg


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
        raise ConfigError(f"overrides: {show(text)} is not a key=value string")
    key_text = text.split("=", 1)[0]
    if "=" not in text:
        raise ConfigError(f"{label(text)}: not a key=value override")
    if not key_text.strip().lstrip("+~"):
        raise ConfigError(f"{label(text)}: no key before '='")
    try:
        return _parser().parse_override(text)
    except Exception as exc:  # Hydra's grammar errors come in several types
        detail = first_line(exc) or type(exc).__name__
        raise ConfigError(f"{label(key_text)}: cannot parse the override {show(text)} ({detail})") from None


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
            raise ConfigError(f"{key}: {show(text.split('=', 1)[1])} is a sweep; sweeps run with `sins run -m`")
        if key in GROUPS:
            options = group_options(key)
            if ov.is_sweep_override():
                values = list(ov.sweep_string_iterator())
            else:
                values = [ov.value()]
            for v in values:
                if not isinstance(v, str) or v not in options:
                    from sins_cli.model.plugins import left_out

                    broken = left_out(v) if key == "system" else None
                    raise ConfigError(broken or f"{key}: unknown {key} {show(v)} (known: "
                                      f"{', '.join(options)}){suggest(v, options)}")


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
    msg = first_line(text) or type(exc).__name__
    detail = first_line(cause)
    if detail and detail not in msg:
        msg = f"{msg} ({detail})"
    return ConfigError(f"{key}: {msg}")


def _suggest_key(full_key: str, parent: str) -> str:
    try:
        cfg = _compose_raw([])
        node = OmegaConf.select(cfg, parent) if parent else cfg
        if isinstance(node, DictConfig):
            return suggest(full_key.rsplit(".", 1)[-1], list(node.keys()), f"{parent}." if parent else "")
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

    register()  # the schema, for a conf file that names it in its defaults list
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
        # a system an installed package registers has no file: its node is its name
        return {"name": option} if group == "system" and option in _plugin_defaults() else None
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
        _GROUP_CFG[tuple(rest)] = _with_plugins(_hydra_compose(rest))
    base = _GROUP_CFG[tuple(rest)]
    if not swaps:
        return base
    cfg = copy.deepcopy(base)
    for group, data, default in swaps:
        if OmegaConf.to_container(cfg[group], resolve=False) != default:
            cfg = _with_plugins(_hydra_compose(list(groups)))  # another group touched the node: let Hydra merge
            break
        with open_dict(cfg):
            cfg[group] = data
    OmegaConf.set_struct(cfg, True)
    _GROUP_CFG[groups] = cfg
    return cfg


def _apply_overrides(overrides, cfg: DictConfig) -> None:
    """Apply parsed value overrides to a composed config as Hydra's compose does: ``key=v`` sets an
    existing key, ``+key=v`` adds a new one, ``++key=v`` adds or sets (deletions and packages are
    refused earlier, by check_overrides)."""
    from hydra.errors import ConfigCompositionException
    from omegaconf.errors import ConfigAttributeError, ConfigKeyError, OmegaConfBaseException

    for ov in overrides:
        key, value = ov.key_or_group, ov.value()
        try:
            if ov.is_add():
                if OmegaConf.select(cfg, key, throw_on_missing=False) is not None and not isinstance(
                        value, (dict, list)):
                    raise ConfigCompositionException(
                        f"Could not append to config. An item is already at '{key}'.\n"
                        f"Either remove + prefix: '{ov.input_line[1:]}'\n"
                        f"Or add a second + to add or override '{key}': '+{ov.input_line}'\n")
                OmegaConf.update(cfg, key, value, merge=True, force_add=True)
            elif ov.is_force_add():
                OmegaConf.update(cfg, key, value, merge=True, force_add=True)
            else:
                try:
                    OmegaConf.update(cfg, key, value, merge=True)
                except (ConfigAttributeError, ConfigKeyError) as ex:
                    raise ConfigCompositionException(f"Could not override '{key}'.\nTo append to your config "
                                                     f"use +{ov.input_line}") from ex
        except OmegaConfBaseException as ex:
            raise ConfigCompositionException(f"Error merging override {ov.input_line}") from ex


def _compose_raw(overrides: list[str]) -> DictConfig:
    """What Hydra's compose gives for these overrides. Hydra composes the defaults list from
    the group choices, then applies the other overrides to it; the first part is cached per
    group choice (a compose costs ~0.1 s and a grid plan needs dozens), the second is
    ``_apply_overrides``, Hydra's rules over OmegaConf's public API."""
    groups, rest = _split_groups(overrides)
    cfg = copy.deepcopy(_group_config(groups))
    if rest:
        _apply_overrides(_parser().parse_overrides(rest), cfg)
    return cfg


_CACHE: dict[tuple, DictConfig] = {}


def compose_config(overrides: list[str] | None = None, shared: bool = False) -> DictConfig:
    """Compose the config from ``conf/`` with Hydra overrides and check it all
    (values and input files); raises ConfigError('<key>: <what is wrong>').

    Each call returns a config of its own, unless ``shared``: then the cached composition
    itself, for a caller that only reads it (a plan composes dozens; the copy was most of
    their cost). A config with a world file is always a copy (its checks may set its size)."""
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
        validate(cfg)
        if len(_CACHE) > 256:
            _CACHE.clear()
        _CACHE[key] = cfg
    if not shared or cfg.world.file is not None:
        cfg = copy.deepcopy(cfg)
    check_inputs(cfg, explicit=_explicit_keys(overrides))
    return cfg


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
        detail = first_line(exc) or type(exc).__name__
        raise ConfigError(f"{key}: cannot resolve an interpolation ({detail})") from None


def validate(cfg) -> None:
    """Check every value against schema.py and the relations between them; raises
    ConfigError('<key>: <what is wrong>'). An integer given for a float key is stored as a float."""
    if isinstance(cfg, DictConfig):
        try:
            data = OmegaConf.to_container(cfg, resolve=True)
        except Exception as exc:
            raise ConfigError(f"{getattr(exc, 'full_key', None) or 'config'}: {first_line(exc)}") from None
    else:
        data = cfg
    check_section(SinsConfig, data)
    cross_checks(data, group_options("experiment"))
    if isinstance(cfg, DictConfig):
        for key in float_keys():
            value = OmegaConf.select(cfg, key)
            if _is_int(value):
                OmegaConf.update(cfg, key, float(value), force_add=False)
            elif isinstance(value, ListConfig) and any(_is_int(x) for x in value):
                OmegaConf.update(cfg, key, [float(x) for x in value], force_add=False)


# --- settings for the workers ------------------------------------------------------------------------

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
    data["bandit"].update(data["system"].get("bandit") or {})  # and a bandit variant's own bandit settings
    data["lm"].update(data["system"].get("lm") or {})  # and a Learning Momentum variant's own lm settings
    if data["world"].get("file"):
        data["world"]["file_sha256"] = file_digest(data["world"]["file"], "world.file")
    if data["world"].get("suite"):
        from sins_cli.model.suites import suite_digest

        data["world"]["suite_sha256"] = suite_digest(load_suite_checked(data["world"]["suite"]))
    if data["sins"].get("initial_cases"):
        data["sins"]["initial_cases_sha256"] = file_digest(data["sins"]["initial_cases"], "sins.initial_cases")
    return data


def config_hash(data) -> str:
    """A short stable hash of plain config data."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def builtin_system_names() -> set[str]:
    """The systems the config files define: the ``conf/system`` options and the ``systems`` of the root config
    and of every experiment file (names an installed package's system must not take, ``model.plugins``)."""
    root = conf_dir()
    names = {p.stem for p in (root / "system").glob("*.yaml")}
    for path in [root / "config.yaml", *sorted((root / "experiment").glob("*.yaml"))]:
        try:
            names |= {str(k) for k in (OmegaConf.load(path).get("systems") or {})}
        except Exception:  # noqa: BLE001 - an unreadable file: the composition says what is wrong
            continue
    return names


def _reserve_names() -> None:
    from sins_cli.model import plugins

    if builtin_system_names not in plugins.RESERVED_NAMES:
        plugins.RESERVED_NAMES.append(builtin_system_names)


_reserve_names()
