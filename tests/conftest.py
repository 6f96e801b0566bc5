"""Shared fixtures: small configs composed the way the CLI composes them (helpers in tests/helpers.py)."""

import pytest

# shrink any experiment to a quick one
SMALL = ["worlds=6", "replications=2", "executor=serial", "quiet=true"]


@pytest.fixture
def small_overrides(tmp_path):
    return SMALL + [f"results_dir={tmp_path / 'results'}", f"reports_dir={tmp_path / 'reports'}"]
