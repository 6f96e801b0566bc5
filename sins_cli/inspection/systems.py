"""What can run: the system kinds of the registry (``model.kinds``) and the systems of the config."""

from __future__ import annotations

import pandas as pd

from sins_cli.config import compose_config
from sins_cli.model.kinds import kinds
from sins_cli.model.plugins import load_errors


def systems_table(overrides: list[str]) -> tuple[pd.DataFrame, list[str]]:
    """(one row per system: its name, kind, where its loop runs and the kind's summary; the registered
    packages that could not be loaded, one line each)."""
    cfg = compose_config(list(overrides), shared=True)
    registry = kinds()
    rows = []
    for name, spec in cfg.systems.items():
        kind = registry[spec.kind]
        rows.append({"system": name, "kind": kind.name,
                     "loop": "kernel" if kind.code is not None else "python",
                     "from": "sins.systems" if kind.controller is not None else "sins",
                     "summary": kind.summary})
    return pd.DataFrame(rows), load_errors()
