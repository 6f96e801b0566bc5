"""Optimisations keep results identical: the metric columns of a small seeded grid
equal the stored regression reference (tests/data/reference_metrics.csv, produced by
tests/make_reference.py before the kernels were optimised)."""

import pandas as pd
import pytest

from make_reference import PATH, reference_frame


@pytest.mark.parametrize("retrieval", ["incremental", "exhaustive"])
def test_metric_columns_equal_the_stored_reference(retrieval):
    expected = pd.read_csv(PATH)
    got = reference_frame([f"sins.retrieval={retrieval}"])
    assert list(got.columns) == list(expected.columns)
    assert len(got) == len(expected)
    for col in expected.columns:
        if got[col].dtype.kind == "f":
            assert (got[col].to_numpy() == expected[col].to_numpy()).all(), col
        else:
            assert (got[col].astype(str).to_numpy() == expected[col].astype(str).to_numpy()).all(), col
