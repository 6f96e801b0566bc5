"""What can run: the system kinds of the registry (``model.kinds``) and the systems of the config.

A run accepts ``system=<name>`` when its composed config's ``systems`` holds the name (the check of
``config.checks.cross_checks``). Most are in the config itself; a few are defined by one experiment's file
for that experiment alone (set 2's ``sins_frozen``, the twins of the peers and of set 1): they are listed
with the experiments that define them, read from the same compositions a run of each experiment checks.
"""

from __future__ import annotations

import pandas as pd

from sins_cli.config import compose_config, group_options
from sins_cli.model.kinds import kinds
from sins_cli.model.plugins import load_errors

EVERYWHERE = "every experiment"


def _declares_systems(experiment: str) -> bool:
    """Whether an experiment's file can add systems: it has a top-level ``systems`` (or a defaults list)."""
    from omegaconf import OmegaConf

    from sins_cli.config.compose import conf_dir

    try:
        data = OmegaConf.load(conf_dir() / "experiment" / f"{experiment}.yaml")
    except Exception:  # unreadable here: let the composition say
        return True
    return "systems" in data or "defaults" in data


def experiment_systems(overrides: list[str], known) -> dict[str, tuple[str, list[str]]]:
    """{system name: (its kind, the experiments whose composition defines it)} for the names beyond ``known``."""
    from sins_cli.config.compose import _compose_raw

    rest = [o for o in overrides if not o.startswith("experiment=")]
    found: dict[str, tuple[str, list[str]]] = {}
    for experiment in group_options("experiment"):
        if not _declares_systems(experiment):
            continue
        try:
            cfg = _compose_raw(rest + [f"experiment={experiment}"])
        except Exception:  # the user's overrides do not fit this experiment: it accepts nothing more here
            continue
        for name, spec in (cfg.get("systems", {}) or {}).items():
            if name not in known:
                found.setdefault(str(name), (str(spec.kind), []))[1].append(experiment)
    return found


def systems_table(overrides: list[str]) -> tuple[pd.DataFrame, list[str]]:
    """(one row per system a run accepts: its name, kind, where its loop runs, where it comes from, the
    experiments that accept it and the kind's summary; the registered packages that could not be loaded,
    one line each)."""
    compose_config(list(overrides), shared=True)  # the user's overrides checked as given
    cfg = compose_config([o for o in overrides if not o.startswith("experiment=")], shared=True)
    registry = kinds()
    specs = {str(n): (str(s.kind), EVERYWHERE) for n, s in cfg.systems.items()}
    for name, (kind_name, experiments) in experiment_systems(list(overrides), specs).items():
        specs[name] = (kind_name, ", ".join(experiments))
    rows = []
    for name, (kind_name, where) in specs.items():
        kind = registry[kind_name]
        rows.append({"system": name, "kind": kind.name,
                     "loop": "kernel" if kind.code is not None else "python",
                     "from": "sins.systems" if kind.controller is not None else "sins",
                     "experiments": where, "summary": kind.summary})
    return pd.DataFrame(rows), load_errors()
