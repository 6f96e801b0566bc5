"""The document model of every report: headings, prose, tables and figures, written as Markdown and HTML.

A report collects blocks in order and writes ``report.md`` and a self-contained
``report.html`` (figures embedded as PNG data, nothing loaded from outside). The HTML is the
Markdown rendered by markdown-it-py (CommonMark with its table extension); headings get
ids from their text, and a verdict in bold (``**holds**``) gets its colour. Prose lives in
``templates/<name>.md`` (``string.Template``: ``$name`` placeholders, ``$$`` for a dollar
sign) and is read with :func:`prose`.
Output is byte-stable: nothing depends on the time or the machine.
"""

from __future__ import annotations

import base64
import html
import re
from importlib import resources
from pathlib import Path
from string import Template

from sins_cli.run.phases import phase

from markdown_it import MarkdownIt

from sins_cli.analysis.verdicts import FAILS, HOLDS, INCONCLUSIVE, NOT_RUN

from sins_cli.model.files import write_text

STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;line-height:1.4;color:#222}"
         "table{border-collapse:collapse;font-size:0.85em;margin:0.5em 0;display:block;overflow-x:auto}"
         "th,td{border:1px solid #bbb;padding:0.2em 0.45em;vertical-align:top}th{background:#eee}"
         "td[style*=right]{white-space:nowrap}img{max-width:100%}code{background:#f3f3f3}"
         "p>em:only-child{font-size:0.9em}"
         # a verdict in bold (see VERDICT_CLASSES), in the forest plot's colours (report/forest.py)
         "strong.v-holds{color:#1a7f37}strong.v-fails{color:#c62828}strong.v-inconclusive{color:#b06f00}"
         "strong.v-not-run{color:#777}")
# the bold words coloured as verdicts in the HTML (sins_cli.analysis.verdicts.VERDICTS)
VERDICT_CLASSES = {HOLDS: "v-holds", FAILS: "v-fails", INCONCLUSIVE: "v-inconclusive", NOT_RUN: "v-not-run"}


def prose(name: str, **values) -> str:
    """The template ``templates/<name>.md`` with its placeholders filled (every one must be given)."""
    text = (resources.files("sins_cli.report") / "templates" / f"{name}.md").read_text(encoding="utf-8")
    return Template(text).substitute({k: str(v) for k, v in values.items()}).strip()


def slug(text: str) -> str:
    """A heading's anchor as GitHub makes it (lower case; punctuation dropped; each space a hyphen), so a link
    works in the HTML report and in the Markdown one on GitHub alike."""
    return re.sub(r"[^\w\- ]", "", text.strip().lower()).replace(" ", "-")


def _cell(value) -> str:
    return str(value).replace("|", "\\|").replace("\n", " ")


class Document:
    """An ordered list of Markdown blocks with a title; ``markdown()``, ``html()`` and ``write()``."""

    def __init__(self, title: str):
        self.title = title
        self.blocks: list[str] = []

    def h(self, level: int, text: str) -> None:
        self.blocks.append("#" * level + " " + text)

    def p(self, text: str) -> None:
        """A paragraph, or several (a template's text)."""
        self.blocks.append(text.strip())

    def reserve(self) -> int:
        """A place for blocks written later (``fill``): a section placed before what it summarises."""
        self.blocks.append("")
        return len(self.blocks) - 1

    def fill(self, at: int, write) -> None:
        """``write(doc)`` into the place ``reserve`` returned: its blocks there, in order."""
        part = Document(self.title)
        write(part)
        self.blocks[at:at + 1] = part.blocks

    def ul(self, items) -> None:
        self.blocks.append("\n".join(f"- {i}" for i in items))

    def table(self, header, rows, right=None) -> None:
        """A table; right: the indices of right-aligned (numeric) columns. No rows: '(no results)'."""
        rows = [list(r) for r in rows]
        if not rows:
            self.p("(no results)")
            return
        right = set(right or ())
        lines = ["| " + " | ".join(_cell(h) for h in header) + " |",
                 "|" + "|".join("---:" if i in right else "---" for i in range(len(header))) + "|"]
        lines += ["| " + " | ".join(_cell(v) for v in r) + " |" for r in rows]
        self.blocks.append("\n".join(lines))

    def figure(self, src: str, caption: str, svg: str | None = None) -> None:
        """An image (a PNG path relative to the report) and its caption (with a link to the SVG if given)."""
        alt = Path(src).stem
        link = f" ([SVG]({svg}))" if svg else ""
        self.blocks.append(f"![{alt}]({src})")
        self.blocks.append(f"*{caption}*{link}")

    def markdown(self) -> str:
        return "\n\n".join([f"# {self.title}"] + self.blocks).rstrip() + "\n"

    def html(self, base: Path) -> str:
        """The Markdown as one HTML page; images under base are embedded as PNG data."""
        md = MarkdownIt("commonmark", {"html": False}).enable("table")
        tokens = md.parse(self.markdown())
        for i, tok in enumerate(tokens):
            if tok.type == "heading_open":
                tok.attrSet("id", slug(tokens[i + 1].content))
            children = tok.children or []
            for j, child in enumerate(children[:-2]):
                if (child.type == "strong_open" and children[j + 1].type == "text"
                        and children[j + 2].type == "strong_close"
                        and children[j + 1].content in VERDICT_CLASSES):
                    child.attrSet("class", VERDICT_CLASSES[children[j + 1].content])
            for child in children:
                if child.type == "image":
                    path = Path(base) / str(child.attrGet("src"))
                    if path.is_file():
                        data = base64.b64encode(path.read_bytes()).decode("ascii")
                        child.attrSet("src", f"data:image/png;base64,{data}")
        body = md.renderer.render(tokens, md.options, {})
        return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
                f"<title>{html.escape(self.title)}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n"
                + body + "</body>\n</html>\n")

    def write(self, out: Path, stem: str = "report") -> Path:
        """Write <out>/<stem>.md and <out>/<stem>.html; returns the Markdown's path."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        with phase("report.markdown"):
            write_text(out / f"{stem}.md", self.markdown())
        with phase("report.html"):
            write_text(out / f"{stem}.html", self.html(out))
        return out / f"{stem}.md"
