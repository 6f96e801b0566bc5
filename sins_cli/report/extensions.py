"""The report beyond the paper: ``<reports_dir>/beyond/report.md`` (and ``report.html``), its figures
and ``summary.json``.

It reads only the Parquet results of the ``beyond_*`` experiments (``sins_cli.run.store``),
the static-best search and the timing that the beyond stages saved beside them
(``results/beyond/meta.json``), and the world seeds in the rows (to redraw example worlds).
Every comparison is a paired bootstrap over replications (within a replication all systems
see the same worlds), seeded per comparison, of the difference of the per-replication
estimates A - B (``sins_cli.analysis.replications``); its verdict
(``sins_cli.analysis.verdicts.direction_verdict``) is "better" when the whole 95% CI lies on
the favourable side of 0 (more worlds solved, fewer steps, fewer collisions, a path ratio
nearer 1), "worse" when it lies wholly on the other side, "no clear difference" otherwise
(and "n/a" with fewer than 2 replications). Sections: ``extensions_sections``.
"""

from __future__ import annotations

import json
from pathlib import Path

from sins_cli.model.files import write_text
from sins_cli.analysis.bootstrap import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, FEW_REPLICATIONS
from sins_cli.report.document import Document, prose
from sins_cli.report.extensions_sections import (section_ablations, section_shortest, section_static_best,
                                                 section_transfer, section_unseen)
from sins_cli.report.extensions_tables import load


def build_report(results_dir, reports_dir, meta: dict | None = None) -> Path:
    """Write <reports_dir>/beyond/report.md and .html (+ PNG figures, summary.json); returns the Markdown's path."""
    results_dir = Path(results_dir)
    if meta is None:
        path = results_dir / "beyond" / "meta.json"
        meta = json.loads(path.read_text()) if path.is_file() else {}
    boot = meta.get("bootstrap") or {"resamples": BOOTSTRAP_RESAMPLES, "seed": BOOTSTRAP_SEED}
    outdir = Path(reports_dir) / "beyond"
    outdir.mkdir(parents=True, exist_ok=True)
    data = load(results_dir)
    main = data.get("beyond_main")
    reps = int(main["replication"].nunique()) if main is not None else 0
    worlds = int(main.groupby(["sequence", "replication"]).size().max() / main["point"].nunique()) \
        if main is not None else 0
    summary: dict = {"replications": reps, "worlds_per_sequence": worlds}
    doc = Document("Beyond the paper")
    doc.p(prose("beyond_intro", replications=reps, worlds=worlds, resamples=boot["resamples"], seed=boot["seed"]))
    if 0 < reps < FEW_REPLICATIONS:
        doc.p(prose("few_replications", replications=reps, few=FEW_REPLICATIONS))
    section_shortest(doc, results_dir, data, meta, outdir, summary)
    section_static_best(doc, data, meta, boot, outdir, summary)
    section_transfer(doc, data, meta, boot, outdir, summary)
    section_ablations(doc, data, meta, boot, outdir, summary)
    section_unseen(doc, data, meta, boot, outdir, summary)
    path = doc.write(outdir)
    write_text(outdir / "summary.json", json.dumps(summary, indent=1, sort_keys=True, default=float) + "\n")
    return path
