"""Drawings: worlds with a robot's path, and case libraries (the paper's Figure 3)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sins_cli.model.files import save_figure_file  # noqa: E402
from sins_cli.model.library import VALUE_NAMES  # noqa: E402
from sins_cli.run.phases import phase  # noqa: E402

# byte-stable output: no dates or random ids in the files
SAVE_META = {"png": {"Software": None}, "svg": {"Date": None, "Creator": None}}
DPI = 110  # every figure's PNG


@dataclass(frozen=True)
class FigureDir:
    """A report's ``figures/`` directory and the files each of its figures is written as (the config's
    ``report.formats``: png always, svg when asked, D87)."""

    path: Path
    formats: tuple = ("png",)

    def __post_init__(self):
        object.__setattr__(self, "path", Path(self.path))
        object.__setattr__(self, "formats", tuple(str(f) for f in self.formats))

    def svg_link(self, stem: str) -> str | None:
        """The report's link to a figure's SVG (relative to the report), None when it is not written."""
        return f"{self.path.name}/{stem}.svg" if "svg" in self.formats else None

    def save(self, fig, stem: str) -> None:
        """``<stem>.svg`` (when asked) then ``<stem>.png``: the layout computed for the first is kept for the
        second (half the layout time). An SVG of an earlier build is removed when not asked, so the directory
        holds the files the report links."""
        if "svg" in self.formats:
            save_figure(fig, self.path / f"{stem}.svg")
            fig.set_layout_engine("none")
        else:
            (self.path / f"{stem}.svg").unlink(missing_ok=True)
        with phase("report.png"):
            bbox = tight_bbox(fig)
        save_figure(fig, self.path / f"{stem}.png", bbox=bbox)


def tight_bbox(fig):
    """The figure laid out once at the PNG's dpi (its layout engine run, then none) and its bounding box as
    ``savefig(bbox_inches="tight")`` finds it: saved with it, the PNG is drawn once instead of twice (the
    "tight" box is found by a draw of its own), and its bytes are the same (D87)."""
    from matplotlib import rcParams
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    dpi = fig.dpi
    fig.set_dpi(DPI)
    try:
        # a figure saved (and closed) once may hold a plain canvas: the PNG's own, Agg, lays it out
        canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
        renderer = canvas.get_renderer()
        engine = fig.get_layout_engine()
        if engine is not None:
            with renderer._draw_disabled():
                engine.execute(fig)
        box = fig.get_tightbbox(renderer)
    finally:
        fig.set_dpi(dpi)
    fig.set_layout_engine("none")
    pad = rcParams["savefig.pad_inches"]
    return box.padded(pad, pad)


def save_figure(fig, path: str | Path, bbox=None) -> None:
    """The figure written to ``path`` (its format from the suffix), cropped to ``bbox`` [in] if given, else to
    its tight bounding box; closed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ext = path.suffix.lower().lstrip(".") or "png"
    kwargs = {"metadata": SAVE_META.get(ext, {})}
    if ext == "svg":
        plt.rcParams["svg.hashsalt"] = "sins"
    with phase(f"report.{ext}"):  # the report's time per format (run.phases)
        save_figure_file(fig, path, dpi=DPI, bbox_inches="tight" if bbox is None else bbox, **kwargs)
    plt.close(fig)


def draw_world_on(ax, world, path=None, label=None):
    for x, y, r in zip(world.obs_x, world.obs_y, world.obs_r):
        ax.add_patch(plt.Circle((x, y), r, color="0.55", lw=0))
    if path is not None:
        ax.plot(path[:, 0], path[:, 1], lw=1.0, color="tab:blue", label=label)
    ax.plot(*world.start, marker="s", color="black", ms=7, ls="none")
    ax.plot(*world.goal, marker="s", mfc="white", mec="black", ms=7, ls="none")
    ax.set_xlim(0, world.width)
    ax.set_ylim(0, world.height)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def draw_world(world, out, path=None, title=None) -> None:
    fig, ax = plt.subplots(figsize=(5, 5))
    draw_world_on(ax, world, path)
    if title:
        ax.set_title(title, fontsize=9)
    save_figure(fig, out)


def draw_cases(lib, out) -> None:
    """Each case a column: its four inputs (top) and four outputs (bottom) over its positions."""
    n = max(1, lib.n_cases)
    cols = min(n, 5)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(2 * rows, cols, figsize=(3.2 * cols, 3.4 * rows), squeeze=False, sharey=True,
                             constrained_layout=True)
    for c in range(rows * cols):
        ax_in = axes[2 * (c // cols), c % cols]
        ax_out = axes[2 * (c // cols) + 1, c % cols]
        if c >= lib.n_cases:
            ax_in.axis("off")
            ax_out.axis("off")
            continue
        length = int(lib.lengths[c])
        q = np.arange(length)
        for d in range(4):
            ax_in.plot(q, lib.cases[c, :length, d], marker=".", label=VALUE_NAMES[d])
            ax_out.plot(q, lib.cases[c, :length, 4 + d], marker=".", label=VALUE_NAMES[4 + d])
        ax_in.set_title(f"case {c} (used {int(lib.used[c, 0])})", fontsize=8)
        ax_in.set_ylim(-0.05, 1.05)
        ax_in.tick_params(labelsize=7)
        ax_out.tick_params(labelsize=7)
        ax_out.set_xlabel("position", fontsize=7)
    axes[0, 0].legend(fontsize=6, loc="upper right")
    axes[1, 0].legend(fontsize=6, loc="upper right")
    fig.suptitle("inputs (upper rows) and outputs (lower rows) of each case, normalised", fontsize=9)
    save_figure(fig, out)
