"""The `sffaudit` command end to end, as a user runs it (real subprocesses, real files)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

EXE = [sys.executable, "-m", "sffaudit.cli"]
ENV = {**os.environ, "RERUN_ANALYTICS": "0", "MPLBACKEND": "Agg"}


def run(*args: str, cwd: Path | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*EXE, *args], capture_output=True, text=True, cwd=cwd, env=ENV, timeout=timeout
    )


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("rec") / "run.mcap"
    r = run(
        "record",
        "--policy",
        "autopilot",
        "--aggression",
        "low",
        "--seed",
        "2",
        "--steps",
        "600",
        "-o",
        str(out),
    )
    assert r.returncode == 0, r.stderr
    assert "600 steps" in r.stdout and "steps/s" in r.stdout
    return out


def test_info_lists_channels(recording: Path) -> None:
    r = run("info", "--format", "json", str(recording))
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["channels"]["/sim/state"]["messages"] == 600
    assert info["policy"] == "autopilot"


def test_record_refuses_to_overwrite_without_force(recording: Path) -> None:
    before = recording.read_bytes()
    r = run("record", "--steps", "10", "-o", str(recording))
    assert r.returncode == 2
    assert "--force" in r.stderr and str(recording) in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert recording.read_bytes() == before


def test_unknown_policy_is_a_one_line_error(tmp_path: Path) -> None:
    r = run("record", "--policy", "yolo", "--steps", "10", "-o", str(tmp_path / "x.mcap"))
    assert r.returncode == 2
    assert "yolo" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.mcap").exists()


@pytest.mark.parametrize("content", [b"", b"\x89MCAP0\r\n garbage", b"hello world" * 100])
def test_audit_of_a_bad_file_is_a_one_line_error(tmp_path: Path, content: bytes) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(content)
    r = run("audit", str(bad), "-o", str(tmp_path / "out"))
    assert r.returncode == 2, r.stderr
    assert "bad.mcap" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "Traceback" not in r.stderr


def test_audit_missing_file(tmp_path: Path) -> None:
    r = run("audit", str(tmp_path / "nope.mcap"))
    assert r.returncode == 2 and "nope.mcap" in r.stderr


def test_audit_json_summary_and_report_files(recording: Path, tmp_path: Path) -> None:
    out = tmp_path / "report"
    r = run("audit", str(recording), "-o", str(out), "--format", "json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    for name in (
        "arrivals",
        "accident_free_steps",
        "collisions",
        "at_fault_collisions",
        "red_light_violations",
    ):
        assert name in summary["metrics"]
    assert len(summary["identity"]["log_sha256"]) == 64
    for f in (
        "audit.parquet",
        "pairs.parquet",
        "events.json",
        "summary.json",
        "trace.md",
        "report.html",
        "run.rrd",
    ):
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f


def test_record_killed_with_sigkill_is_audited_up_to_its_last_chunk(tmp_path: Path) -> None:
    out = tmp_path / "killed.mcap"
    proc = subprocess.Popen(
        [*EXE, "record", "--policy", "autopilot", "--steps", "20000", "-o", str(out)],
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 120
    # Wait until a few chunks are on disk, then kill hard.
    while time.monotonic() < deadline and (not out.exists() or out.stat().st_size < 3_000_000):
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert out.stat().st_size >= 3_000_000
    r = run("audit", str(out), "-o", str(tmp_path / "rep"), "--format", "json", "--no-rrd")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["run"]["truncated"] is True
    assert 0 < summary["run"]["steps_audited"] < 20000
    assert summary["run"]["recovered_steps"] == summary["run"]["steps_audited"]


def test_record_interrupted_with_ctrl_c_closes_the_file(tmp_path: Path) -> None:
    out = tmp_path / "intr.mcap"
    proc = subprocess.Popen(
        [*EXE, "record", "--steps", "20000", "-o", str(out)],
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        # SIGINT back to its default in the child: a runner started as a background job
        # ignores SIGINT, and Python then installs no KeyboardInterrupt handler
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and (not out.exists() or out.stat().st_size < 1_000_000):
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    r = run("info", "--format", "json", str(out))
    info = json.loads(r.stdout)
    assert info["complete"] is True and info["interrupted"] is True
