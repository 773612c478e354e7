"""Fixtures for the report tests: synthetic audit results (real RunLog/AuditResult types) and
rerun analytics switched off for every test."""

from __future__ import annotations

import pytest

from sffaudit.report.synthetic import synthetic_result


@pytest.fixture(scope="session", autouse=True)
def _no_rerun_analytics():
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("RERUN_ANALYTICS", "0")
        mp.setenv("RERUN_TELEMETRY_ENDPOINT", "")
        yield


@pytest.fixture(scope="session")
def result():
    """400 steps x 12 actors, complete log."""
    return synthetic_result(n_steps=400, n_actors=12, seed=3)


@pytest.fixture(scope="session")
def truncated_result():
    """A truncated log: 300 steps recovered of 600 planned."""
    return synthetic_result(n_steps=300, n_actors=6, seed=4, truncated=True)


@pytest.fixture(scope="session")
def report_dir(result, tmp_path_factory):
    """One full report written once for the read-only checks."""
    from sffaudit.report import write_report

    out = tmp_path_factory.mktemp("report")
    paths = write_report(result, out)
    return out, paths
