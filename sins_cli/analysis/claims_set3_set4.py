"""The claims of experiment sets 3 and 4 (Figures 9-10, section 3.4): C8 (control interval) and C9
(a sudden change in clutter)."""

from __future__ import annotations

from sins_cli.analysis.comparisons import Comparison, compare
from sins_cli.analysis.tolerances import SOLVED_MARGIN_PP, SWITCH_SOLVED_PCT
from sins_cli.analysis.worlds import NotRun, need, need_points, sequence_of, sins_grid, sins_points, switch_index, \
    world_matrix


def claim_c8(data: dict) -> list[Comparison]:
    """C8 (set 3, Fig 9): control-interval 4 is best and 8 worst in percentage of worlds solved."""
    df = need(data, "set3")
    grid = sins_grid(df)
    by_ci = {g[2]: p for p, g in grid.items()}
    if 4 not in by_ci or 8 not in by_ci or len(by_ci) < 3:
        raise NotRun("set3 lacks control_interval 4, 8 or a third value")
    seq = sequence_of(df, 0.5)
    mats = {ci: world_matrix(df, seq, p, "solved") for ci, p in sorted(by_ci.items())}
    out = []
    for ci in sorted(mats):
        if ci != 4:
            out.append(compare(f"{seq} solved, ci4 - ci{ci}", mats[4], mats[ci], "difference", "above", 0.0, "pp"))
    for ci in sorted(mats):
        if ci not in (4, 8):
            out.append(compare(f"{seq} solved, ci8 - ci{ci}", mats[8], mats[ci], "difference", "below", 0.0, "pp"))
    return out


def claim_c9(data: dict) -> list[Comparison]:
    """C9 (set 4, Fig 10): after the switch every SINS configuration keeps solving >= 97% of the worlds,
    as many as static15 before the switch and static50 after it."""
    df = need(data, "set4")
    need_points(df, "set4", ("static15", "static50"))
    pts = sins_points(df)
    if not pts:
        raise NotRun("set4 has no SINS point")
    seq = sorted(df["sequence"].unique())[0]
    sw = switch_index(df[df["sequence"] == seq])
    before = lambda w: w < sw  # noqa: E731
    after = lambda w: w >= sw  # noqa: E731
    s15 = world_matrix(df, seq, "static15", "solved", before)
    s50 = world_matrix(df, seq, "static50", "solved", after)
    out = []
    for p in pts:
        mine_after = world_matrix(df, seq, p, "solved", after)
        out.append(compare(f"{p} solved after world {sw}", mine_after, None, "mean", "above", SWITCH_SOLVED_PCT,
                           "pct"))
        out.append(compare(f"{p} - static15 solved before world {sw}", world_matrix(df, seq, p, "solved", before),
                           s15, "difference", "above", -SOLVED_MARGIN_PP, "pp"))
        out.append(compare(f"{p} - static50 solved after world {sw}", mine_after, s50, "difference", "above",
                           -SOLVED_MARGIN_PP, "pp"))
    return out
