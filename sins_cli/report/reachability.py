"""The paper report's section "Is there a reading under which the paper comes back?" (D149).

Drawn from ``results_dir/reachability/*.parquet`` alone (``sins reachability`` writes them): the readings the
search ran and their distances from the paper's SINS cells, the winner's cells, and set 1's claims under the
winner beside the defaults', the winner labelled as fitted to the paper's SINS rows. Without those files the
section says how to compute them and shows no number. Every sentence is counted from the tables it writes.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from sins_cli.analysis import reachability as RA
from sins_cli.report.document import Document
from sins_cli.report.results import write_csv

HEADING = "Is there a reading under which the paper comes back?"
STORE = "reachability"
FILES = ("search", "cells", "claims")
SHOWN = 8  # the readings of lowest distance shown in the report (every one is in the table)


def read_reachability(results_dir) -> dict | None:
    root = Path(results_dir) / STORE
    if not all((root / f"{n}.parquet").is_file() for n in FILES):
        return None
    return {n: pd.read_parquet(root / f"{n}.parquet") for n in FILES}


def reachability_section(doc: Document, results_dir, tables: Path) -> bool:
    """The section; True when the search's results were there."""
    doc.h(2, HEADING)
    got = read_reachability(results_dir)
    for n in FILES:
        (tables / f"reachability_{n}.csv").unlink(missing_ok=True)
    if got is None:
        doc.p("Not computed for these results: `sins reachability` searches the readings of what the paper leaves "
              "open, in combination, for the one whose SINS rows come closest to the paper's (D149's protocol).")
        return False
    search, cells, claims = got["search"], got["cells"], got["claims"]
    for n, df in got.items():
        write_csv(df, tables / f"reachability_{n}.csv")
    base = search[search["draw"] == 0].iloc[0]
    best = search[search["winner"]].iloc[0]
    back = bool(best["paper_back"])
    drawn = len(search) - 1
    doc.p(f"The search (D149) ran the defaults and {drawn} readings drawn from {RA.space_size():,} (every setting of "
          f"the space at once), SINS alone at set 1's point on calibration worlds of their own stream ({RA.STREAM}), and measured "
          "each one's distance from the paper's SINS cells of Tables 2-3 (the mean |log(ours / paper)| over ten "
          f"cells). The defaults' distance is {base['distance']:.3f}; the lowest, draw {int(best['draw'])} "
          f"({best['changes']}), is {best['distance']:.3f}. "
          + (f"By D149's rule the paper comes back: the defaults' distance exceeds the winner's by more than "
             f"the larger of their replications' ranges ({max(best['spread'], base['spread']):.3f})."
             if back else
             f"By D149's rule the paper does not come back: the defaults' distance exceeds the winner's by "
             f"{base['distance'] - best['distance']:.3f}, not more than the larger of their replications' ranges "
             f"({max(best['spread'], base['spread']):.3f})."))
    ranked = search.sort_values(["distance", "n_changes", "draw"], kind="stable").head(SHOWN)
    doc.table(["draw", "distance", "replications' range", "changes from the defaults"],
              [[int(r.draw), f"{r.distance:.3f}", f"{r.spread:.3f}", r.changes] for r in ranked.itertuples()],
              right={0, 1, 2})
    mine = cells[cells["draw"] == int(best["draw"])].set_index(["clutter", "estimator"])
    theirs = cells[cells["draw"] == 0].set_index(["clutter", "estimator"])
    doc.table(["clutter", "estimator", "paper", "defaults (ours / paper)", f"winner, {RA.FITTED} (ours / paper)"],
              [[f"{c:.0%}", e, f"{r.paper:g}", f"{theirs.loc[(c, e), 'ratio']:.2f}", f"{r.ratio:.2f}"]
               for (c, e), r in mine.iterrows()], right={2, 3, 4})
    changed = claims[claims["default_verdict"] != claims["fitted_verdict"]]
    doc.p(f"Set 1's claims on the report's worlds with the winner's SINS ({RA.FITTED}; the static and random rows "
          f"are the report's own): {len(changed)} of {len(claims)} take another verdict than under the defaults"
          + (f" ({', '.join(f'{r.claim} {r.default_verdict} -> {r.fitted_verdict}' for r in changed.itertuples())})."
             if len(changed) else ".") + " The winner is never a default (`tables/reachability_claims.csv`).")
    doc.table(["claim", "defaults", RA.FITTED], [[r.claim, r.default_verdict, r.fitted_verdict]
                                                 for r in claims.itertuples()])
    return True
