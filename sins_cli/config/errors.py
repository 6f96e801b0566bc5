"""The one-line configuration error and how a message names what the user typed."""

from __future__ import annotations

import difflib


class ConfigError(ValueError):
    """A configuration a user got wrong; str() is '<key>: <what is wrong>'."""


def show(value, limit: int = 60) -> str:
    """repr() of a value, cut to ``limit`` characters."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def label(text) -> str:
    """How a user's argument is named in a message: as typed, or quoted when it is empty,
    has spaces at its ends or characters that do not print."""
    text = str(text)
    if text and text == text.strip() and text.isprintable() and len(text) <= 60:
        return text
    return show(text)


def first_line(text) -> str:
    """The first non-blank line of a (library's) message."""
    lines = [ln.strip() for ln in str(text).strip().splitlines() if ln.strip()]
    return lines[0] if lines else ""


def suggest(word, options, prefix: str = "") -> str:
    """' (did you mean <prefix><closest option>?)', or '' when none is close."""
    close = difflib.get_close_matches(str(word), [str(o) for o in options], n=1)
    return f" (did you mean {prefix}{close[0]}?)" if close else ""
