"""The README's findings (and docs/findings.md, where they are in full) say only what the committed reports say."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?")


def _readme() -> str:
    return (ROOT / "README.md").read_text(encoding="utf-8")


def test_the_readme_includes_the_findings_the_paper_report_wrote():
    from sins_cli.report.findings import END, START

    text = _readme()
    block = text[text.index(START):text.index(END)]
    body = block.split("-->\n", 1)[1].rstrip()
    assert body == (ROOT / "reports" / "paper" / "findings.md").read_text(encoding="utf-8").rstrip(), \
        "run `python -m sins_cli.report.findings --write` after regenerating reports/paper"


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
