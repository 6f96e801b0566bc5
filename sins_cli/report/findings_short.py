"""The README's short findings, from the reports' own tables alone (``findings.readme_markdown``).

Each sentence is a function of the one table it quotes, so it changes when that table changes and says
nothing when the table is missing:

- ``claim_lines``: one line per claim, from ``paper/tables/claims.csv`` (the report's seed, the pooled verdict,
  the label) and ``robustness/tables/summary.csv`` (the seeds and readings it holds on);
- ``reading_sentence``: how many claims do not hold under one reading of the grid (``robustness/tables/verdicts.csv``);
- ``single_case_sentence``: a one-case library against the default (``beyond/summary.json``'s ablations);
- ``static_best_sentence``: fixed settings found by search against SINS (``beyond/summary.json``);
- ``plus_controls_sentence``: SINS+'s controls (``peers/tables/controls_sins_plus.csv``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd

from sins_cli.analysis.verdicts import FAILS, HOLDS, VERDICTS
from sins_cli.report.statements import short

NOT_COMPUTED = "not computed"
BETTER, WORSE, UNCLEAR = "better", "worse", "no clear difference"
# the reading whose claims the README counts: explore's random value between the case's own min and max, as the
# paper prints it (D29; conf/robustness/default.yaml)
PRINTED_EXPLORE = "explore_range_case"
SINGLE_CASE = "single_case"


def _csv(path: Path) -> pd.DataFrame | None:
    return pd.read_csv(path) if path.is_file() else None


def _value(row, column: str) -> str | None:
    if row is None or column not in row or row[column] is None:
        return None
    v = row[column]
    if isinstance(v, float) and math.isnan(v):
        return None
    v = str(v)
    return None if v in ("", NOT_COMPUTED) else v


def _counted(g) -> str:
    """"holds on k of n seeds, j of m readings", from the grid summary's counts."""
    return (f"holds on {int(g['seeds_holds'])} of {int(g['seeds'])} seeds, {int(g['readings_holds'])} of "
            f"{int(g['readings'])} readings")


def claim_lines(claims: pd.DataFrame, summary: pd.DataFrame | None) -> list[str]:
    """One line per claim: id, short statement, pooled verdict, label (and the report's seed's verdict)."""
    grid = {} if summary is None else {r["claim"]: r for r in summary.to_dict("records")}
    out = []
    for c in claims.to_dict("records"):
        g = grid.get(c["claim"])
        pooled = _value(c, "pooled_verdict") or _value(g, "pooled_verdict")
        label = _value(c, "label") or _value(g, "label") or (_counted(g) if g is not None else None)
        pooled_text = f"pooled over the seeds **{pooled}**" if pooled else f"pooled over the seeds {NOT_COMPUTED}"
        out.append(f"- **{c['claim']}** {short(c['claim'])}: {pooled_text}; {label or 'no robustness grid'} "
                   f"(the report's seed: {c['verdict']})")
    return out


def reading_sentence(verdicts: pd.DataFrame | None, reading: str = PRINTED_EXPLORE) -> str | None:
    """How many claims hold and fail under one reading alone, from the grid's verdicts table."""
    if verdicts is None:
        return None
    v = verdicts[verdicts["condition"] == reading]
    if v.empty:
        return None
    fails = v[v["verdict"] == FAILS]["claim"].tolist()
    holds = v[v["verdict"] == HOLDS]["claim"].tolist()
    return (f"Under the explore range as the paper prints it (the reading `{reading}`), {len(fails)} of the "
            f"{len(v)} claims do not hold ({', '.join(fails) or 'none'}) and {len(holds)} hold"
            f" ({', '.join(holds) or 'none'}).")


def _ci(d) -> str:
    return f"{d[0]:+.1f} [{d[1]:+.1f}, {d[2]:+.1f}]"


def single_case_sentence(beyond: dict | None) -> str | None:
    """A one-case library against the default library, per clutter, from the beyond report's ablations."""
    ab = (beyond or {}).get("ablations") or {}
    got = {k.split("/")[0]: v for k, v in ab.items() if k.endswith("/" + SINGLE_CASE)}
    if not got:
        return None
    verdicts = [v[f"{e}_verdict"] for v in got.values() for e in ("solved", "steps")]
    if all(x in (BETTER, UNCLEAR) for x in verdicts):
        head = "A one-case library (`sins.max_cases=1`) matches or beats the default library"
    elif all(x in (WORSE, UNCLEAR) for x in verdicts):
        head = "A one-case library (`sins.max_cases=1`) matches the default library or does worse"
    else:
        head = "A one-case library (`sins.max_cases=1`) against the default library"
    parts = [f"{seq}: steps {_ci(v['steps_diff'])} ({v['steps_verdict']}), solved {v['solved_verdict']}"
             for seq, v in sorted(got.items())]
    return f"{head} (one-case minus default; {'; '.join(parts)})."


