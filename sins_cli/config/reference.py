"""The configuration reference (docs/configuration.md), generated from the fields of ``schema.py``.

``python -m sins_cli.config.reference`` prints the table; ``--write`` puts it into
docs/configuration.md between the ``config-reference`` markers. tests/test_config.py fails when the
document's table differs from the schema's, so a key added to the schema needs its line.
"""

from __future__ import annotations

import dataclasses
import sys
import typing
from pathlib import Path

from omegaconf import OmegaConf

from sins_cli.config.checks import hints
from sins_cli.config.schema import SinsConfig, SystemSpec

START = "<!-- config-reference: generated from sins_cli/config/schema.py by `python -m sins_cli.config.reference --write` -->"
END = "<!-- config-reference: end -->"


def _type_text(tp, meta: dict) -> str:
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is typing.Union and type(None) in args:
        return _type_text(next(a for a in args if a is not type(None)), meta) + " or null"
    if meta.get("choices"):
        return " / ".join(meta["choices"])
    if meta.get("kind") == "range":
        return f"[min, max], min >= {meta['floor']}"
    if meta.get("kind") in ("name", "path", "address"):
        return meta["kind"]
    if origin is list:
        return "list of " + _type_text(args[0], meta.get("item", {}))
    if origin is dict:
        return "mapping"
    if dataclasses.is_dataclass(tp):
        return "section"
    text = getattr(tp, "__name__", "value").replace("Any", "value")
    low = f">= {meta['lo']}" if "lo" in meta else f"> {meta['gt']}" if "gt" in meta else ""
    if "hi" in meta:
        return f"{text} in [{meta.get('lo', meta.get('gt'))}, {meta['hi']}]" if "lo" in meta else f"{text} {low}, <= {meta['hi']}"
    return f"{text} {low}".strip()


def _value_text(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, dict):
        return ", ".join(value) if value else "{}"
    if isinstance(value, list):
        return "[" + ", ".join(_value_text(v) for v in value) + "]"
    return str(value)


def rows(cls=SinsConfig, prefix: str = "", defaults=None):
    """(key, type, default, meaning) of every field, depth first; defaults from the composed conf/."""
    out = []
    for f in dataclasses.fields(cls):
        tp, meta, key = hints(cls)[f.name], dict(f.metadata), f"{prefix}{f.name}"
        value = defaults.get(f.name) if isinstance(defaults, dict) else None
        if dataclasses.is_dataclass(tp):
            out += rows(tp, f"{key}.", value)
            continue
        out.append((key, _type_text(tp, meta), "" if defaults is None else _value_text(value), meta["doc"]))
        args = typing.get_args(tp)
        if meta.get("item", {}).get("system"):
            out += rows(SystemSpec, f"{key}.<name>.")
        elif typing.get_origin(tp) is dict and typing.get_origin(args[1]) is list and \
                dataclasses.is_dataclass(typing.get_args(args[1])[0]):
            out += rows(typing.get_args(args[1])[0], f"{key}.<label>[i].")
    return out


def markdown(defaults: dict | None = None) -> str:
    """The reference table in Markdown (defaults: the config composed from conf/ with no override)."""
    if defaults is None:
        from sins_cli.config.compose import _compose_raw

        defaults = OmegaConf.to_container(_compose_raw([]), resolve=False)
    lines = ["| key | type | default | meaning |", "|---|---|---|---|"]
    for key, tp, value, doc in rows(defaults=defaults):
        cell = f"`{value}`" if value else ""
        lines.append(f"| `{key}` | {tp} | {cell} | {doc} |".replace("| `` |", "|  |"))
    return "\n".join(lines) + "\n"


def readme_block(readme: str) -> str:
    """The generated part of a document's text (between the markers)."""
    start, end = readme.index(START) + len(START), readme.index(END)
    return readme[start:end].strip("\n") + "\n"


DOCUMENT = Path(__file__).resolve().parents[2] / "docs" / "configuration.md"


def write(readme_path: Path = DOCUMENT) -> None:
    text = readme_path.read_text()
    start, end = text.index(START) + len(START), text.index(END)
    readme_path.write_text(text[:start] + "\n" + markdown() + text[end:])


if __name__ == "__main__":
    if "--write" in sys.argv[1:]:
        write(DOCUMENT)
    else:
        print(markdown(), end="")
