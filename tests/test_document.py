"""The document model of the reports: Markdown blocks, HTML through markdown-it-py, prose templates."""

from __future__ import annotations

import pytest

from sins_cli.report.document import Document, prose
from sins_cli.report.figures import FigureDir, plt, save_figure


def test_markdown_blocks():
    doc = Document("Title")
    doc.h(2, "Claims")
    doc.p("One **bold** paragraph.")
    doc.table(["system", "steps"], [["sins", "68.9 ± 1.2"], ["a|b", "1"]], right={1})
    doc.table(["x"], [])
    doc.ul(["one", "two"])
    assert doc.markdown() == ("# Title\n\n## Claims\n\nOne **bold** paragraph.\n\n| system | steps |\n|---|---:|\n"
                              "| sins | 68.9 ± 1.2 |\n| a\\|b | 1 |\n\n(no results)\n\n- one\n- two\n")


def _figure():
    fig, ax = plt.subplots(figsize=(1, 1))
    ax.plot([0, 1], [0, 1])
    return fig


def test_a_figure_is_written_in_the_formats_asked_and_an_old_svg_goes(tmp_path):
    both = FigureDir(tmp_path, ["png", "svg"])
    both.save(_figure(), "f")
    assert (tmp_path / "f.png").read_bytes().startswith(b"\x89PNG") and b"<svg" in (tmp_path / "f.svg").read_bytes()
    assert both.svg_link("f") == f"{tmp_path.name}/f.svg"
    png = FigureDir(tmp_path)  # the config's default, report.formats=[png]
    png.save(_figure(), "f")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.png"] and png.svg_link("f") is None


def test_html_renders_tables_ids_and_embeds_figures(tmp_path):
    fig, ax = plt.subplots(figsize=(1, 1))
    ax.plot([0, 1], [0, 1])
    save_figure(fig, tmp_path / "figures" / "f.png")
    doc = Document("T")
    doc.h(2, "Experiment set 1: Tables 2 and 3")
    doc.table(["a", "b"], [["1", "x|y"]], right={0})
    doc.figure("figures/f.png", "A caption.", svg="figures/f.svg")
    doc.p("See [docs](../../docs/decisions.md) and `code`.")
    html = doc.html(tmp_path)
    assert '<h2 id="experiment-set-1-tables-2-and-3">' in html
    assert '<td style="text-align:right">1</td>' in html and "<td>x|y</td>" in html
    assert html.count("data:image/png;base64,") == 1 and 'src="figures/f.png"' not in html
    assert '<a href="figures/f.svg">SVG</a>' in html and "<em>A caption.</em>" in html
    assert '<a href="../../docs/decisions.md">docs</a>' in html and "<code>code</code>" in html
    md = doc.write(tmp_path)
    assert md.read_text() == doc.markdown() and (tmp_path / "report.html").read_text() == html


def test_prose_templates_fill_every_placeholder():
    text = prose("few_replications", replications=2, few=5)
    assert text.startswith("With only 2 replication(s)") and "fewer than 5" in text
    with pytest.raises(KeyError):
        prose("few_replications", replications=2)
