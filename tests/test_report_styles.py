"""Every system of a figure has its own colour and line style (sins_cli/report/styles.py), plugins included."""

import numpy as np
import pandas as pd
from matplotlib.colors import to_rgba

from sins_cli.report import styles as S

PLUGINS = ["my_nav", "another_nav", "zz_nav"]


def _look(line) -> tuple:
    """What a reader sees of a line: its colour and its dash pattern."""
    return (to_rgba(line.get_color()), line.get_linestyle(), str(line._unscaled_dash_pattern))


def _checked(fig) -> int:
    """Assert no two labelled lines of any axes of ``fig`` look alike; returns how many were compared."""
    n = 0
    for ax in fig.axes:
        seen = {}
        for line in ax.get_lines():
            label = str(line.get_label())
            if label.startswith("_"):
                continue
            look = _look(line)
            assert seen.setdefault(look, label) == label, f"{label} and {seen[look]} share colour and style"
            n += 1
    return n


class _Capture:
    """A FigureDir that keeps the figure instead of writing it."""

    path = None

    def __init__(self):
        self.figs = []

    def save(self, fig, stem):
        self.figs.append(fig)

    def svg_link(self, stem):
        return None


def _rows(points, worlds=6, reps=2):
    rng = np.random.default_rng(0)
    out = []
    for p in points:
        for r in range(reps):
            for w in range(worlds):
                out.append({"point": p, "sequence": "c15", "clutter": 0.15, "replication": r, "world_index": w,
                            "solved": bool(rng.random() < 0.9), "steps": float(rng.integers(50, 200)),
                            "distance": float(rng.random() * 100), "actual_optimal_ratio": 1 + rng.random(),
                            "virtual_collisions": float(rng.integers(0, 5)), "time_ms": float(rng.random())})
    return pd.DataFrame(out)


def test_no_two_built_in_systems_share_colour_and_style():
    keys = [s.key() for s in S.BUILT_IN.values()]
    assert len(set(keys)) == len(keys)


def test_a_plugin_never_takes_a_built_in_style_and_keeps_its_own_in_every_figure():
    got = S.plugin_styles(PLUGINS)
    built = {s.key() for s in S.BUILT_IN.values()}
    assert not {s.key() for s in got.values()} & built
    assert len({s.key() for s in got.values()}) == len(PLUGINS)
    # the same plugin, the same look, whatever else the figure shows and in whichever order the plugins load
    assert S.plugin_styles(list(reversed(PLUGINS))) == got
    a = S.styles_for(["sins", "my_nav"], plugins=PLUGINS)
    b = S.styles_for(["static15", "zz_nav", "my_nav", "lm"], plugins=PLUGINS)
    assert a["my_nav"] == b["my_nav"] == got["my_nav"]


def test_static15_and_sins_plus_differ():  # they once were both blue and dashed
    assert S.BUILT_IN["static15"].key() != S.BUILT_IN["sins_plus"].key()


def test_unknown_names_get_a_look_no_other_system_of_the_figure_has():
    names = ["static15", "sins", *[f"config{i}" for i in range(30)]]
    got = S.styles_for(names, plugins=[], colours={"config0": "tab:blue"})
    keys = [s.key() for s in got.values()]
    assert len(set(keys)) == len(keys)
    assert got["config0"].color == "tab:blue" and got["config0"].key() != S.BUILT_IN["static15"].key()


def test_the_peers_figure_gives_every_system_its_own_look(monkeypatch):
    from sins_cli.report import peers

    monkeypatch.setattr(S, "installed_plugins", lambda: PLUGINS)
    systems = ["sins", "sins_plus", "lm", "lm_staticH", "bandit", "bandit_nocontext", "static15", "static50",
               "staticH", "random", "my_nav", "zz_nav"]
    figs = _Capture()
    peers.fig_peers(_rows(systems), "set-1 worlds, c15", systems, figs, "x")
    assert _checked(figs.figs[0]) == 6 * len(systems)


def test_the_paper_figures_give_every_system_its_own_look(monkeypatch):
    from sins_cli.report import curves

    monkeypatch.setattr(S, "installed_plugins", lambda: PLUGINS)
    figs = _Capture()
    df = _rows(["static15", "static50", "staticH", "random", "sins-mc20-ms15-ci4"])
    curves.fig6(df, "c15", figs, "fig6")
    assert _checked(figs.figs[0]) == 6 * 5
    df = _rows(["static15", "sins_plus", "my_nav", "sins-mc20-ms15-ci4", "sins-mc10-ms15-ci4"])
    curves.fig_cumulative(df, "mine", "c15", figs, "cum")
    assert _checked(figs.figs[1]) == 6 * 5


def test_the_check_sees_two_systems_drawn_alike(monkeypatch):
    import pytest

    from sins_cli.report import peers

    monkeypatch.setitem(S.BUILT_IN, "sins_plus", S.BUILT_IN["static15"])
    figs = _Capture()
    peers.fig_peers(_rows(["static15", "sins_plus"]), "w", ["static15", "sins_plus"], figs, "x")
    with pytest.raises(AssertionError, match="share colour and style"):
        _checked(figs.figs[0])
