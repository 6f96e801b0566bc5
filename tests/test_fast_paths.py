"""The fast paths of the claim tests give what the plain computations they replace give, bit for bit."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from sins_cli.analysis import intervals as I
from sins_cli.analysis import worlds as W


def _rows(seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    out = []
    for point in ("static15", "sins-mc10-ms5-ci4"):
        for seq, clutter in (("c15", 0.15), ("c50", 0.5)):
            for rep in range(4):
                for w in range(150):
                    out.append({"point": point, "sequence": seq, "replication": rep, "world_index": w,
                                "clutter": clutter, "steps": float(rng.integers(50, 1000)),
                                "solved": bool(rng.random() < 0.9)})
    return pd.DataFrame(out).sample(frac=1.0, random_state=seed).reset_index(drop=True)


def _pivot(df: pd.DataFrame, seqs, point: str, column: str) -> pd.DataFrame:
    """The matrix as a pivot table computes it."""
    rows = df[(df["point"] == point) & df["sequence"].isin(seqs)]
    values = rows[column].astype(float) * (100.0 if column == "solved" else 1.0)
    return rows.assign(v=values).pivot_table(index="replication", columns=["sequence", "world_index"], values="v",
                                             aggfunc="mean")


@pytest.mark.parametrize("column", ["steps", "solved"])
def test_world_matrix_is_the_pivot_table_and_a_kept_one_is_laid_out_as_a_fresh_one(column):
    df = _rows()
    seqs = ["c15", "c50"]
    first = W.world_matrix(df, seqs, "static15", column)
    again = W.world_matrix(df, seqs, "static15", column)
    assert first is not again
    ref = _pivot(df, seqs, "static15", column)
    assert np.array_equal(first.to_numpy(), ref.to_numpy()) and list(first.columns) == list(ref.columns)
    a, b = first.to_numpy(), again.to_numpy()
    assert a.tobytes() == b.tobytes() and a.flags["F_CONTIGUOUS"] == b.flags["F_CONTIGUOUS"]
    assert a.mean(axis=1).tobytes() == b.mean(axis=1).tobytes()
    x, y = W.aligned(first, W.world_matrix(df, seqs, "sins-mc10-ms5-ci4", column))
    xs, ys = first.loc[first.index, first.columns].to_numpy(float), x
    assert xs.tobytes() == ys.tobytes()


def test_sequence_of_and_points_are_the_groupby_answers():
    df = _rows(1)
    assert W.sequence_of(df, 0.15) == "c15" and W.sequence_of(df, 0.5) == "c50"
    with pytest.raises(W.NotRun):
        W.sequence_of(df, 0.3)
    assert W.point_names(df) == list(df["point"].unique())
    for p in ("static15", "sins-mc10-ms5-ci4"):
        assert np.array_equal(W.point_rows(df, p), np.flatnonzero(df["point"].to_numpy() == p))


def test_quantiles_are_scipy_stats_own():
    from scipy.stats import norm, t

    q = np.array([0.0, 1e-6, 0.025, 0.5, 0.975, 1 - 1e-6, 1.0, np.nan, -0.1, 1.1])
    assert I._norm_ppf(q).tobytes() == norm.ppf(q).tobytes()
    x = np.array([-np.inf, -3.0, -0.0, 0.0, 1.5, np.inf, np.nan])
    assert I._norm_cdf(x).tobytes() == norm.cdf(x).tobytes()
    for df_ in (1, 2, 9, 19, 100):
        assert I.t_quantile(df_) == float(t.ppf(0.975, df_))


def test_counts_are_those_of_add_at():
    idx = np.random.default_rng(3).integers(0, 7, size=(50, 7))
    ref = np.zeros((50, 7))
    np.add.at(ref, (np.repeat(np.arange(50), 7), idx.ravel()), 1.0)
    assert I._counts(idx, 7).tobytes() == (ref / 7).tobytes()
