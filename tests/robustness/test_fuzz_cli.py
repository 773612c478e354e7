"""The CLI on damaged files: exit code 2, one line on stderr naming the file, no traceback, and
an existing report folder keeps every file it had."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

from ._support import PYTHON, ROOT, log_bytes, log_records, relink_log


def _damaged_logs() -> dict[str, bytes]:
    data = log_bytes()
    chunk = next(r for r in log_records() if r.opcode == 0x06)
    flipped = bytearray(data)
    flipped[chunk.offset + 80] ^= 0x10  # inside the first chunk's zstd data
    return {
        "flipped.mcap": bytes(flipped),
        "cut.mcap": data[:100],
        "badtown.mcap": relink_log(data, town=b'{"format": "sffaudit.roadmap/1", "lanes": 5}'),
    }


def test_cli_fails_cleanly_and_keeps_existing_output(tmp_path: Path) -> None:
    logs = _damaged_logs()
    for name, data in logs.items():
        (tmp_path / name).write_bytes(data)
    out = tmp_path / "report"
    out.mkdir()
    kept = {"summary.json": b'{"old": true}\n', "notes.txt": b"mine\n"}
    for name, data in kept.items():
        (out / name).write_bytes(data)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    jobs = {}
    # info reads the summary only, so a flipped chunk or a bad town.json is fine for it
    plan = (("audit", "flipped.mcap"), ("audit", "badtown.mcap"), ("info", "cut.mcap"))
    for cmd, name in plan:
        extra = ["-o", str(out)] if cmd == "audit" else []
        jobs[(cmd, name)] = [PYTHON, "-m", "sffaudit.cli", cmd, str(tmp_path / name), *extra]
    procs = {
        k: subprocess.Popen(
            cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
        for k, cmd in jobs.items()
    }
    for (cmd, name), proc in procs.items():
        stdout, stderr = proc.communicate(timeout=120)
        err = stderr.decode().strip()
        assert proc.returncode == 2, (cmd, name, proc.returncode, err)
        assert len(err.splitlines()) == 1, (cmd, name, err)
        assert err.startswith("sffaudit: error: ") and str(tmp_path / name) in err, err
        assert "Traceback" not in err and not stdout.strip(), (cmd, name)
    assert sorted(p.name for p in out.iterdir()) == sorted(kept)
    for name, data in kept.items():
        assert (out / name).read_bytes() == data
