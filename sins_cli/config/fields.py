"""How the schema's fields are written (``sins_cli.config.schema``): a key with its doc and checks, a part."""

from __future__ import annotations

from dataclasses import field

from omegaconf import MISSING

# documented ranges (docs/validation.md, "What is validated, and how to resume")
CLUTTER_MAX = 0.9          # world.clutter and every sequence's clutter lie in [0, 0.9]
MAX_WORLDS = 1_000_000     # worlds per segment
MAX_REPLICATIONS = 10_000
MAX_STEPS = 1_000_000      # max_steps (a trace buffer holds max_steps + 1 rows)
MAX_CASES = 1_000          # sins.max_cases and sins.max_size
MAX_CONTROL_INTERVAL = 1_000
MAX_ATTEMPTS = 10_000_000  # world.max_attempts
MAX_WORKERS = 1_024        # executor.workers
MIN_DIRECTIONS = 0.05      # fraction of directions in which start and goal must fit
GRID_KEYS = ("sins.max_cases", "sins.max_size", "sins.control_interval")


def key(doc: str, default=MISSING, **check):
    """A config field: its one-line doc and its checks (see the module docstring)."""
    return field(default=default, metadata={"doc": doc, **check})


def part(cls, doc: str):
    """A field holding a section of the config (a dataclass of its own)."""
    return field(default_factory=cls, metadata={"doc": doc})
