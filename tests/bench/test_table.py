"""`sffaudit bench table` at small size: shape of the table, every cell from audited logs,
resumability, and the Ray backend on a real local cluster giving the same rows."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import ray  # a dev dependency: the Ray backend is tested, never skipped

import sffaudit.record
from sffaudit.bench.table import execute, make_units, run_table
from sffaudit.log import read
from sffaudit.log.names import LEVELS, POLICIES


@pytest.fixture(scope="module")
def quick_table(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("bench")
    run_table(iterations=3, steps=1000, workers=2, out_dir=out)
    return out


def test_quick_table_shape_and_provenance(quick_table: Path) -> None:
    runs = pd.read_parquet(quick_table / "runs.parquet")
    assert len(runs) == 3 * 4 * 4
    assert set(runs["policy"]) == set(POLICIES) and set(runs["level"]) == set(LEVELS)
    # Paired design: iteration i has one seed for every policy and level.
    assert runs.groupby("iteration")["seed"].nunique().eq(1).all()
    table = pd.read_csv(quick_table / "table.csv")
    assert len(table) == 16
    for col in (
        "arrivals_mean",
        "accident_free_steps_mean",
        "paper_arrivals",
        "paper_accident_free_steps",
    ):
        assert col in table.columns, col
    text = (quick_table / "table.md").read_text()
    assert "accident" in text.lower() and "SFF" in text.upper()
    # Every cell comes from an audited log: each run's log exists, hashes to the recorded
    # SHA-256, and its audit summary holds the metrics the table averages.
    for row in runs.itertuples():
        log_path = quick_table / "runs" / row.log
        assert read(log_path).sha256 == row.log_sha256
        summary = json.loads(
            (quick_table / "runs" / f"{Path(row.log).stem}.summary.json").read_text()
        )
        assert summary["accident_free_steps"] == row.accident_free_steps
        assert 0 <= row.accident_free_steps <= 1000
    # The survival statistics' definition holds on real runs: a run with an ego collision ended
    # on it (accident-free steps = the steps before its step), every other run is censored at
    # the full run length.
    hit = runs["collisions"] > 0
    assert (runs.loc[~hit, "accident_free_steps"] == runs.loc[~hit, "steps"]).all()
    assert (runs.loc[hit, "accident_free_steps"] == runs.loc[hit, "steps_recorded"] - 1).all()
    means = runs.groupby(["policy", "level"])["arrivals"].mean()
    for r in table.itertuples():
        assert r.arrivals_mean == pytest.approx(means[(r.policy, r.level)])


def test_rerun_resumes_without_redoing(
    quick_table: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    runs = quick_table / "runs"
    files = sorted([*runs.glob("*.summary.json"), *runs.glob("*.mcap")])
    before = {p: p.stat().st_mtime_ns for p in files}
    recorded: list[Path] = []

    def counting_record_run(path: Path, **kw: object) -> object:
        recorded.append(Path(path))
        raise AssertionError("a finished unit was recorded again")

    # One in-process worker, so the patched recorder is the one every unit would call.
    monkeypatch.setattr(sffaudit.record, "record_run", counting_record_run)
    run_table(iterations=3, steps=1000, workers=1, out_dir=quick_table)
    assert recorded == []  # no unit redone
    assert {p: p.stat().st_mtime_ns for p in files} == before
    assert len(pd.read_parquet(quick_table / "runs.parquet")) == 3 * 4 * 4


def test_interrupted_bench_resumes_and_keeps_finished_runs(tmp_path: Path) -> None:
    args = [
        sys.executable,
        "-m",
        "sffaudit.cli",
        "bench",
        "table",
        "--iterations",
        "2",
        "--steps",
        "400",
        "--policies",
        "autopilot",
        "--levels",
        "no,high",
        "--workers",
        "1",
        "-o",
        str(tmp_path),
    ]
    proc = subprocess.Popen(
        args,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env={**os.environ, "RERUN_ANALYTICS": "0"},
    )
    runs = tmp_path / "runs"
    deadline = time.monotonic() + 600  # a cold numba cache compiles the kernels first
    while time.monotonic() < deadline and len(list(runs.glob("*.summary.json"))) < 1:
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    done = {p: p.read_bytes() for p in runs.glob("*.summary.json")}
    assert 1 <= len(done) < 4
    r = subprocess.run(
        args,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "RERUN_ANALYTICS": "0"},
    )
    assert r.returncode == 0, r.stderr
    for p, content in done.items():
        assert p.read_bytes() == content  # finished runs untouched
    assert len(list(runs.glob("*.summary.json"))) == 4
    assert not list(runs.glob("*.partial"))  # a half-written run was redone, not trusted
    assert len(pd.read_parquet(tmp_path / "runs.parquet")) == 4


def test_ray_backend_on_a_real_local_cluster_matches_local(tmp_path: Path) -> None:
    kw = dict(steps=300, policies=["autopilot", "none"], levels=["high"])
    local = execute(make_units(2, runs_dir=tmp_path / "local", **kw), backend="local", workers=2)
    remote = execute(make_units(2, runs_dir=tmp_path / "ray", **kw), backend="ray", workers=2)
    assert not ray.is_initialized()  # the cluster the backend started is shut down again
    # run-time provenance differs between any two executions; everything else is the run's
    strip = ("runs_dir", "record_s", "audit_s", "started_unix_s", "ended_unix_s", "wall_s",
             "cpu_s")  # fmt: skip
    for a, b in zip(local, remote, strict=True):
        assert {k: v for k, v in a.items() if k not in strip} == {
            k: v for k, v in b.items() if k not in strip
        }
