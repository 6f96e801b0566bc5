"""The paper report's simulated controls of the claim tests (D120): ``claim_controls_simulated.csv`` and a
short table of it, one row per claim.

The rates are computed by ``sins_cli.analysis.controls_simulated`` with the interval method that decides
the claims (D119); every sentence here is counted from that table.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from sins_cli.analysis import controls_simulated as S
from sins_cli.analysis.intervals import LABELS
from sins_cli.report.document import Document, prose
from sins_cli.report.results import write_csv

JUDGED = (S.MARGIN, S.PLUS, S.MINUS)  # the levels with a passing rule; zero is reported only
TABLE = "claim_controls_simulated.csv"


def simulated_section(doc: Document, claims: list, method: str, tables: Path, draws: int = S.DRAWS) -> pd.DataFrame:
    """Write ``tables/claim_controls_simulated.csv`` (every claim that ran, per level) and show it."""
    t = S.table(claims, method, draws)
    write_csv(t, tables / TABLE)
    doc.h(3, "Simulated controls of the claim tests")
    doc.p(prose("paper_controls_simulated", draws=draws, shift=f"{S.SHIFT:g}", method=LABELS.get(method, method),
                false_at_most=f"{S.FALSE_AT_MOST:.1%}", detect=f"{S.DETECT_AT_LEAST:.0%}",
                wrong=f"{S.WRONG_AT_MOST:.1%}"))
    rows = [_row(c, t[t["claim"] == c]) for c in dict.fromkeys(t["claim"])]
    doc.table(["claim", "comparisons", "at the margin: holds + does not hold", f"{S.PLUS}: holds",
               f"{S.MINUS}: does not hold", "zero: holds / does not hold", "levels passed"], rows,
              right={1, 2, 3, 4, 5})
    doc.p(sentence(t))
    return t


def _pct(x) -> str:
    return "n/a" if x != x else f"{x:.1%}"


def _row(claim: str, g: pd.DataFrame) -> list:
    at = {r.level: r for r in g.itertuples()}
    first = g.iloc[0]
    if not _judged(g).any():
        return [claim, int(first["comparisons"]), "not run", "", "", "", f"not run ({first['note']})"]
    zero = at.get(S.ZERO)
    return [claim, int(first["comparisons"]), _pct(at[S.MARGIN].holds + at[S.MARGIN].fails), _pct(at[S.PLUS].holds),
            _pct(at[S.MINUS].fails), "" if zero is None else f"{_pct(zero.holds)} / {_pct(zero.fails)}",
            f"{int((_judged(g) & (g['passed'] == 'yes')).sum())} of {len(JUDGED)}"]


def _judged(g: pd.DataFrame) -> pd.Series:
    return g["level"].isin(JUDGED) & g["passed"].isin(["yes", "no"])


def why_failed(r) -> str:
    """Why one judged level of a claim did not pass, from its rates."""
    if r.level == S.MARGIN:
        return f"at the margin it says a verdict in {_pct(r.holds + r.fails)} (bound {S.FALSE_AT_MOST:.1%})"
    right, wrong = (r.holds, r.fails) if r.level == S.PLUS else (r.fails, r.holds)
    what = "holds" if r.level == S.PLUS else "does not hold"
    if wrong > S.WRONG_AT_MOST:
        return f"at {r.level} it says the opposite of {what!r} in {_pct(wrong)} (bound {S.WRONG_AT_MOST:.1%})"
    return (f"at {r.level} it says {what!r} in only {_pct(right)} (at least {S.DETECT_AT_LEAST:.0%}): its test is "
            f"too weak to detect an effect of that size at this number of replications")


def sentence(t: pd.DataFrame) -> str:
    """How many claims pass every judged level, and why the others do not: counted from the table."""
    if t is None or not len(t):
        return "No claim had comparisons over replications to simulate."
    order = list(dict.fromkeys(t["claim"]))
    ran = [c for c in order if _judged(t[t["claim"] == c]).any()]
    failed = {c: [r for r in t[(t["claim"] == c) & _judged(t) & (t["passed"] == "no")].itertuples()] for c in ran}
    ok = [c for c in ran if not failed[c]]
    text = (f"**{len(ok)} of the {len(ran)} claims simulated pass all {len(JUDGED)} levels**"
            + (f" ({', '.join(ok)})" if ok else "") + ".")
    for c in ran:
        if failed[c]:
            text += f" {c} does not: " + "; ".join(why_failed(r) for r in failed[c]) + "."
    unrun = [c for c in order if c not in ran]
    if unrun:
        notes = {c: t[t["claim"] == c].iloc[0]["note"] for c in unrun}
        text += " Not simulated: " + "; ".join(f"{c} ({notes[c]})" for c in unrun) + "."
    margin = t[(t["level"] == S.MARGIN) & _judged(t)]
    if len(margin):
        worst = margin.assign(false=margin["holds"] + margin["fails"]).sort_values(["false", "claim"]).iloc[-1]
        text += (f" The highest false-verdict rate at the margin is {_pct(worst['false'])} ({worst['claim']}).")
    return text
