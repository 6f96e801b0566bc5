"""The sections of the report beyond the paper: the true shortest path, SINS against static-best,
transfer of a learned library, ablations, and unseen worlds (method in ``docs/beyond.md``).

Each section adds its tables and figures to the document and its key numbers to the
summary (``summary.json``); the prose is in ``templates/beyond_*.md``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sins_cli.analysis.replications import METRICS, VERDICT_METRICS, compare
from sins_cli.report.document import Document, prose
from sins_cli.report.extensions_figures import bar_figure, forest_figure, shortest_figures
from sins_cli.report.extensions_tables import (SINS_LABEL, TABLE_METRICS, TRANSFER_ORDER, UNSEEN_TITLES, header,
                                               sequences, stats_of, stats_rows, verdict_of, verdict_rows)
from sins_cli.run.store import load_manifest


def section_shortest(doc: Document, results_dir, data: dict, meta: dict, outdir: Path, summary: dict) -> None:
    doc.h(2, "1. The true shortest path")
    doc.p(prose("beyond_shortest"))
    timing = meta.get("shortest_timing") or {}
    if timing:
        doc.p("Cost per world (one core, outside the timed simulation):")
        doc.table(["worlds", "mean obstacles", "ms per world"],
                  [[k.replace("beyond_", ""), f"{v['obstacles']:.1f}", f"{v['ms_per_world']:.3f}"]
                   for k, v in timing.items()])
    rows = []
    for name, df in sorted(data.items()):
        if name.endswith("_best") or not (name == "beyond_main" or name.startswith("beyond_unseen")):
            continue
        w = df.drop_duplicates(["sequence", "replication", "world_index"])
        for seq, g in w.groupby("sequence"):
            sd = g["shortest_distance"].to_numpy(float)
            fin = np.isfinite(sd)
            r = sd[fin] / g["optimal_distance"].to_numpy(float)[fin]
            key = f"{name.replace('beyond_', '')}/{seq}"
            rows.append([key, len(g), f"{r.mean():.4f}" if len(r) else "n/a", f"{np.median(r):.4f}" if len(r) else "n/a",
                         f"{r.max():.3f}" if len(r) else "n/a", f"{100 * np.mean(r > 1.0 + 1e-9):.1f}",
                         f"{100 * np.mean(~fin):.1f}"])
            summary.setdefault("shortest", {})[key] = {"mean_ratio": float(r.mean()) if len(r) else None,
                                                       "unsolvable_pct": float(100 * np.mean(~fin))}
    doc.p("The worlds themselves (every world of every replication once): shortest / Euclidean over the "
          "solvable worlds, the share whose obstacles lengthen the path at all, and the share that no robot "
          "can solve.")
    doc.table(["worlds", "n", "mean shortest/Euclid", "median", "max", "% lengthened", "% unsolvable"], rows)
    main = data.get("beyond_main")
    if main is not None:
        labels = [x for x in ("static15", "static50", "staticH", "random", SINS_LABEL) if x in set(main["label"])]
        for seq in sequences(main):
            ent = [(lab, stats_of(main, seq, lab)) for lab in labels]
            doc.p(f"**{seq}** (test worlds, mean ± 95% CI over replications): the paper's ratio against the true "
                  "one, and percent solved of all worlds and of the solvable ones.")
            doc.table(["system"] + [METRICS[m][0] for m in ("ratio_euclid", "ratio_shortest", "solved",
                                                             "solvable_solved")],
                      stats_rows(ent, ("ratio_euclid", "ratio_shortest", "solved", "solvable_solved")))
            for lab, s in ent:
                if s is not None:
                    summary.setdefault("ratios", {})[f"{seq}/{lab}"] = {
                        "euclid": float(s["ratio_euclid"].mean()), "shortest": float(s["ratio_shortest"].mean()),
                        "solvable_solved": float(s["solvable_solved"].mean()), "solved": float(s["solved"].mean())}
        # solved worlds that beat the optimum: the step rule checks only a step's end point (D4)
        solved = main[main["solved"].astype(bool)]
        goal_radius = 1.0
        prov = load_manifest(results_dir, "beyond_main").get("provenance", {})
        goal_radius = float(prov.get("config", {}).get("robot", {}).get("goal_radius", goal_radius))
        crossed = solved[~np.isfinite(solved["shortest_distance"])]
        beat = solved[np.isfinite(solved["shortest_distance"])
                      & (solved["distance"] < solved["shortest_distance"] - goal_radius - 1e-9)]
        below = solved[np.isfinite(solved["shortest_distance"])
                       & (solved["distance"] < solved["shortest_distance"] - 1e-9)]
        cuts = ("this never happened measurably here." if len(crossed) == 0 and len(beat) == 0 else
                "the runs above are such cuts.")
        doc.p(prose("beyond_shortest_checks", solved=len(solved), crossed=len(crossed), beat=len(beat),
                    goal_radius=f"{goal_radius:g}", below=len(below), cuts=cuts))
        summary["shortest_checks"] = {"solved_runs": int(len(solved)), "solved_unsolvable": int(len(crossed)),
                                      "beat_optimum": int(len(beat)), "below_shortest": int(len(below))}
    for f, caption in shortest_figures(results_dir, data, outdir):
        doc.figure(f, caption)


def section_static_best(doc: Document, data: dict, meta: dict, boot: dict, outdir: Path, summary: dict) -> None:
    doc.h(2, "2. SINS against static-best")
    best = meta.get("static_best")
    main, bestdf = data.get("beyond_main"), data.get("beyond_best")
    if best:
        spec = best["spec"]
        doc.p(prose("beyond_static_best", stream=best["stream"], **spec))
        rows = []
        for seq, r in best["per_clutter"].items():
            p = r["params"]
            rows.append([seq, f"{p['obstacle_gain']:g}, {p['goal_gain']:g}, {p['noise_gain']:g}, "
                              f"{p['noise_persistence']:g}", r.get("winner", ""), r["evaluations"],
                         f"{r['search_objective']:.1f}",
                         f"{r['select']['objective']:.1f} ({100 * r['select']['solved']:.1f}% solved)",
                         f"{r['calibrated_select']['static15']['objective']:.1f}",
                         f"{r['calibrated_select']['static50']['objective']:.1f}"])
            summary.setdefault("static_best", {})[seq] = p
        doc.table(["clutter", "static-best (obstacle, goal, noise gain, persistence)", "winner", "points evaluated",
                   "search objective", "selection objective", "static15 on selection", "static50 on selection"],
                  rows)
    if main is None:
        return
    groups = {}
    for seq in sequences(main):
        matched = "static-best15" if seq == "c15" else "static-best50"
        other = "static-best50" if seq == "c15" else "static-best15"
        ent = [(lab, stats_of(main, seq, lab)) for lab in ("static15", "static50", "staticH", "random")]
        if bestdf is not None:
            ent += [(lab, stats_of(bestdf, seq, lab)) for lab in (matched, other)]
        ent.append((SINS_LABEL, stats_of(main, seq, SINS_LABEL)))
        groups[seq] = ent
        doc.p(f"**{seq}**, test worlds, mean ± 95% CI over replications:")
        doc.table(header("system"),
                  stats_rows(ent, TABLE_METRICS))
        d = dict(ent)
        pairs = [(f"sins - {lab}", d[SINS_LABEL], d.get(lab), f"{seq}|sins-{lab}")
                 for lab in (matched, other, "static15", "static50", "staticH") if d.get(lab) is not None]
        doc.p(f"Paired differences SINS - X on {seq} (estimate [95% CI], verdict for SINS):")
        doc.table(header("comparison", VERDICT_METRICS), verdict_rows(pairs, boot))
        v = verdict_of(d[SINS_LABEL], d.get(matched), f"{seq}|sins-{matched}", boot, "steps")
        vs = verdict_of(d[SINS_LABEL], d.get(matched), f"{seq}|sins-{matched}", boot, "solved")
        if v is not None:
            summary.setdefault("sins_vs_static_best", {})[seq] = {
                "sins_steps": float(d[SINS_LABEL]["steps"].mean()), "best_steps": float(d[matched]["steps"].mean()),
                "sins_solved": float(d[SINS_LABEL]["solved"].mean()),
                "best_solved": float(d[matched]["solved"].mean()),
                "steps_diff": v[:3], "steps_verdict": v[3], "solved_diff": vs[:3], "solved_verdict": vs[3]}
    bar_figure(groups, ("solved", "steps", "collisions"), outdir / "static_best.png",
               "Test worlds: SINS (red), static-best (green), the paper's systems")
    doc.figure("static_best.png", "Test worlds: percent solved, steps and virtual collisions of SINS (red), "
               "static-best (green) and the paper's systems (grey), mean and 95% CI over replications.")


def section_transfer(doc: Document, data: dict, meta: dict, boot: dict, outdir: Path, summary: dict) -> None:
    doc.h(2, "3. Transfer of a learned case library")
    main = data.get("beyond_main")
    doc.p(prose("beyond_transfer"))
    if main is None:
        return
    groups = {}
    for seq in sequences(main):
        ent = [("scratch", stats_of(main, seq, SINS_LABEL))]
        for name in TRANSFER_ORDER[1:]:
            df = data.get(f"beyond_{name}")
            ent.append((name.replace("_", "-"), stats_of(df, seq, SINS_LABEL) if df is not None else None))
        groups[seq] = ent
        doc.p(f"**test {seq}**, mean ± 95% CI over replications:")
        doc.table(header("library"),
                  stats_rows(ent, TABLE_METRICS))
        base = ent[0][1]
        pairs = [(f"{lab} - scratch", s, base, f"{seq}|{lab}-scratch") for lab, s in ent[1:] if s is not None]
        doc.p(f"Paired differences X - scratch on {seq} (verdict for X):")
        doc.table(header("comparison", VERDICT_METRICS), verdict_rows(pairs, boot))
        for lab, s in ent[1:]:
            if s is not None and base is not None:
                c = compare(s, base, f"{seq}|{lab}-scratch", boot, ("steps", "solved"))
                summary.setdefault("transfer", {})[f"{seq}/{lab}"] = {
                    "steps": float(s["steps"].mean()), "scratch_steps": float(base["steps"].mean()),
                    "steps_diff": c["steps"][:3], "steps_verdict": c["steps"][3],
                    "solved": float(s["solved"].mean()), "solved_verdict": c["solved"][3]}
    bar_figure(groups, ("solved", "steps", "collisions"), outdir / "transfer.png",
               "Transfer: libraries learned on training worlds at 15% / 50%, frozen or warm")
    doc.figure("transfer.png", "Transfer: SINS from an empty library (scratch, red) and from libraries learned on "
               "training worlds at 15% or 50% clutter, frozen or warm; mean and 95% CI over replications.")


def section_ablations(doc: Document, data: dict, meta: dict, boot: dict, outdir: Path, summary: dict) -> None:
    doc.h(2, "4. Ablations")
    main = data.get("beyond_main")
    abl = meta.get("ablations", {})
    doc.p(prose("beyond_ablations"))
    doc.table(["variant", "overrides", "what it is"],
              [[k, " ".join(f"`{o}`" for o in v["overrides"]), v["what"]] for k, v in abl.items()])
    if main is None:
        return
    items = []
    for seq in sequences(main):
        base = stats_of(main, seq, SINS_LABEL)
        ent = [("default", base)]
        for name in abl:
            df = data.get(f"beyond_ablate_{name}")
            ent.append((name, stats_of(df, seq, SINS_LABEL) if df is not None else None))
        doc.p(f"**{seq}**, mean ± 95% CI over replications:")
        doc.table(header("variant"),
                  stats_rows(ent, TABLE_METRICS))
        pairs = [(f"{lab} - default", s, base, f"{seq}|{lab}-default") for lab, s in ent[1:] if s is not None]
        doc.p(f"Paired differences variant - default on {seq} (verdict for the variant):")
        doc.table(header("comparison", VERDICT_METRICS), verdict_rows(pairs, boot))
        for lab, s in ent[1:]:
            if s is not None and base is not None:
                c = compare(s, base, f"{seq}|{lab}-default", boot, ("steps", "solved"))
                items.append((f"{seq} {lab}", c["steps"]))
                summary.setdefault("ablations", {})[f"{seq}/{lab}"] = {
                    "steps": float(s["steps"].mean()), "default_steps": float(base["steps"].mean()),
                    "steps_diff": c["steps"][:3], "steps_verdict": c["steps"][3],
                    "solved": float(s["solved"].mean()), "solved_verdict": c["solved"][3]}
    if items:
        forest_figure(items, outdir / "ablations.png", "steps: variant - default (95% CI)",
                      "Ablations (green: fewer steps, red: more)")
        doc.figure("ablations.png", "Ablations: steps of each variant minus the default's, paired over replications "
                   "(95% CI); green: clearly fewer steps, red: clearly more.")


def section_unseen(doc: Document, data: dict, meta: dict, boot: dict, outdir: Path, summary: dict) -> None:
    doc.h(2, "5. Unseen worlds")
    families = "; ".join(f"`{k.replace('beyond_', '')}`: {v}" for k, v in UNSEEN_TITLES.items())
    doc.p(prose("beyond_unseen", families=families))
    groups = {}
    for exp, title in UNSEEN_TITLES.items():
        df = data.get(exp)
        if df is None:
            continue
        bestdf = data.get(f"{exp}_best")
        for seq in sequences(df):
            ent = [(lab, stats_of(df, seq, lab)) for lab in ("static15", "static50", "staticH", "random")]
            if bestdf is not None:
                ent += [(lab, stats_of(bestdf, seq, lab)) for lab in ("static-best15", "static-best50")]
            ent.append((SINS_LABEL, stats_of(df, seq, SINS_LABEL)))
            fam = exp.replace("beyond_unseen_", "")
            key = seq if fam == seq else f"{fam} {seq}"
            groups[key] = ent
            doc.p(f"**{title}, {seq}**, mean ± 95% CI over replications:")
            doc.table(header("system"),
                      stats_rows(ent, TABLE_METRICS))
            d = dict(ent)
            pairs = [(f"sins - {lab}", d[SINS_LABEL], s, f"{exp}|{seq}|sins-{lab}") for lab, s in ent
                     if lab != SINS_LABEL and s is not None and d.get(SINS_LABEL) is not None]
            doc.p("Paired differences SINS - X (verdict for SINS):")
            doc.table(header("comparison", VERDICT_METRICS), verdict_rows(pairs, boot))
            if d.get(SINS_LABEL) is not None:
                best_static = min(((lab, s) for lab, s in ent if lab != SINS_LABEL and lab != "random" and s is not None),
                                  key=lambda t: t[1]["steps"].mean(), default=None)
                if best_static is not None:
                    c = compare(d[SINS_LABEL], best_static[1], f"{exp}|{seq}|sins-{best_static[0]}", boot,
                                ("steps", "solved"))
                    summary.setdefault("unseen", {})[key] = {
                        "sins_steps": float(d[SINS_LABEL]["steps"].mean()),
                        "sins_solved": float(d[SINS_LABEL]["solved"].mean()),
                        "best_fixed": best_static[0], "best_fixed_steps": float(best_static[1]["steps"].mean()),
                        "best_fixed_solved": float(best_static[1]["solved"].mean()),
                        "steps_diff": c["steps"][:3], "steps_verdict": c["steps"][3],
                        "solved_verdict": c["solved"][3]}
    if groups:
        bar_figure(groups, ("solved", "steps"), outdir / "unseen.png", "Unseen worlds")
        doc.figure("unseen.png", "Unseen world families: percent solved and steps of every system, mean and 95% "
                   "CI over replications.")
