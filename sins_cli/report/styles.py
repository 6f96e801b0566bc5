"""One line style per system, for every figure of every report: a colour and a dash pattern.

Every built-in system has its own pair (``BUILT_IN``); no two share both colour and dashes, so a
figure that shows any of them tells them apart in colour and, where two colours are close, in dashes
(the fixed and random systems dashed, the learners solid, a twin dotted). An installed plugin's system
(``sins_cli.model.plugins``) gets a pair from ``PLUGIN_DASHES``, dash patterns that no built-in uses, in
the sorted order of the installed plugins' names, so it looks the same in every figure and never takes a
built-in's look. ``styles_for(names)`` gives a figure's systems their pairs; a name that is neither
(a SINS configuration such as ``sins-mc20-ms15-ci4``) gets one no other system of that figure has.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Style:
    """A system's line: matplotlib colour and line style (``ls``)."""

    color: str
    ls: object

    def key(self) -> tuple:
        return (self.color, str(self.ls))


BUILT_IN = {
    "static15": Style("tab:blue", "--"),
    "static50": Style("tab:orange", "--"),
    "staticH": Style("tab:green", "--"),
    "random": Style("tab:gray", "--"),
    "sins": Style("tab:red", "-"),
    "sins_twin": Style("tab:red", ":"),
    "sins_frozen": Style("tab:red", "-."),
    "sins_plus": Style("tab:cyan", "-"),
    "sins_plus_twin": Style("tab:cyan", ":"),
    "lm": Style("tab:purple", "-"),
    "lm_staticH": Style("tab:olive", "-"),
    "bandit": Style("tab:brown", "-"),
    "bandit_nocontext": Style("tab:pink", "-"),
}
COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:gray",
           "tab:olive", "tab:cyan", "black")
# dash patterns no built-in uses: densely dashed, dash-dot-dot, long dashes, densely dotted
PLUGIN_DASHES = ((0, (5, 1)), (0, (3, 1, 1, 1, 1, 1)), (0, (8, 3)), (0, (1, 1)))
# the rest (a figure's configurations of one system): a solid line first, then the other patterns
OTHER_DASHES = ("-", "--", "-.", ":") + PLUGIN_DASHES


def plugin_styles(plugins) -> dict:
    """The installed plugins' systems (names, any order) -> their pairs, none a built-in's."""
    names = sorted(p for p in dict.fromkeys(plugins) if p not in BUILT_IN)
    pairs = [Style(c, d) for d in PLUGIN_DASHES for c in COLOURS]
    return {n: pairs[i % len(pairs)] for i, n in enumerate(names)}


def installed_plugins() -> list[str]:
    """The systems the installed packages register (none when the registry cannot be read)."""
    try:
        from sins_cli.model.plugins import plugin_systems
    except ImportError:  # pragma: no cover - the model layer is always there
        return []
    return plugin_systems()


def style_of(name: str, plugins=None) -> Style | None:
    """A built-in or installed plugin's style; None for any other name."""
    if name in BUILT_IN:
        return BUILT_IN[name]
    return plugin_styles(installed_plugins() if plugins is None else plugins).get(name)


def styles_for(names, plugins=None, colours=None) -> dict:
    """Each of a figure's systems (in order) -> its Style: the registry's for built-ins and plugins, else
    (``colours``: name -> colour, if given, e.g. a gradient over configurations) a pair that no other
    system of the figure has."""
    names = list(dict.fromkeys(names))
    known = plugin_styles(installed_plugins() if plugins is None else plugins)
    out = {n: BUILT_IN.get(n, known.get(n)) for n in names}
    taken = {s.key() for s in out.values() if s is not None}
    free = [Style(c, d) for d in OTHER_DASHES for c in COLOURS]
    for n in names:
        if out[n] is not None:
            continue
        wanted = (colours or {}).get(n)
        pick = None
        if wanted is not None:
            pick = next((Style(wanted, d) for d in OTHER_DASHES if Style(wanted, d).key() not in taken), None)
        if pick is None:
            pick = next(s for s in free if s.key() not in taken)
        out[n] = pick
        taken.add(pick.key())
    return out
