"""The findings: the long form written by the paper report, the short form the README shows.

``findings_markdown(claims, summary)`` turns the claims (their verdicts and comparisons, as
``claims.csv`` and ``claim_comparisons.csv`` have them) and the robustness summary
(``results/robustness/summary.parquet``) into Markdown: the claims grouped by what holds where, each
with the comparisons that decided it. Every number and every verdict word comes from those two; a
claim that holds on the report's seed but not on every seed or reading is never grouped with the
claims that hold. The paper report writes it to ``reports/paper/findings.md``.

``readme_markdown(reports)`` is the README's short form, read from the reports' own tables alone: one
line per claim (its id, short statement, pooled verdict and label, ``paper/tables/claims.csv`` and
``robustness/tables/summary.csv``), the results the reports hold beyond the claims, each sentence
computed from the table it quotes (``robustness/tables/verdicts.csv``, ``beyond/summary.json``,
``peers/tables/controls_sins_plus.csv``), and the links. The README includes it between its
``findings`` markers (``python -m sins_cli.report.findings --write``; a test fails when they differ).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from sins_cli.analysis.comparisons import describe
from sins_cli.analysis.verdicts import FAILS, HOLDS, INCONCLUSIVE, NOT_RUN

START = "<!-- findings: generated from the reports' tables; "
END = "<!-- findings: end -->"
MARKER = "<!-- findings: "  # the start marker's prefix (an earlier README's marker named the long form)
SHOWN = 4  # comparisons shown per claim (the rest: claim_comparisons.csv)


def _deciding(c) -> list:
    """The comparisons that carry the claim's verdict: all of a claim that holds, else those that
    share its verdict (the ones that do not hold, or the inconclusive ones)."""
    if c.verdict == HOLDS:
        return list(c.comparisons)
    same = [x for x in c.comparisons if x.verdict == c.verdict]
    return same or list(c.comparisons)


def _line(c, robust: dict | None) -> str:
    parts = _deciding(c)
    shown = "; ".join(describe(x) for x in parts[:SHOWN])
    more = f"; {len(parts) - SHOWN} more in `claim_comparisons.csv`" if len(parts) > SHOWN else ""
    grid = ""
    if robust is not None and c.id in robust:
        r = robust[c.id]
        readings = (f" and in {r['readings_holds']} of {r['readings']} readings" if r["readings"] else
                    " (no reading was run)")
        grid = (f" Across the robustness grid: **{r.get('label') or r['robustness']}**; holds on {r['seeds_holds']} of {r['seeds']} "
                f"root seeds{readings}"
                + (f"; another verdict on {r['seed_flips']}" if r["seed_flips"] else "")
                + (f"; another verdict under {r['reading_flips']}" if r["reading_flips"] else "") + ".")
    ours = f" Ours: {shown}{more}." if shown else (f" ({c.note})" if c.note else "")
    return f"- **{c.id}** {c.verdict}: {c.text}{ours}{grid}"


def decision_line(decision) -> str:
    """Which interval decided, and the measured rates it was chosen by (D56)."""
    from sins_cli.analysis.intervals import LABELS, METHODS, RATE_BOUND

    r = decision.rates
    if not r.get("nulls"):
        return f"The verdicts are decided by {LABELS[decision.method]} ({decision.why})."
    rates = ", ".join(f"{LABELS[m]} {r[m]:.1%}" for m in METHODS)
    return (f"The verdicts are decided by {LABELS[decision.method]}: on {r['nulls']:,} simulated nulls of the claims' "
            f"{r['comparisons']} two-system comparisons (the results' own replications and spread, no true difference) the "
            f"false-difference rates are {rates} (nominal 5%, bound {RATE_BOUND:.1%}; the rule was fixed before they "
            "were measured, D56).")


def findings_markdown(claims: list, summary=None, decision=None) -> str:
    """The README's findings, from the claims, the deciding interval and (if any) the robustness summary."""
    robust = None if summary is None else {r["claim"]: r for r in summary.to_dict("records")}
    groups = []
    if robust is None:
        groups.append(("Without robustness results (run `sins robustness`), these are the verdicts of one root "
                       "seed and one set of readings:", list(claims)))
    else:
        def label(c):
            r = robust.get(c.id)
            return None if r is None or r["baseline"] != c.verdict else r["robustness"]

        holds_all = [c for c in claims if c.verdict == HOLDS and label(c) == "robust"]
        holds_some = [c for c in claims if c.verdict == HOLDS and label(c) != "robust"]
        rest = [c for c in claims if c.verdict != HOLDS]
        groups += [("**Hold on every root seed and under every reading:**", holds_all),
                    ("**Hold on the report's seed, but not on every seed or reading** (not findings that hold):",
                     holds_some),
                    ("**Do not hold, or inconclusive, on the report's seed:**", rest)]
        stale = [c.id for c in claims if c.id in robust and robust[c.id]["baseline"] != c.verdict]
        if stale:
            groups.insert(0, (f"The robustness grid is stale for {', '.join(stale)} (its baseline verdict differs "
                              "from this report's): run `sins robustness`.", []))
    counts = {v: sum(1 for c in claims if c.verdict == v) for v in (HOLDS, FAILS, INCONCLUSIVE, NOT_RUN)}
    out = [f"On the report's seed, of the {len(claims)} claims {counts[HOLDS]} hold, {counts[FAILS]} do not hold, "
           f"{counts[INCONCLUSIVE]} are inconclusive and {counts[NOT_RUN]} were not run "
           "([reports/paper/report.md](reports/paper/report.md), `tables/claims.csv`)."]
    if decision is not None:
        out.append(decision_line(decision))
    for head, cs in groups:
        out.append(head)
        if cs:
            out.append("\n".join(_line(c, robust) for c in cs))
        elif not head.startswith("The robustness grid is stale"):
            out.append("- none")
    return "\n\n".join(out) + "\n"


def readme_markdown(reports: Path) -> str:
    """The README's short findings, from the tables under ``reports`` (``findings_short``)."""
    from sins_cli.report.findings_short import readme_markdown as short_form

    return short_form(reports)


def readme_block(text: str) -> str:
    return f"{START}python -m sins_cli.report.findings --write -->\n{text.rstrip()}\n{END}"


def write_readme(readme: Path, reports: Path) -> bool:
    """Put the short findings (``readme_markdown(reports)``) into the README between the markers; returns
    whether the README changed."""
    from sins_cli.model.files import write_text

    findings = readme_markdown(Path(reports))
    text = readme.read_text(encoding="utf-8")
    pattern = re.compile(re.escape(MARKER) + r".*?" + re.escape(END), re.S)
    if not pattern.search(text):
        raise SystemExit(f"{readme}: no findings markers")
    new = pattern.sub(lambda _m: readme_block(findings), text)
    if new != text:
        write_text(readme, new)
    return new != text


if __name__ == "__main__":  # python -m sins_cli.report.findings --write
    root = Path(__file__).resolve().parents[2]
    if "--write" in sys.argv:
        changed = write_readme(root / "README.md", root / "reports")
        print("README.md updated" if changed else "README.md already up to date")
