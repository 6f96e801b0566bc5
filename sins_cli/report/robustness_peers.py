"""SINS+ and SINS against the peers under every root seed: the robustness grid's peers part (D93).

``evaluate_peers`` reads each peers condition's Parquet results (the stages of ``experiment=peers``
on one root seed), decides the peers report's comparisons there (``sins_cli.report.peers.decide_sets``,
SINS against every other system; ``plus_tables``, SINS+ against SINS, LM and the bandit) with the
interval the baseline's rule chose (D121: the claims' rule on the skew-keeping nulls), and counts each
condition's controls (the twin's differences with that interval). ``write_peers`` stores the
rows in ``results_dir/robustness/peers_*.parquet``; ``peers_section`` draws the robustness report's
section from those files alone (``docs/robustness.md`` has the rule, written before its results).
"""

from __future__ import annotations

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from sins_cli.analysis import robustness as A
from sins_cli.analysis.peers import control_summary, twin_differences
from sins_cli.analysis.verdicts import BETTER, WORSE
from sins_cli.model.files import write_table
from sins_cli.report.document import Document
from sins_cli.report.results import load_results

FILES = ("peers_comparisons", "peers_controls")
# the pairs the section shows: SINS+ against each of its rivals, then SINS against the peers it is measured by
SHOWN = (("sins_plus", "sins"), ("sins_plus", "lm"), ("sins_plus", "bandit"), ("sins", "lm"), ("sins", "bandit"))
NAMES = {"sins_plus": "SINS+", "sins": "SINS", "lm": "LM", "bandit": "the bandit"}
CONTROL_COLUMNS = ["condition", "seed_condition", "base", "passed", "total", "could_fail", "could_fail_passed",
                   "twin_differences", "twin_total", "method"]


def evaluate_peers(cfg, conditions, derived) -> tuple[pd.DataFrame, pd.DataFrame] | None:
    """(comparison rows, control rows) of every peers condition, the peers' own (``peers``) first; None when the
    grid has no peers conditions."""
    from sins_cli.analysis.estimators import EstimatorSettings
    from sins_cli.report.peers import decide_sets, world_sets
    from sins_cli.report.peers_plus import PLUS, plus_tables
    from sins_cli.run.robustness import PEERS

    mine = [c for c in conditions if c.kind == PEERS]
    if not mine:
        return None
    settings = EstimatorSettings.of(cfg.estimators)
    rows, ctrl_rows = [], []
    method = None
    for cond in mine:  # the peers' own condition comes first: its rule decides for every condition
        sets = world_sets(load_results(cfg.results_dir, [e for _s, e, _t in derived[cond.name]]), settings)
        comp, ctrl, method = decide_sets(sets, method)
        plus_comp, plus_ctrl = plus_tables(sets, method)
        for base, c, k in (("sins", comp, ctrl), (PLUS, plus_comp, plus_ctrl)):
            if c.empty:
                continue
            rows += A.peer_rows(cond.name, cond.seed_name, base, c)
            s = control_summary(k)
            ctrl_rows.append({"condition": cond.name, "seed_condition": cond.seed_name, "base": base,
                              **{x: s[x] for x in CONTROL_COLUMNS[3:-1]},
                              "twin_differences": twin_differences(s, method), "method": method})
    return pd.DataFrame(rows, columns=A.PEER_COLUMNS), pd.DataFrame(ctrl_rows, columns=CONTROL_COLUMNS)


def _path(results_dir, name: str):
    from sins_cli.report.robustness import store_path

    return store_path(results_dir, name)


def write_peers(results_dir, rows: pd.DataFrame, ctrl: pd.DataFrame) -> None:
    for name, df in zip(FILES, (rows, ctrl)):
        write_table(pa.Table.from_pandas(df, preserve_index=False), _path(results_dir, name))


def clear_peers(results_dir) -> None:
    """A grid run without peers conditions leaves no earlier peers tables to be read as its own."""
    for name in FILES:
        _path(results_dir, name).unlink(missing_ok=True)


def read_peers(results_dir) -> tuple[pd.DataFrame, pd.DataFrame] | None:
    if not all(_path(results_dir, n).is_file() for n in FILES):
        return None
    rows, ctrl = (pq.read_table(_path(results_dir, n)).to_pandas() for n in FILES)
    return rows, ctrl