def static_best_sentence(beyond: dict | None) -> str | None:
    """Fixed settings found by a search on training worlds against SINS on the test worlds, per clutter."""
    sb = (beyond or {}).get("sins_vs_static_best") or {}
    if not sb:
        return None
    steps = {seq: v["steps_diff"] for seq, v in sorted(sb.items())}
    worse = [seq for seq, v in sorted(sb.items()) if v["steps_verdict"] == WORSE]
    lo, hi = min(d[0] for d in steps.values()), max(d[0] for d in steps.values())
    verb = ("beat SINS by" if len(worse) == len(sb) else "differ from SINS by")
    parts = [f"{seq} {_ci(d)} ({sb[seq]['steps_verdict']} for SINS)" for seq, d in steps.items()]
    return (f"Fixed settings found by a search on training worlds (static-best) {verb} {lo:.1f}-{hi:.1f} steps "
            f"per world on the test worlds (SINS minus static-best: {'; '.join(parts)}).")


def plus_controls_sentence(ctrl: pd.DataFrame | None) -> str | None:
    if ctrl is None or ctrl.empty:
        return None
    from sins_cli.report.peers_plus import controls_sentence

    return "SINS+ (the peers report): " + controls_sentence(ctrl)[0].lower() + controls_sentence(ctrl)[1:]


def attribution_sentence(cells: pd.DataFrame | None) -> str | None:
    """How many cells of Tables 2-3 lie outside the band, and their causes (``paper/tables/attribution.csv``)."""
    if cells is None or cells.empty or "outside" not in cells.columns:
        return None
    rated = cells[cells["ratio"].notna()]
    out = rated[rated["outside"].astype(str).str.lower() == "true"]
    causes = out["cause"].fillna("unexplained").value_counts()
    said = ", ".join(f"{c} {n}" for c, n in causes.items())
    return (f"Why our numbers differ (the paper report's section of that name): {len(out)} of the {len(rated)} cells "
            f"of Tables 2-3 (time aside) lie outside [0.8, 1.25] of the paper's value" +
            (f"; their causes: {said}." if len(out) else "."))


def reachability_sentence(search: pd.DataFrame | None) -> str | None:
    """Whether a search of the readings in combination brings the paper's SINS rows back
    (``paper/tables/reachability_search.csv``, D149)."""
    if search is None or search.empty or "winner" not in search.columns:
        return None
    win = search[search["winner"].astype(str).str.lower() == "true"]
    base = search[search["draw"] == 0]
    if win.empty or base.empty:
        return None
    w, b = win.iloc[0], base.iloc[0]
    back = str(w["paper_back"]).lower() == "true"
    return (f"A search of {len(search)} readings in combination for the SINS rows closest to the paper's (D149): the "
            f"closest, fitted to the paper's SINS rows and never a default, lies at distance {float(w['distance']):.3f} "
            f"against the defaults' {float(b['distance']):.3f}; by the protocol's rule the paper "
            f"{'comes back' if back else 'does not come back'}.")


def readme_markdown(reports: Path) -> str:
    """The README's findings, from the tables under ``reports`` (the committed reports' directory)."""
    reports = Path(reports)
    claims = _csv(reports / "paper" / "tables" / "claims.csv")
    summary = _csv(reports / "robustness" / "tables" / "summary.csv")
    beyond_file = reports / "beyond" / "summary.json"
    beyond = json.loads(beyond_file.read_text(encoding="utf-8")) if beyond_file.is_file() else None
    out = []
    if claims is None:
        out.append("No paper report yet: run `sins run` (or `sins report`).")
    else:
        n = {v: int((claims["verdict"] == v).sum()) for v in VERDICTS}
        out.append(f"The {len(claims)} claims of the paper, each: its verdict pooled over every root seed, its "
                   "label across the seeds and readings of the robustness grid, and the report's own seed "
                   f"({n[HOLDS]} hold there, {n[FAILS]} do not). The tests, comparisons and intervals: "
                   "[reports/paper/report.md](reports/paper/report.md); every claim in full: "
                   "[reports/paper/findings.md](reports/paper/findings.md).")
        out.append("\n".join(claim_lines(claims, summary)))
    more = [s for s in (attribution_sentence(_csv(reports / "paper" / "tables" / "attribution.csv")),
                        reachability_sentence(_csv(reports / "paper" / "tables" / "reachability_search.csv")),
                        reading_sentence(_csv(reports / "robustness" / "tables" / "verdicts.csv")),
                        single_case_sentence(beyond), static_best_sentence(beyond),
                        plus_controls_sentence(_csv(reports / "peers" / "tables" / "controls_sins_plus.csv")))
            if s]
    if more:
        out.append("\n".join(f"- {s}" for s in more))
    out.append("Reports: [paper](reports/paper/report.md), [robustness](reports/robustness/report.md), "
               "[peers](reports/peers/report.md), [beyond the paper](reports/beyond/report.md).")
    return "\n\n".join(out) + "\n"
