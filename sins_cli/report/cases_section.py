"""What SINS's case libraries hold, in words (``sins cases explain``), beside what the paper says they capture.

The paper explains its cases twice (section 3): max-size 5 does best at 15% clutter and 15 at 50%
because "complex worlds (i.e., 50% cluttered) require longer sequences of associations to ensure real
progress", and the cases "encode strategic knowledge for navigation that is generally applicable across
different types of environments"; and it closes (section 4) on cases being "not easy to interpret". The
report reads two libraries of experiment set 2 (max-cases 20, replication 0: max-size 5 after the 15%
worlds, max-size 15 after the 50% worlds, the sizes the paper found best), each verified against its
manifest entry, puts every case into words, draws them (``explained_figure``) and measures the
two explanations: how long the cases are, and how many cases of one library have a like case in the
other (RMS difference of their mean values under ``explain.CLUSTER_DISTANCE``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sins_cli.run import store

# (sequence, point) of the libraries the section reads: the max-size the paper found best per clutter
LIBRARIES = (("c15", "sins-mc20-ms5-ci4", "15%"), ("c50", "sins-mc20-ms15-ci4", "50%"))
PAPER = {
    "length": "max-size 5 does best at 15% clutter, 15 at 50%: \"complex worlds (i.e., 50% cluttered) require "
              "longer sequences of associations to ensure real progress\" (section 3, set 2)",
    "shared": "the cases \"encode strategic knowledge for navigation that is generally applicable across "
              "different types of environments\" (section 3, set 4)",
    "words": "\"While SINS' cases do enhance its performance, they are not easy to interpret\" (section 4)",
}


def libraries(res) -> list:
    """[(label, sequence, point, Library)] of ``LIBRARIES`` found in set 2's results (replication 0), each
    file checked against its manifest entry (one that does not verify is left out)."""
    from sins_cli.model.library import load_library
    from sins_cli.report.results import role_of

    names = [e for e in res.present() if role_of(e) == "set2"]
    if not names:
        return []
    experiment = names[0]
    entries = res.manifests.get(experiment, {}).get("tasks", {})
    out = []
    for sequence, point, label in LIBRARIES:
        entry = entries.get(f"{sequence}__{point}__r000")
        if entry is None or "cases" not in entry:
            continue
        path = Path(res.results_dir) / entry["cases"]["file"]
        try:
            store.check_file(path, entry["cases"], entry["config_hash"], "cases")
        except store.Unverified:
            continue
        out.append((label, sequence, point, load_library(path)))
    return out


def figure_jobs(found: list, figures: Path) -> list:
    """One drawing job per library: () -> Figure."""
    from sins_cli.analysis.case_words import clusters_of, explain_library
    from sins_cli.report.curves import Figure

    def job(label, sequence, point, lib):
        stem = f"cases_explained_{sequence}"
        cases = explain_library(lib, f"{point} {sequence}")
        figures.save(explained_figure(cases, f"set 2, {label} clutter, {point}, replication 0: {lib.n_cases} "
                                             f"cases in {len(clusters_of(cases))} clusters"), stem)
        return Figure(stem, f"The case library SINS learned in set 2 ({label} clutter, {point}, replication 0) "
                            "in words (`sins cases explain`): one row per case, its mean inputs | outputs as "
                            "levels (an arrow: a trend over the case), the environment it captures and the "
                            "policy it recommends; lines part clusters of alike cases.")

    return [(lambda f=f: job(*f)) for f in found]


def _like_share(a: np.ndarray, b: np.ndarray, distance: float) -> float:
    """The share of rows of ``a`` with a row of ``b`` within ``distance`` (RMS over the values)."""
    if not len(a) or not len(b):
        return float("nan")
    d = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).mean(axis=2))
    return float((d.min(axis=1) < distance).mean())


def summary(found: list) -> tuple[list, list]:
    """(rows of the per-library table, rows of the paper-beside-ours table), from the libraries alone."""
    from sins_cli.analysis.case_words import CLUSTER_DISTANCE, clusters_of, explain_library

    per, means = [], {}
    for label, sequence, point, lib in found:
        cases = explain_library(lib, f"{point} {sequence}")
        means[label] = np.stack([c.means for c in cases]) if cases else np.zeros((0, 8))
        envs = {}
        for c in cases:
            envs[c.environment] = envs.get(c.environment, 0) + 1
        top, count = max(sorted(envs.items()), key=lambda kv: kv[1]) if envs else ("-", 0)
        per.append({"clutter": label, "library": point, "cases": lib.n_cases, "clusters": len(clusters_of(cases)),
                    "mean_length": float(lib.lengths[: lib.n_cases].mean()) if lib.n_cases else float("nan"),
                    "max_size": lib.max_size, "most_common_environment": top, "its_cases": count})
    beside = []
    if len(per) == 2:
        a, b = per
        beside.append((PAPER["length"], f"mean case length {a['mean_length']:.1f} of {a['max_size']} at {a['clutter']}, "
                                        f"{b['mean_length']:.1f} of {b['max_size']} at {b['clutter']}"))
        la, lb = (r["clutter"] for r in per)
        beside.append((PAPER["shared"],
                       f"{_like_share(means[la], means[lb], CLUSTER_DISTANCE):.0%} of the {la} library's cases have a "
                       f"like case in the {lb} library, {_like_share(means[lb], means[la], CLUSTER_DISTANCE):.0%} "
                       f"of the {lb} library's in the {la} one (RMS difference of mean values < {CLUSTER_DISTANCE})"))
    if per:
        beside.append((PAPER["words"], "; ".join(f"{r['clutter']}: {r['cases']} cases in {r['clusters']} clusters, the "
                                                 f"commonest environment \"{r['most_common_environment']}\" "
                                                 f"({r['its_cases']} cases)" for r in per)))
    return per, beside


def cases_section(doc, found: list, tables: Path) -> None:
    """The section: the paper's explanations beside what the two libraries hold (tables/cases_explained.csv)."""
    import pandas as pd

    from sins_cli.report.results import write_csv

    doc.h(3, "What the cases hold")
    if not found:
        doc.p("Not shown: set 2's libraries of max-cases 20 (max-size 5 at 15%, 15 at 50%) are not in the results.")
        return
    per, beside = summary(found)
    write_csv(pd.DataFrame(per), tables / "cases_explained.csv")
    doc.p("Two libraries SINS learned in experiment set 2 (max-cases 20, replication 0), at the max-size the "
          "paper found best for each clutter, in words (`sins cases explain`; its words and thresholds: "
          "`docs/cases.md`). The figures `cases_explained_c15` and `cases_explained_c50` above draw them case by case.")
    cols = ["clutter", "library", "cases", "clusters", "mean_length", "max_size", "most_common_environment", "its_cases"]
    doc.table([c.replace("_", " ") for c in cols],
              [[f"{r[c]:.1f}" if c == "mean_length" else r[c] for c in cols] for r in per], right=(2, 3, 4, 5, 7))
    doc.table(["the paper says", "our libraries hold"], beside)


