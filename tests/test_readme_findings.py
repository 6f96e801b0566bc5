"""The README's findings say only what the committed reports say."""

import re
from pathlib import Path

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


def _paragraph(head: str) -> str:
    text = _readme()
    start = text.index(head)
    return text[start:text.index("\n\n", start)]


def _numbers(text: str) -> set:
    return {m.group(0).lstrip("-") for m in NUMBER.finditer(text)}


def test_every_number_of_the_peers_and_beyond_findings_is_in_their_reports():
    for head, report in (("**SINS against its peers**", "peers"), ("**SINS+, the paper's future work**", "peers"),
                         ("**SINS+ and its peers across root seeds**", "robustness"), ("**Beyond the paper**", "beyond")):
        para = _paragraph(head)
        para = re.sub(r"\(\[reports/[^)]*\)\)?|D\d+|C\d+|`[^`]*`|\d+% clutter", " ", para)  # links, decisions, code, the clutter levels
        have = _numbers((ROOT / "reports" / report / "report.md").read_text(encoding="utf-8"))
        missing = sorted(_numbers(para) - have)
        assert not missing, f"{head}: numbers not in reports/{report}/report.md: {missing}"
