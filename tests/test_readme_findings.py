"""The README's findings (and docs/findings.md, where they are in full) say only what the committed reports say."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?")


def _readme() -> str:
    return (ROOT / "README.md").read_text(encoding="utf-8")


def test_the_readme_includes_the_findings_the_reports_tables_give():
    from sins_cli.report.findings import END, START, readme_markdown

    text = _readme()
    block = text[text.index(START):text.index(END)]
    body = block.split("-->\n", 1)[1].rstrip()
    assert body == readme_markdown(ROOT / "reports").rstrip(), \
        "run `python -m sins_cli.report.findings --write` after regenerating the reports"


HEADS = (("**SINS against its peers**", "peers"), ("**SINS+, the paper's future work**", "peers"),
         ("**SINS+ and its peers across root seeds**", "robustness"), ("**Beyond the paper**", "beyond"))


def _paragraph(text: str, head: str) -> str:
    """From ``head`` to the end of its paragraph or list item."""
    start = text.index(head)
    ends = [i for i in (text.find("\n\n", start), text.find("\n- ", start)) if i >= 0]
    return text[start:min(ends) if ends else len(text)]


def _numbers(text: str) -> set:
    return {m.group(0).lstrip("-") for m in NUMBER.finditer(text)}


@pytest.mark.parametrize("doc", ["README.md", "docs/findings.md"])
def test_every_number_of_the_peers_and_beyond_findings_is_in_their_reports(doc):
    """The README's short lines and docs/findings.md's paragraphs, each against its report."""
    text = (ROOT / doc).read_text(encoding="utf-8")
    for head, report in HEADS:
        assert head in text, f"{doc}: no paragraph {head}"
        para = _paragraph(text, head)
        para = re.sub(r"\[[^\]]*\]\([^)]*\)|D\d+|C\d+|`[^`]*`|\d+% clutter", " ", para)  # links, decisions, code, the clutter levels
        have = _numbers((ROOT / "reports" / report / "report.md").read_text(encoding="utf-8"))
        missing = sorted(_numbers(para) - have)
        assert not missing, f"{doc}, {head}: numbers not in reports/{report}/report.md: {missing}"


def test_the_number_check_sees_a_number_no_report_has():
    text = "**Beyond the paper** ([reports/beyond/report.md](reports/beyond/report.md)): 1.0086 and 98765.4321\n"
    para = re.sub(r"\[[^\]]*\]\([^)]*\)|D\d+|C\d+|`[^`]*`|\d+% clutter", " ", _paragraph(text, "**Beyond the paper**"))
    have = _numbers((ROOT / "reports" / "beyond" / "report.md").read_text(encoding="utf-8"))
    assert sorted(_numbers(para) - have) == ["98765.4321"]


# --- each sentence of the short findings is computed from the table it quotes --------------------------------

def _tables(tmp_path, explore=("does not hold",) * 9 + ("holds",) * 3, single=-3.5, best=(23.5, 42.7),
            twin_failing=9):
    """A reports/ directory with the tables the short findings read, their values given."""
    import json

    import pandas as pd

    (tmp_path / "paper" / "tables").mkdir(parents=True)
    (tmp_path / "robustness" / "tables").mkdir(parents=True)
    (tmp_path / "beyond").mkdir()
    (tmp_path / "peers" / "tables").mkdir(parents=True)
    ids = [f"C{i}" for i in range(1, 13)]
    pd.DataFrame({"claim": ids, "verdict": ["holds"] * 6 + ["does not hold"] * 6,
                  "pooled_verdict": ["holds"] * 12, "label": ["holds on every seed and reading"] * 12}
                 ).to_csv(tmp_path / "paper" / "tables" / "claims.csv", index=False)
    pd.DataFrame({"condition": ["explore_range_case"] * 12, "kind": "reading", "claim": ids, "verdict": list(explore)}
                 ).to_csv(tmp_path / "robustness" / "tables" / "verdicts.csv", index=False)
    ab = {f"{seq}/single_case": {"solved_verdict": "no clear difference", "steps_diff": [d, d - 3.3, d + 2.8],
                                 "steps_verdict": "better" if d + 2.8 < 0 else ("worse" if d - 3.3 > 0 else
                                                                                  "no clear difference")}
          for seq, d in (("c15", single), ("c50", -3.8))}
    sb = {seq: {"steps_diff": [d, d - 5, d + 5], "steps_verdict": "worse"} for seq, d in zip(("c15", "c50"), best)}
    (tmp_path / "beyond" / "summary.json").write_text(json.dumps({"ablations": ab, "sins_vs_static_best": sb}))
    rows = [{"control": "shift", "passed": True}] * 88 + [{"control": "twin", "passed": True}] * (49 - twin_failing) \
        + [{"control": "twin", "passed": False}] * twin_failing
    pd.DataFrame(rows).to_csv(tmp_path / "peers" / "tables" / "controls_sins_plus.csv", index=False)
    return tmp_path


def test_the_short_findings_quote_their_tables(tmp_path):
    from sins_cli.report.findings import readme_markdown

    text = readme_markdown(_tables(tmp_path))
    assert "- **C1** 15%: SINS as good as static15: pooled over the seeds **holds**; holds on every seed and reading" in text
    assert "`explore_range_case`), 9 of the 12 claims do not hold (C1, C2, C3, C4, C5, C6, C7, C8, C9)" in text
    assert "matches or beats the default library (one-case minus default; c15: steps -3.5 [-6.8, -0.7] (better)" in text
    assert "beat SINS by 23.5-42.7 steps per world" in text
    assert "88 of 88 give the known answer; its twin" in text and "a difference in 9 of 49 comparisons" in text
    assert "88 of 88." not in text  # never the shifts' count as if it were every control's


def test_each_sentence_changes_when_its_table_changes(tmp_path):
    from sins_cli.report.findings import readme_markdown

    base = readme_markdown(_tables(tmp_path / "a"))
    for changed, gone, now in (
            (dict(explore=("does not hold",) * 4 + ("holds",) * 8), "9 of the 12 claims do not hold",
             "4 of the 12 claims do not hold (C1, C2, C3, C4)"),
            (dict(single=+4.0), "matches or beats", "steps +4.0 [+0.7, +6.8] (worse)"),
            (dict(best=(10.0, 42.7)), "23.5-42.7", "beat SINS by 10.0-42.7 steps"),
            (dict(twin_failing=2), "a difference in 9 of 49", "a difference in 2 of 49 comparisons (135 of 137")):
        text = readme_markdown(_tables(tmp_path / gone[:5].replace(" ", "_"), **changed))
        assert gone in base and gone not in text, gone
        assert now in text, now


def test_a_missing_table_drops_its_sentence_and_invents_nothing(tmp_path):
    from sins_cli.report.findings import readme_markdown

    root = _tables(tmp_path)
    (root / "beyond" / "summary.json").unlink()
    (root / "paper" / "tables" / "claims.csv").write_text("claim,verdict\nC1,holds\n")
    text = readme_markdown(root)
    assert "static-best" not in text and "one-case" not in text
    assert "- **C1** 15%: SINS as good as static15: pooled over the seeds not computed; no robustness grid" in text
