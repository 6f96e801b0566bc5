"""The peers report: SINS against Learning Momentum, a contextual bandit, the bandit without
context, the static systems and random, on the same worlds (``experiment=peers``).

``build_peers_report(results_dir, experiments, name)`` reads only the Parquet results and their
manifests and writes ``reports/<name>/``: ``report.md`` and ``report.html``, ``figures/`` (the
learning curves of every world set) and ``tables/`` (the estimators per system, the paired
comparisons of SINS with every other system, their controls, the tasks). The comparisons and
controls are ``sins_cli.analysis.peers``; the prose is in ``templates/peers_*.md``.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from sins_cli.analysis import formatting
from sins_cli.analysis.estimators import (BARN, DEFAULT_SETTINGS, ESTIMATORS, LABELS, EstimatorSettings, cumulative,
                                          mean_ci)
from sins_cli.analysis.intervals import RATE_BOUND
from sins_cli.analysis.peers import (NAMES, ORDER, PEERS, choose, comparisons, control_summary, controls,
                                     estimators_in, interval_of, null_pairs, ordered, replication_table, system_of,
                                     verdict_counts, with_reference)
from sins_cli.analysis.verdicts import BETTER, WORSE
from sins_cli.report.curves import Figure, _style, curves, plot_band
from sins_cli.report.document import Document, prose
from sins_cli.report.peers_plus import PLUS, RIVALS, plus_section, plus_tables
from sins_cli.report.figures import FigureDir, plt
from sins_cli.report.results import open_report, safe_name, write_csv
from sins_cli.report.styles import styles_for
from sins_cli.report.tables import SHORT, fmt_ci, provenance_section, write_task_tables

TITLES = {"peers_set1": "set-1 worlds", "peers_unseen_c30": "unseen: 30% clutter",
          "peers_unseen_large": "unseen: large world", "peers_unseen_small": "unseen: small obstacles"}
# experiment=peers has no timing run (D125): its time per world is each world's wall time, and says so
SHORT_ALL = {**SHORT, BARN: "BARN score", "avg_time_ms": "wall time, ms"}
WALL_TIME = ("The time per world of this report is wall time: experiment=peers has no timing run (the CPU-time run "
             "that Tables 2-3, C10 and C12 read times only set 1's systems at set 1's point, D65), so its time "
             "comparisons measure the machine's load while each task ran as well as the system (D125).")
DECIMALS = {**formatting.DECIMALS, BARN: 3}


def world_set_name(experiment: str, sequence: str) -> str:
    """e.g. 'set-1 worlds, c15' for (peers_set1, c15), and for the same stage under another condition of the
    robustness grid (peers_set1__robust-seed-1, c15)."""
    stage = experiment.split("__", 1)[0]
    return f"{TITLES.get(stage, experiment)}, {sequence}"


def _max_step(manifest: dict) -> float:
    return float(manifest.get("provenance", {}).get("config", {}).get("robot", {}).get("max_step", 1.0))


def build_peers_report(results_dir, experiments, name, reports_dir="reports", *,
                       settings: EstimatorSettings = DEFAULT_SETTINGS, formats=("png",)) -> Path:
    """Write reports/<name>/ (report.md, report.html, figures/, tables/) from the results, its estimators read
    with ``settings`` (the config's ``estimators``), its figures in ``formats`` (``report.formats``); returns
    report.md."""
    res, out, figures, tables = open_report(results_dir, experiments, reports_dir, name, formats)
    sets = world_sets(res, settings)
    method, why, skew = choose_sets(sets)
    comp, ctrl, method = decide_sets(sets, method)
    write_csv(rates_table(skew, method), tables / "interval_rates.csv")
    write_csv(comp, tables / "comparisons.csv")
    write_csv(ctrl, tables / "controls.csv")
    write_task_tables(res, tables)
    systems = ordered(s for *_, rows, _, _ in sets for s in rows["system"].unique())

    doc = Document(f"SINS against its peers: report {name}")
    doc.p(prose("peers_intro", systems=", ".join(f"`{s}`" for s in systems),
                sets="; ".join(ws for ws, *_ in sets)))
    doc.h(2, "Provenance")
    provenance_section(doc, res)
    glance_section(doc, comp, [ws for ws, *_ in sets])
    controls_section(doc, ctrl, method, why, skew)
    plus_comp, plus_ctrl = plus_tables(sets, method)  # SINS+ in SINS's place, where it ran
    plus_section(doc, plus_comp, plus_ctrl, [ws for ws, *_ in sets], method, tables)
    for ws, e, seq, rows, reps, est in sets:
        world_set_section(doc, ws, e, seq, rows, reps, est, comp, figures, tables, method, settings=settings)
    time_section(doc, sets, systems)
    doc.h(2, "Method")
    doc.p(prose("peers_method"))
    return doc.write(out)


def world_sets(res, settings: EstimatorSettings = DEFAULT_SETTINGS) -> list:
    """The world sets of the results ``res`` (``load_results``): per experiment and sequence, (world set, experiment,
    sequence, rows, replication table, estimators)."""
    sets = []
    for e in res.present():
        df = with_reference(res.frames[e], _max_step(res.manifests[e]))
        df = df.assign(system=df["point"].map(system_of))
        for seq in sorted(df["sequence"].unique()):
            rows = df[df["sequence"] == seq]
            sets.append((world_set_name(e, seq), e, seq, rows, replication_table(rows, settings=settings),
                         estimators_in(rows)))
    return sets


def choose_sets(sets: list, nulls: int | None = None) -> tuple[str, str, dict]:
    """D121: (the deciding method, why, the rates) by D119's rule on the skew-keeping nulls of every comparison the
    report decides: SINS against every other system and SINS+ against its rivals, per world set and estimator."""
    pairs = {}
    for ws, _, seq, _, r, est in sets:
        for p in null_pairs(r, ws, seq, est) + null_pairs(r, ws, seq, est, base=PLUS, peers=RIVALS):
            pairs.setdefault(p[0], p)  # SINS against SINS+ once: one key, one orientation (D96)
    return choose(list(pairs.values()), nulls)


def decide_sets(sets: list, method: str | None = None) -> tuple[pd.DataFrame, pd.DataFrame, str]:
    """(comparisons, controls, method) of SINS on every world set; the interval is ``method`` when given, else the
    one D121's rule chooses (``choose_sets``), before any comparison is made."""
    if method is None:
        method = choose_sets(sets)[0]
    ctrl = pd.concat([controls(r, ws, seq, est, method=method) for ws, _, seq, _, r, est in sets], ignore_index=True)
    comp = pd.concat([comparisons(r, ws, seq, est, method=method) for ws, _, seq, _, r, est in sets],
                     ignore_index=True)
    return comp, ctrl, method


def rates_table(skew: dict, method: str) -> pd.DataFrame:
    """interval_rates.csv: per method, its pooled and worst false-difference rate on the skew-keeping nulls, how
    many comparisons exceed the bound, and whether it decides."""
    per, pooled = skew.get("per") or {}, skew.get("pooled") or {}
    rows = []
    for m, d119 in (("t", "t"), ("bca", "bca"), ("bootstrap", "percentile")):
        worst = max(per, key=lambda k: (per[k][d119], k)) if per else ""
        rows.append({"method": m, "label": NAMES[m], "comparisons": skew.get("comparisons", 0),
                     "nulls": skew.get("nulls", 0), "pooled_rate": pooled.get(d119, float("nan")),
                     "worst_rate": per[worst][d119] if per else float("nan"), "worst_comparison": worst,
                     "over_bound": sum(1 for r in per.values() if r[d119] > RATE_BOUND), "bound": RATE_BOUND,
                     "decides": m == method})
    return pd.DataFrame(rows)


def glance_section(doc: Document, comp: pd.DataFrame, world_sets: list[str]) -> None:
    """Per peer and world set: in how many estimators SINS is better, worse, not clearly different."""
    doc.h(2, "At a glance: SINS against each system")
    if comp.empty:
        doc.p("No SINS results: nothing to compare.")
        return
    counts = verdict_counts(comp)
    peers = ordered(counts["peer"])
    rows = []
    for peer in peers:
        row = [f"`{peer}`"]
        for ws in world_sets:
            c = counts[(counts["peer"] == peer) & (counts["world_set"] == ws)]
            row.append("" if c.empty else f"{int(c['better'].iloc[0])} / {int(c['worse'].iloc[0])}")
        rows.append(row)
    doc.p(prose("peers_glance"))
    doc.table(["SINS against", *world_sets], rows, right=set(range(1, len(world_sets) + 1)))
    lines = []
    for peer in [p for p in peers if p in PEERS or p not in ORDER]:  # the peers, and any navigator installed
        g = comp[comp["peer"] == peer]
        lines.append(f"against `{peer}`: SINS is better in {int((g['verdict'] == BETTER).sum())} and worse in "
                     f"{int((g['verdict'] == WORSE).sum())} of {len(g)} comparisons")
    if lines:
        doc.ul(lines)
    if "avg_time_ms" in set(comp["estimator"]):
        doc.p(WALL_TIME)


def _pct(rate: float) -> str:
    return "n/a" if rate != rate else f"{rate:.1%}"


def _twin_time_note(ctrl: pd.DataFrame) -> str:
    """How many of the twin's differences are in the wall time, which also measures the machine's load."""
    twin = ctrl[(ctrl["control"] == "twin") & (ctrl["verdict"].isin([BETTER, WORSE]))]
    n_time = int((twin["estimator"] == "avg_time_ms").sum())
    if n_time == 0:
        return ""
    return (f" {n_time} of the twin's {len(twin)} differences are in the time per world, which measures the "
            "machine's load while each task ran as well as the system (the twin's tasks run after SINS's), so time "
            "differences are the least trustworthy.")


def controls_section(doc: Document, ctrl: pd.DataFrame, method: str, why: str = "", skew: dict | None = None) -> None:
    doc.h(2, "The paired test and its controls")
    s = control_summary(ctrl)
    doc.p(prose("peers_controls", could_fail=s["could_fail"], could_fail_passed=s["could_fail_passed"],
                by_construction=s["by_construction"], self_passed=s["passed"] - s["could_fail_passed"],
                passed=s["passed"], total=s["total"], diff=s["twin_differences"],
                n=s["twin_total"], rate=_pct(s["twin_rate"]), diff_bca=s["twin_differences_bca"],
                rate_bca=_pct(s["twin_rate_bca"]), diff_t=s["twin_differences_t"],
                rate_t=_pct(s["twin_rate_t"]), decides=decides_sentence(method, why, skew)) + _twin_time_note(ctrl))
    failed = ctrl[(ctrl["control"] != "twin") & ~ctrl["passed"].astype(bool)]
    if len(failed):
        doc.p("Failed controls (the comparisons below are not to be trusted until these pass):")
        doc.table(["world set", "control", "system", "estimator", "expected", "verdict"],
                  failed[["world_set", "control", "system", "estimator", "expected", "verdict"]].values.tolist())


def decides_sentence(method: str, why: str, skew: dict | None) -> str:
    """Which interval decides and why, from the skew-keeping nulls' rates (D121)."""
    pooled = (skew or {}).get("pooled") or {}
    head = f"**{NAMES[method][0].upper()}{NAMES[method][1:]} decides**"
    if not pooled:
        return f"{head}: {why}." if why else f"{head} (named by the caller, not chosen here)."
    rates = ", ".join(f"{NAMES[m]} {_pct(pooled[d])}"
                      for m, d in (("t", "t"), ("bca", "bca"), ("bootstrap", "percentile")))
    return (f"On the skew-keeping nulls of the {skew['comparisons']} comparisons over three or more replications "
            f"({skew['nulls']} nulls), the false-difference rates are {rates} (bound {RATE_BOUND:.1%}): {why}. "
            f"{head}; every interval stays in `tables/comparisons.csv`, the rates in `tables/interval_rates.csv`")


def _estimator_rows(reps: pd.DataFrame, est, systems) -> list[list[str]]:
    rows = []
    for s in systems:
        g = reps[reps["system"] == s]
        cells = []
        for e in est:
            m, h = mean_ci(g[e])
            cells.append(formatting.mean_ci(m, h, DECIMALS.get(e, 2)) if e == BARN else fmt_ci(m, h, e))
        rows.append([f"`{s}`", str(g["replication"].nunique())] + cells)
    return rows


def world_set_section(doc, ws, experiment, sequence, rows, reps, est, comp, figures, tables, method, *,
                      settings: EstimatorSettings = DEFAULT_SETTINGS) -> None:
    systems = ordered(reps["system"])
    doc.h(2, f"World set: {ws}")
    n_worlds = rows.groupby(["point", "replication"])["world_index"].nunique()
    doc.p(f"Experiment `{experiment}`, sequence `{sequence}`: {int(n_worlds.max())} worlds per replication, the "
          "same worlds for every system within a replication. Final estimators, mean and 95% CI over replications"
          + (" (the BARN score's reference is the true shortest path, or the suite's reference length)"
             if BARN in est else "") + ":")
    doc.table(["system", "reps"] + [SHORT_ALL[e] for e in est], _estimator_rows(reps, est, systems),
              right=set(range(1, len(est) + 2)))
    write_csv(reps, tables / f"replications_{safe_name(experiment)}_{safe_name(sequence)}.csv")
    f = fig_peers(rows, ws, systems, figures, f"curves_{safe_name(experiment)}_{safe_name(sequence)}",
                  settings=settings)
    doc.figure(f"figures/{f.stem}.png", f.caption, svg=figures.svg_link(f.stem))
    c = comp[comp["world_set"] == ws]
    if c.empty:
        return
    doc.p(f"SINS minus each system, paired by replication (95% CI of {NAMES[method]}); **better** / **worse** when "
          "the whole CI is on one side of 0:")
    table = []
    for peer in ordered(c["peer"]):
        cells = []
        for e in est:
            r = c[(c["peer"] == peer) & (c["estimator"] == e)].iloc[0]
            d = DECIMALS.get(e, 2)
            lo, hi = interval_of(r, method)
            mark = f" **{r['verdict']}**" if r["verdict"] in (BETTER, WORSE) else ""
            cells.append(f"{formatting.number(r['estimate'], d)} [{formatting.number(lo, d)}, "
                         f"{formatting.number(hi, d)}]{mark}")
        table.append([f"`{peer}`"] + cells)
    doc.table(["SINS minus"] + [SHORT_ALL[e] for e in est], table, right=set(range(1, len(est) + 1)))


def fig_peers(rows: pd.DataFrame, ws: str, systems, figures: FigureDir, stem: str, *,
              settings: EstimatorSettings = DEFAULT_SETTINGS) -> Figure:
    """Learning curves: the cumulative average of each estimator over the world sequence, every system."""
    sequence = str(rows["sequence"].iloc[0])
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5), layout="constrained")
    styles = styles_for(systems)  # every system its own colour and dashes, an installed plugin's included
    for ax, est in zip(axes.flat, ESTIMATORS):
        cum = cumulative(rows, est, settings=settings)
        cum["system"] = cum["point"].map(system_of)
        for s in systems:
            pts = sorted(cum.loc[cum["system"] == s, "point"].unique())
            plot_band(ax, curves(cum, sequence, pts), s, styles[s].color, ls=styles[s].ls,
                      lw=2.0 if s == "sins" else 1.2)
        _style(ax, est)
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(f"SINS and its peers, {ws}: cumulative estimators", fontsize=10)
    figures.save(fig, stem)
    plt.close(fig)
    return Figure(stem, f"{ws}: cumulative average of each estimator over the world sequence (mean and 95% CI "
                        "band over replications); SINS thick, the learners solid, the fixed and random systems dashed, "
                        "every system its own colour and dashes.")


def time_section(doc: Document, sets, systems) -> None:
    """The wall time per world of every system on every world set."""
    doc.h(2, "Time per world")
    doc.p(f"{LABELS['avg_time_ms']}: mean and 95% CI over replications (wall time of the compiled control loop "
          "alone, on the machine of the run; see the provenance).")
    rows = []
    for s in systems:
        row = [f"`{s}`"]
        for _, _, _, _, reps, _ in sets:
            g = reps[reps["system"] == s]
            row.append(fmt_ci(*mean_ci(g["avg_time_ms"]), "avg_time_ms") if len(g) else "")
        rows.append(row)
    doc.table(["system"] + [ws for ws, *_ in sets], rows, right=set(range(1, len(sets) + 1)))
