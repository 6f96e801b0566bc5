"""A single run's estimators: a table that fits an 80-column terminal, or CSV / JSON for scripts."""

from __future__ import annotations

import io
import json

import numpy as np
import pandas as pd
from typer.testing import CliRunner

from sins_cli.analysis.estimators import ESTIMATORS, final_table
from sins_cli.cli import app
from sins_cli.run.store import read_metrics

RUN = ["run", "experiment=single", "worlds=2", "replications=1", "max_steps=200", "executor=serial"]


def _run(tmp_path, *extra, replications=1):
    args = [*RUN[:3], f"replications={replications}", *RUN[4:], f"results_dir={tmp_path / 'results'}",
            f"reports_dir={tmp_path / 'reports'}", *extra]
    res = CliRunner().invoke(app, args, env={"COLUMNS": "80"})
    assert res.exit_code == 0, (res.output, res.exception)
    return res, final_table(read_metrics(tmp_path / "results", "single"))


def test_the_table_fits_80_columns_with_its_names_whole(tmp_path):
    for replications in (1, 2):  # two add each estimator's confidence interval
        res, table = _run(tmp_path, "quiet=true", "overwrite=true", replications=replications)
        lines = res.stdout.splitlines()
        assert lines and all(len(line) <= 80 for line in lines), "\n".join(lines)
        for name in (*ESTIMATORS, "replications", "estimator", table["system"][0], table["sequence"][0]):
            assert any(name in line.split() or f" {name} " in line for line in lines), name
        assert "single" in res.stdout and "plan:" not in res.stdout  # log lines stay on stderr


def test_csv_and_json_hold_the_tables_values(tmp_path):
    res, table = _run(tmp_path, "--format", "csv", "quiet=false", replications=2)
    assert "plan:" in res.stderr and "plan:" not in res.stdout
    got = pd.read_csv(io.StringIO(res.stdout))
    assert got["experiment"].tolist() == ["single"]
    pd.testing.assert_frame_equal(got.drop(columns="experiment"), table, check_dtype=False)
    res, table = _run(tmp_path, "--format", "json", "quiet=true", replications=2)
    records = json.loads(res.stdout)
    assert len(records) == 1 and records[0]["experiment"] == "single"
    for col in table.columns:
        want = table[col][0]
        if isinstance(want, str):
            assert records[0][col] == want, col
        else:
            assert np.isclose(records[0][col], want, rtol=0, atol=0), col
