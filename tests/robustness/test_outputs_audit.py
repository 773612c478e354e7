"""The audit's report folder is published whole: a kill (SIGKILL or SIGINT) at every write of an
audit over an existing report leaves the old report or the new one, whole (file hashes); the
input and unrelated files survive; a report that would replace its input is refused; a full disk
is one line with nothing left; a log without steps is refused, not audited as valid zeros.

Known gap: rerun-sdk's file sink (`RecordingStream.save`) blocks for ever when a write fails
(seen with ENOSPC on a 200 KB tmpfs), so a full disk met while writing run.rrd hangs the audit;
the fix belongs in `sffaudit.viz.rerun_export.write_rrd` (build the recording in memory,
`memory_recording()`, and write its bytes with `sffaudit.atomic.write_bytes`)."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
from pathlib import Path

import pytest

from tests.robustness._support import PYTHON, ROOT, write_log
from tests.robustness.test_outputs_record import small_disk

ENV = {**os.environ, "RERUN_ANALYTICS": "0", "PYTHONPATH": str(ROOT)}


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _audit(*args: str, **kw: object) -> subprocess.CompletedProcess:
    return subprocess.run(
        [PYTHON, "-m", "sffaudit.cli", "audit", *args],
        capture_output=True, text=True, timeout=900, env=ENV, **kw,
    )


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from sffaudit.record import record_run

    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    record_run(path, seed=3, steps=120, n_npcs=8)
    return path


def test_kill_at_every_write_leaves_old_or_new_report_whole(tmp_path: Path) -> None:
    r = subprocess.run(
        [PYTHON, "-m", "tests.robustness._outputs_kill", str(tmp_path)],
        capture_output=True, text=True, timeout=1800, env=ENV, cwd=ROOT,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    found = json.loads(r.stdout.splitlines()[-1])
    outcomes = found["outcomes"]
    assert found["points"] >= 20  # every file's create, fsync, rename; the swap; the clean-up
    assert len(outcomes) == 2 * found["points"]
    bad = [o for o in outcomes if o["state"] not in ("old", "new") or not o["healed"]]
    assert bad == [], bad
    for o in outcomes:
        if o["sig"] == "SIGINT":
            assert o["code"] in (130, 0) and o["left"] == [], o  # Ctrl-C cleans up after itself
        else:
            assert o["code"] == -9, o
    # Both outcomes occur: kills before the swap keep the old report, after it the new one.
    assert {o["state"] for o in outcomes} == {"old", "new"}


def test_audit_keeps_input_and_unrelated_files_and_drops_stale_ones(
    recording: Path, tmp_path: Path
) -> None:
    out = tmp_path / "rep"
    out.mkdir()
    log = out / "input.mcap"
    log.write_bytes(recording.read_bytes())
    (out / "notes.txt").write_text("mine\n")
    (out / "run.rrd").write_bytes(b"an older audit's recording")
    (out / ".pairs.0123456789ab.tmp.parquet").write_bytes(b"left by a killed writer")
    before = _sha(log)
    r = _audit(str(log), "-o", str(out))
    assert r.returncode == 0, r.stderr
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(
        ["input.mcap", "notes.txt", "audit.parquet", "pairs.parquet", "events.json",
         "summary.json", "trace.md", "report.html", "run.rrd"]
    ), names
    assert _sha(log) == before and (out / "notes.txt").read_text() == "mine\n"
    assert (out / "run.rrd").read_bytes() != b"an older audit's recording"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["identity"]["log_sha256"] == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging, no lock


def test_report_that_would_replace_its_input_is_refused(recording: Path, tmp_path: Path) -> None:
    out = tmp_path / "rep"
    out.mkdir()
    log = out / "run.rrd"  # an MCAP log named like a report file
    log.write_bytes(recording.read_bytes())
    r = _audit(str(log), "-o", str(out))
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "would replace the input" in r.stderr
    assert _sha(log) == _sha(recording) and os.listdir(out) == ["run.rrd"]


def test_report_folder_that_is_the_current_folder_is_refused(
    recording: Path, tmp_path: Path
) -> None:
    r = _audit(str(recording), "-o", ".", cwd=tmp_path)
    assert r.returncode == 2 and "current folder" in r.stderr and r.stderr.count("\n") == 1


def test_full_disk_audit_is_one_line_and_leaves_nothing(recording: Path, tmp_path: Path) -> None:
    # --no-rrd: rerun-sdk 0.41's `save` sink hangs when its file write fails (ENOSPC), so the
    # full disk is met here by report.html; see the note in the module docstring.
    with small_disk(tmp_path, 80) as (disk, kw):
        r = _audit(str(recording), "-o", str(disk / "rep"), "--no-rrd", **kw)
        assert r.returncode == 2, r.stderr
        assert r.stderr.count("\n") == 1 and "cannot write" in r.stderr, r.stderr
        assert os.listdir(disk) == [], os.listdir(disk)


def test_log_without_steps_is_not_audited_as_valid_zeros(tmp_path: Path) -> None:
    log = write_log(tmp_path / "empty.mcap", n_steps=0)
    r = _audit(str(log), "-o", str(tmp_path / "rep"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "no recorded step" in r.stderr and str(log) in r.stderr
    assert not (tmp_path / "rep").exists()
