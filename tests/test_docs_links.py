"""The documents hold together: every relative link in README.md and docs/*.md reaches a file (and, inside
a Markdown file, a heading), and docs/decisions.md has one heading per decision, in numeric order, each
listed once in its contents."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DECISIONS = ROOT / "docs" / "decisions.md"
LINK = re.compile(r"(?<!\!)\[(?:[^\]\[]|\[[^\]]*\])*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
IMAGE = re.compile(r"!\[[^\]]*\]\(([^)\s]+)\)|<img [^>]*src=\"([^\"]+)\"")
HEADING = re.compile(r"^#{1,6} (.+?)\s*#*\s*$", re.M)
DECISION = re.compile(r"^## D(\d+): (.+)$", re.M)


def github_anchor(heading: str) -> str:
    """The id GitHub gives a heading: lower case, punctuation dropped but '-' and '_', spaces to '-'."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link's text only
    text = re.sub(r"[^\w\- ]", "", text.strip().lower())
    return text.replace(" ", "-")


def anchors(path: Path) -> set:
    text = re.sub(r"^```.*?^```", "", path.read_text(encoding="utf-8"), flags=re.M | re.S)
    seen: dict = {}
    out = set()
    for m in HEADING.finditer(text):
        a = github_anchor(m.group(1))
        n = seen.get(a, 0)
        seen[a] = n + 1
        out.add(a if n == 0 else f"{a}-{n}")
    out |= set(re.findall(r"<a (?:id|name)=\"([^\"]+)\"", text))
    return out


def documents() -> list:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def links(path: Path) -> list:
    text = path.read_text(encoding="utf-8")
    text = re.sub(r"^```.*?^```", "", text, flags=re.M | re.S)  # code blocks hold no links
    text = re.sub(r"`[^`\n]*`", "", text)
    found = [m.group(1) for m in LINK.finditer(text)]
    found += [a or b for a, b in IMAGE.findall(text)]
    return [t for t in found if not re.match(r"^[a-z][a-z0-9+.-]*:", t)]  # http:, mailto: ... are not checked


def test_the_anchor_rule_is_githubs():
    assert github_anchor("D8: rho's velocity term") == "d8-rhos-velocity-term"
    assert github_anchor("D61: `lm_staticH`: Learning Momentum from SINS's start") == \
        "d61-lm_statich-learning-momentum-from-sinss-start"
    assert github_anchor("D93: SINS+ and the peers") == "d93-sins-and-the-peers"


@pytest.mark.parametrize("doc", documents(), ids=lambda p: p.name)
def test_every_relative_link_reaches_a_file_and_its_heading(doc):
    bad = []
    for target in links(doc):
        path, _, frag = target.partition("#")
        dest = (doc.parent / path).resolve() if path else doc
        if not dest.exists():
            bad.append(f"{target} (no such file)")
        elif frag and dest.suffix == ".md" and frag not in anchors(dest):
            bad.append(f"{target} (no such heading)")
    assert not bad, f"{doc.relative_to(ROOT)}: broken links: {bad}"


def test_the_link_check_sees_a_broken_link(tmp_path):
    doc = tmp_path / "a.md"
    (tmp_path / "b.md").write_text("# Here\n", encoding="utf-8")
    doc.write_text("[ok](b.md#here) [gone](c.md) [no heading](b.md#there) `[code](x.md)` [web](https://x.org)\n",
                   encoding="utf-8")
    assert links(doc) == ["b.md#here", "c.md", "b.md#there"]
    assert "here" in anchors(tmp_path / "b.md") and "there" not in anchors(tmp_path / "b.md")


def _decisions():
    text = DECISIONS.read_text(encoding="utf-8")
    heads = [(int(n), title) for n, title in DECISION.findall(text)]
    contents = text[text.index("## Contents"):]
    contents = contents[:contents.index("\n## ", 1)]
    entries = re.findall(r"^- \[D(\d+): (.+)\]\(#([^)]+)\)$", contents, re.M)
    return text, heads, [(int(n), title, a) for n, title, a in entries]


def test_one_heading_per_decision_in_numeric_order():
    _, heads, _ = _decisions()
    numbers = [n for n, _ in heads]
    assert numbers, "docs/decisions.md has no `## D<n>: <title>` heading"
    assert len(set(numbers)) == len(numbers), f"a decision has two headings: {numbers}"
    assert numbers == sorted(numbers), "the decisions are not in numeric order"


def test_the_contents_list_every_decision_once_in_order_and_link_its_heading():
    text, heads, entries = _decisions()
    assert [(n, t) for n, t, _ in entries] == heads, \
        "docs/decisions.md: the contents and the headings differ (add a new decision's line to the contents)"
    have = anchors(DECISIONS)
    for n, title, anchor in entries:
        assert anchor == github_anchor(f"D{n}: {title}") and anchor in have, f"D{n}: link #{anchor}"


def test_no_decision_is_written_outside_its_heading():
    text, heads, _ = _decisions()
    body = text[text.index("\n## D"):]
    assert not re.findall(r"^- \*\*D\d+ ", body, re.M), "a decision written as a bullet, not under a heading"


# --- the README: read in five minutes ---------------------------------------------------------------

README = ROOT / "README.md"


def test_the_readme_is_short_and_opens_on_a_first_run_and_the_whole_paper():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 250, f"README.md has {len(lines)} lines, more than 250: move the detail to docs/"
    first = "\n".join(lines[:40])
    assert "sins run experiment=single" in first, "no small first run in the README's first 40 lines"
    assert "pip install -q -e . && .venv/bin/sins run\n" in first + "\n", "no whole-paper command in the first 40 lines"


def test_the_readme_has_the_test_command_ci_runs():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    command = ci[ci.index("# The README's test command, verbatim:") + 1].strip()
    assert f"    {command}\n" in README.read_text(encoding="utf-8")


def test_the_readme_names_every_sub_package_of_sins_cli():
    text = README.read_text(encoding="utf-8")
    table = text[text.index("| layer | what it holds |"):]
    table = table[:table.index("\n\n")]
    packages = sorted(p.name for p in (ROOT / "sins_cli").iterdir() if p.is_dir() and p.name != "__pycache__")
    assert "kernels" in packages and "cli" in packages
    missing = [p for p in packages if f"| `sins_cli/{p}/` |" not in table]
    assert not missing, f"README's layer table lacks {missing}"


def test_the_readme_gives_every_field_of_the_navigator_contract_with_its_default():
    import dataclasses

    from sins_cli.model.plugins import Controller

    text = README.read_text(encoding="utf-8")
    section = text[text.index("## Your own navigator"):]
    section = section[:section.index("\n## ", 1)]
    for f in dataclasses.fields(Controller):
        if f.default is not dataclasses.MISSING:
            default = f"`{f.default!r}`".replace("'", '"')
        elif f.default_factory is not dataclasses.MISSING:
            default = f"`{f.default_factory()!r}`"
        else:
            default = "(required)"
        assert f"| `{f.name}` | {default} |" in section, f"README's contract: field {f.name}, default {default}"
    assert "step(inputs, params, outcome, state) -> float64[4]" in section
    assert "initial_state(settings)" in section