def draw_explained(cases: list, out: Path, title: str) -> None:
    """``explained_figure`` written to ``out`` (``sins cases explain --out``)."""
    from sins_cli.report.figures import save_figure

    save_figure(explained_figure(cases, title), out)


def explained_figure(cases: list, title: str):
    """One row per case, sorted by cluster: a heatmap of its mean inputs and outputs, each cell its
    level (an arrow for a trend), the words beside it; clusters are parted by lines."""
    from sins_cli.analysis.case_words import level, trend
    from sins_cli.model.names import INPUT_NAMES, VALUE_NAMES
    from sins_cli.report.figures import plt  # matplotlib only when drawing

    order = sorted(cases, key=lambda c: (c.cluster, c.case))
    grid = np.stack([c.means for c in order])
    n = len(order)
    fig, ax = plt.subplots(figsize=(15, 1.8 + 0.42 * n), constrained_layout=True)
    im = ax.imshow(grid, cmap="viridis", vmin=0.0, vmax=1.0, aspect="auto")
    arrows = {"rising": " \u2191", "falling": " \u2193", "": ""}
    short = {"low": "low", "medium": "med", "high": "high"}
    for i, c in enumerate(order):
        for d in range(grid.shape[1]):
            ax.text(d, i, short[level(c.means[d])] + arrows[trend(c.trends[d])], ha="center", va="center",
                    fontsize=7, color="black" if c.means[d] >= 0.5 else "white")
        ax.text(grid.shape[1] - 0.3, i, f"{c.environment}\n-> {c.policy}", ha="left", va="center", fontsize=6,
                clip_on=False)
    for i in range(1, n):
        if order[i].cluster != order[i - 1].cluster:
            ax.axhline(i - 0.5, color="white", lw=2)
    ax.set_xticks(range(grid.shape[1]), [v.replace("_", "\n") for v in VALUE_NAMES], fontsize=7)
    ax.set_yticks(range(n), [f"cluster {c.cluster} · case {c.case} (len {c.length}, used {c.uses})"
                             for c in order], fontsize=7)
    ax.axvline(len(INPUT_NAMES) - 0.5, color="white", lw=2)
    fig.colorbar(im, ax=ax, shrink=0.4, aspect=40, location="bottom", label="mean value over the case's positions")
    ax.set_title(title, fontsize=9)
    return fig
