"""A task's files, encoded where the task ran: the bytes of its metrics file, its trace and its case library.

A worker that ran a task turns its rows, trace and library into the Parquet bytes the results store
writes, with each file's row count and sha256, so the process that writes them (``run.stages``) only
puts bytes on the disk and records them: the encoding is spread over the workers, and what travels back
is compact. Nothing here touches a file, so a worker on another machine (dask) encodes as well (D89).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sins_cli.run import store
from sins_cli.run.tables import columns_table, parquet_bytes  # noqa: F401  (columns_table: the rows' table)

# the trace file's columns after (point, replication, world_index, step): a trace's first six
TRACE_NAMES = ("x", "y", "obstacle_gain", "goal_gain", "noise_gain", "noise_persistence")


@dataclass
class EncodedFile:
    rel: str      # its path relative to results_dir
    data: bytes   # what is written there
    rows: int
    sha256: str

    def record(self) -> dict:
        """What a manifest entry records of it (``store.file_record``)."""
        return {"file": self.rel, "rows": self.rows, "sha256": self.sha256}


def _encoded(rel: str, table, rows: int) -> EncodedFile:
    data = parquet_bytes(table)
    return EncodedFile(rel, data, int(rows), store.digest(data))


def encode_files(task, result, provenance: dict) -> dict:
    """kind -> EncodedFile of every file the task writes: its case library (``cases``, when it has one and
    saves it), its trace (``trace``) and its rows (``metrics``, last: its file marks the task done)."""
    import pandas as pd

    from sins_cli.model.library import library_of_arrays, library_table

    out = {}
    if result.library is not None and task.settings["sins"]["save_cases"]:
        table = library_table(library_of_arrays(result.library),
                              {"task": task.task_id, "config_hash": task.config_hash})
        out["cases"] = _encoded(f"cases/experiment={task.experiment}/{task.task_id}.parquet", table, table.num_rows)
    if result.traces:
        arrays = [arr for _, arr in sorted(result.traces.items())]
        stacked = np.concatenate(arrays)
        tr = pd.DataFrame({"point": task.point, "replication": task.replication,
                           "world_index": np.concatenate([np.full(arr.shape[0], index, dtype=np.int64)
                                                          for index, arr in sorted(result.traces.items())]),
                           "step": np.concatenate([np.arange(arr.shape[0]) for arr in arrays]),
                           **{name: stacked[:, k] for k, name in enumerate(TRACE_NAMES)}})
        table = store.rows_table(tr, {"kind": "trace", "task": task.task_id, "config_hash": task.config_hash})
        out["trace"] = _encoded(f"traces/experiment={task.experiment}/{task.file}", table, len(tr))
    meta = {"task": task.task_id, "config_hash": task.config_hash, "settings": task.settings,
            "segments": task.segments, "provenance": provenance}
    rows = result.table
    table = store.rows_table(rows, meta) if isinstance(rows, pd.DataFrame) else store.with_metadata(rows, meta)
    out["metrics"] = _encoded(f"metrics/experiment={task.experiment}/{task.file}", table, table.num_rows)
    return out
