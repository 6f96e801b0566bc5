"""Configuration: Hydra's Compose API plus a typed check of every value.

``compose_config(overrides)`` builds the config from ``conf/`` and the shell's
overrides, the way ``sins run experiment=set2 sins.max_cases=30`` gives them;
``validate(cfg)`` checks every range and name and raises ``ConfigError`` with
``<key>: <what is wrong>``. The CLI prints ``error: <that>`` and exits 2.
"""

from __future__ import annotations

import hashlib
import json
import math
from importlib import resources
from pathlib import Path

from omegaconf import DictConfig, OmegaConf


class ConfigError(ValueError):
    """A configuration a user got wrong; str() is '<key>: <what is wrong>'."""


def conf_dir() -> Path:
    """The ``conf/`` directory: the repository's own when run from a checkout,
    else the copy installed with the package."""
    here = Path(__file__).resolve().parent.parent / "conf"
    if (here / "config.yaml").is_file():
        return here
    return Path(str(resources.files("sins_cli.conf")))


def _format_compose_error(exc: Exception) -> str:
    msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    cause = exc.__cause__
    if cause is not None and str(cause).strip():
        detail = str(cause).strip().splitlines()[0]
        if detail not in msg:
            msg = f"{msg} ({detail})"
    return msg


def compose_config(overrides: list[str] | None = None) -> DictConfig:
    """Compose the config from ``conf/`` with Hydra overrides; raises ConfigError."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    overrides = list(overrides or [])
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
            cfg = compose(config_name="config", overrides=overrides)
    except (HydraException, OmegaConfBaseException) as exc:
        key = _override_key_of(exc, overrides)
        raise ConfigError(f"{key}: {_format_compose_error(exc)}") from None
    finally:
        GlobalHydra.instance().clear()
    validate(cfg)
    return cfg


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


# --- typed checks ---------------------------------------------------------------------------------

def _get(cfg, dotted: str):
    node = cfg
    for part in dotted.split("."):
        node = node[part]
    return node


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v))


INTS = {  # key: (min, max or None)
    "seed": (0, None), "worlds": (1, None), "replications": (1, None), "max_steps": (1, None),
    "sins.max_cases": (1, None), "sins.max_size": (1, None), "sins.control_interval": (1, None),
    "world.max_attempts": (1, None), "executor.workers": (0, None),
}
NUMS = {  # key: (min, max, min inclusive)
    "world.clutter": (0.0, 0.9, True), "world.width": (0.0, None, False), "world.height": (0.0, None, False),
    "world.start_goal_distance": (0.0, None, False), "world.border": (0.0, None, True),
    "world.start_goal_clearance": (0.0, None, True), "world.radius_min": (0.0, None, False),
    "world.radius_max": (0.0, None, False),
    "robot.max_step": (0.0, None, False), "robot.safety_margin": (0.0, None, True),
    "robot.sphere_of_influence": (0.0, None, False), "robot.goal_radius": (0.0, None, False),
    "robot.sensor_range": (0.0, None, True), "robot.density_norm": (0.0, None, False),
    "sins.alpha": (0.0, None, True), "sins.beta": (0.0, None, True), "sins.lam": (0.0, 1.0, True),
    "sins.good_motion": (0.0, 1.0, True),
}
CHOICES = {
    "world.clutter_definition": ("occupied_over_free", "occupied_over_total"),
    "sins.rho_velocity": ("text", "literal"), "sins.reinforce_weights": ("printed", "recency"),
    "sins.reinforce_align": ("next", "printed"), "sins.retrieval": ("incremental", "exhaustive"),
    "executor.name": ("serial", "local", "dask"),
}
BOOLS = ("overwrite", "quiet", "sins.learning", "sins.save_cases", "world.allow_overlap")
PARAM_NAMES = ("obstacle_gain", "goal_gain", "noise_gain", "noise_persistence")


def validate(cfg) -> None:
    """Check every value; raises ConfigError('<key>: <what is wrong>')."""
    for key, (lo, hi) in INTS.items():
        v = _get(cfg, key)
        if not _is_int(v):
            raise ConfigError(f"{key}: must be an integer, got {v!r}")
        if v < lo or (hi is not None and v > hi):
            raise ConfigError(f"{key}: must be >= {lo}" + (f" and <= {hi}" if hi is not None else "") + f", got {v}")
    for key, (lo, hi, incl) in NUMS.items():
        v = _get(cfg, key)
        if not _is_num(v):
            raise ConfigError(f"{key}: must be a finite number, got {v!r}")
        if (v < lo if incl else v <= lo) or (hi is not None and v > hi):
            rng = f"{'>=' if incl else '>'} {lo}" + (f" and <= {hi}" if hi is not None else "")
            raise ConfigError(f"{key}: must be {rng}, got {v}")
    for key, allowed in CHOICES.items():
        v = _get(cfg, key)
        if v not in allowed:
            raise ConfigError(f"{key}: must be one of {', '.join(allowed)}, got {v!r}")
    for key in BOOLS:
        v = _get(cfg, key)
        if not isinstance(v, bool):
            raise ConfigError(f"{key}: must be true or false, got {v!r}")
    if cfg.world.radius_min > cfg.world.radius_max:
        raise ConfigError(f"world.radius_min: must be <= world.radius_max ({cfg.world.radius_max}), "
                          f"got {cfg.world.radius_min}")
    for name in PARAM_NAMES:
        rng = cfg.params[name]
        if not (OmegaConf.is_list(rng) and len(rng) == 2 and all(_is_num(x) for x in rng)):
            raise ConfigError(f"params.{name}: must be [min, max], got {rng!r}")
        if not rng[0] < rng[1]:
            raise ConfigError(f"params.{name}: min must be < max, got [{rng[0]}, {rng[1]}]")
    if cfg.params.noise_persistence[0] < 1:
        raise ConfigError("params.noise_persistence: min must be >= 1 step")
    for sname, spec in cfg.systems.items():
        if spec.kind not in ("static", "random", "sins"):
            raise ConfigError(f"systems.{sname}.kind: must be static, random or sins, got {spec.kind!r}")
        if spec.kind == "static":
            for p in PARAM_NAMES:
                v = spec.get(p)
                if not _is_num(v):
                    raise ConfigError(f"systems.{sname}.{p}: must be a finite number, got {v!r}")
                lo, hi = cfg.params[p]
                if not lo <= v <= hi:
                    raise ConfigError(f"systems.{sname}.{p}: must lie in params.{p} [{lo}, {hi}], got {v}")
    if cfg.system.name not in cfg.systems:
        raise ConfigError(f"system: unknown system {cfg.system.name!r} (known: {', '.join(cfg.systems)})")
    if cfg.sins.initial_system not in cfg.systems or cfg.systems[cfg.sins.initial_system].kind != "static":
        raise ConfigError(f"sins.initial_system: must name a static system, got {cfg.sins.initial_system!r}")
    for i, w in enumerate(cfg.trace.worlds):
        if not _is_int(w) or w < 0:
            raise ConfigError(f"trace.worlds: must be a list of world indices >= 0, got {w!r} at {i}")
    if cfg.world.start_goal_distance + 2 * cfg.world.border > math.hypot(cfg.world.width, cfg.world.height):
        raise ConfigError("world.start_goal_distance: does not fit in the world with its border")
    exp = cfg.experiment
    if "name" not in exp or not isinstance(exp.name, str):
        raise ConfigError("experiment.name: missing")


def settings_of(cfg) -> dict:
    """The resolved config as plain Python data (what the workers receive)."""
    data = OmegaConf.to_container(cfg, resolve=True)
    data["system"] = {"name": cfg.system.name, **data["systems"][cfg.system.name]}
    return data


def config_hash(data) -> str:
    """A short stable hash of plain config data."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