def peers_tables(results_dir) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame, pd.DataFrame] | None:
    """(rows, controls, per-comparison summary, per-pair counts) from the stored files, or None."""
    got = read_peers(results_dir)
    if got is None:
        return None
    rows, ctrl = got
    summary = A.peer_summary(rows)
    return rows, ctrl, summary, A.peer_counts(rows, summary, BETTER, WORSE)


def peers_section(doc: Document, results_dir, tables_dir) -> None:
    """The robustness report's section on SINS+ and SINS against the peers, from the stored files."""
    from sins_cli.report.results import write_csv

    got = peers_tables(results_dir)
    if got is None:
        return
    rows, ctrl, summary, counts = got
    seeds = list(dict.fromkeys(rows["seed_condition"]))
    doc.h(2, "SINS+ and SINS against the peers, on every root seed")
    doc.p(f"The peers report's comparisons (`sins run experiment=peers`) on {len(seeds)} root "
          f"seed{'s' if len(seeds) != 1 else ''}: the report's "
          "own (baseline) and each other seed of the grid, every one decided with the interval the baseline's rule "
          f"chose ({ctrl['method'].iloc[0] if len(ctrl) else 'none'}). A comparison is robust when its verdict "
          "(better, worse or no clear difference) is the baseline's on every seed (`docs/robustness.md`).")
    head = ["base against", "comparisons", *[f"{s}: better / worse" for s in seeds],
            "baseline's better: robust", "baseline's worse: robust"]
    table = []
    for base, peer in SHOWN:
        c = counts[(counts["base"] == base) & (counts["peer"] == peer)]
        if c.empty:
            continue
        c = c.iloc[0]
        cells = [f"{int(c.get(f'{s}_better', 0))} / {int(c.get(f'{s}_worse', 0))}" for s in seeds]
        table.append([f"{NAMES[base]} against {NAMES[peer]}", int(c["comparisons"]), *cells,
                      f"{int(c['robust_better'])} of {int(c['baseline_better'])}",
                      f"{int(c['robust_worse'])} of {int(c['baseline_worse'])}"])
    doc.table(head, table, right=set(range(1, len(head))))
    mine = rows[(rows["base"] == "sins_plus") & (rows["peer"] == "sins")]
    moved = mine[mine["verdict"].isin([BETTER, WORSE])][["world_set", "estimator"]].drop_duplicates()
    plus = summary[(summary["base"] == "sins_plus") & (summary["peer"] == "sins")].merge(moved)
    if len(plus):
        doc.p("SINS+ against SINS: every comparison that is better or worse on some seed, its verdict on the "
              "report's own seed, and the seeds that give another:")
        doc.table(["world set", "estimator", "baseline", "same on", "other seeds"],
                  [[r.world_set, r.estimator, r.baseline, f"{r.same} of {r.seeds}", r.other_verdicts or "none"]
                   for r in plus.itertuples()])
    pooled = []
    for base, g in ctrl.groupby("base", sort=False):
        d, n = int(g["twin_differences"].sum()), int(g["twin_total"].sum())
        if n:
            pooled.append(f"{NAMES.get(base, base)}'s twin {d} of {n} ({d / n:.1%})")
    failing = ctrl[ctrl["could_fail_passed"] < ctrl["could_fail"]]
    doc.p("The known-answer controls that can fail, and the twin's comparisons that report a difference with the "
          "deciding interval (chance alone: nominally 5%; a calibration, it decides nothing), per seed: "
          + "; ".join(f"{NAMES.get(r.base, r.base)} {r.seed_condition} {r.could_fail_passed} of {r.could_fail}, "
                      f"twin {r.twin_differences} of {r.twin_total}" for r in ctrl.itertuples()) + "."
          + (" Over all seeds: " + "; ".join(pooled) + "." if pooled else "")
          + (" Conditions whose controls did not all pass: "
             + ", ".join(sorted(set(failing["condition"]))) + "." if len(failing) else ""))
    write_csv(rows, tables_dir / "peers_comparisons.csv")
    write_csv(summary, tables_dir / "peers_summary.csv")
    write_csv(counts, tables_dir / "peers_counts.csv")
    write_csv(ctrl, tables_dir / "peers_controls.csv")
