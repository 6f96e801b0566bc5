"""Result rows as Arrow tables, as the results store writes them: ``pa.Table.from_pandas``'s table (pandas'
metadata included) made quickly, the project's metadata under the schema key ``sins``, and the Parquet bytes.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

if TYPE_CHECKING:  # pandas is imported where it is used: a run with nothing to do needs none
    import pandas as pd

PARTITION_COLUMNS = ("experiment", "system")


# the schema (with pandas' metadata) ``pa.Table.from_pandas`` gives a frame of these columns and dtypes
SCHEMAS: dict = {}


def pandas_table(rows: pd.DataFrame) -> pa.Table:
    return pa.Table.from_pandas(rows.drop(columns=[c for c in PARTITION_COLUMNS if c in rows.columns]),
                                preserve_index=False)


def rows_table(rows: pd.DataFrame, metadata: dict) -> pa.Table:
    """A result frame as an Arrow table (``pa.Table.from_pandas``, no index) with ``metadata``
    under the schema key ``sins``. The first frame of each column layout goes through pandas;
    the next ones reuse its schema and convert column by column (the same table, much faster)."""
    import pandas as pd

    key = tuple((str(c), str(t)) for c, t in rows.dtypes.items() if c not in PARTITION_COLUMNS)
    schema = SCHEMAS.get(key)
    if schema is None or not isinstance(rows.index, pd.RangeIndex):
        table = pandas_table(rows)
        SCHEMAS.setdefault(key, table.schema)
    else:
        table = pa.Table.from_arrays([pa.array(rows[f.name].to_numpy(), type=f.type, from_pandas=True) for f in schema],
                                     schema=schema)
    return with_metadata(table, metadata)


def with_metadata(table: pa.Table, metadata: dict) -> pa.Table:
    """``table`` with ``metadata`` under the schema key ``sins`` (as ``rows_table`` adds it)."""
    md = dict(table.schema.metadata or {})
    md[b"sins"] = json.dumps(metadata, sort_keys=True, default=str).encode()
    return table.replace_schema_metadata(md)


def _layout(value) -> str:
    """What decides a column's Arrow type: a numpy array's dtype, else the Python type of a scalar or list."""
    if isinstance(value, np.ndarray):
        return str(value.dtype)
    if isinstance(value, list):
        return "list:" + (type(value[0]).__name__ if value else "")
    return type(value).__name__


def columns_table(columns: dict, n: int) -> pa.Table:
    """``n`` rows given as columns in order (numpy arrays, lists, or scalars repeated in every row) as
    the Arrow table ``pa.Table.from_pandas(pd.DataFrame(columns), preserve_index=False)`` gives, pandas'
    metadata included, without building the frame: the first of each layout goes through pandas, the
    next reuse its schema and convert column by column (``rows_table``'s fast path)."""
    import pandas as pd

    key = ("columns", *((str(c), _layout(v)) for c, v in columns.items()))
    schema = SCHEMAS.get(key)
    if schema is None:
        table = pandas_table(pd.DataFrame({c: (v if isinstance(v, (np.ndarray, list)) else [v] * n)
                                            for c, v in columns.items()}))
        SCHEMAS.setdefault(key, table.schema)
        return table
    arrays = []
    for f in schema:
        v = columns[f.name]
        if not isinstance(v, (np.ndarray, list)):
            v = np.full(n, v) if isinstance(v, (int, float, np.integer, np.floating)) else [v] * n
        arrays.append(pa.array(v, type=f.type, from_pandas=True))
    return pa.Table.from_arrays(arrays, schema=schema)


def parquet_bytes(table: pa.Table) -> bytes:
    """The bytes ``pq.write_table(table, path)`` writes."""
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return sink.getvalue().to_pybytes()
