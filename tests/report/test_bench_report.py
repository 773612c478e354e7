"""Benchmark functions (pytest-benchmark; disabled by default, so they run once as smoke tests)."""

from __future__ import annotations

from sffaudit.report import write_report
from sffaudit.viz.rerun_export import write_rrd


def test_bench_write_rrd(benchmark, result, tmp_path):
    path = benchmark(write_rrd, result, tmp_path / "run.rrd")
    assert path.stat().st_size > 0


def test_bench_write_report(benchmark, result, tmp_path):
    paths = benchmark(write_report, result, tmp_path)
    assert paths["report.html"].stat().st_size > 0
