"""`record` owns its output: Ctrl-C or SIGKILL at every write of the close, Ctrl-C inside a step,
two writers of one path, and a full disk (a real small tmpfs when this test may mount one, else a
real RLIMIT_FSIZE refusal). Real `sffaudit record` processes and real signals throughout: the
signal is sent by the recording process to itself at the chosen write (`McapWriter._write` or
`add_message` wrapped to count), so the moment is exact and the run short."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from sffaudit.errors import OutputError
from sffaudit.log import read
from sffaudit.log.writer import RunWriter
from tests.robustness._support import PYTHON, ROOT, road_map, run_meta, small_disk

STEPS = 200
ENV = {**os.environ, "RERUN_ANALYTICS": "0", "PYTHONPATH": str(ROOT)}

# A `sffaudit record` whose process signals itself at the AT-th call of a McapWriter method.
TRIP = """
import os, signal, sys
from sffaudit.log import mcap_fast, writer
from sffaudit.cli import main
method, at, sig, times, out, steps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), \\
    int(sys.argv[4]), sys.argv[5], sys.argv[6]
state = {"n": 0, "closing": method != "_write"}
def during_close(close):
    def inner(self, *a, **k):
        state["closing"] = True
        return close(self, *a, **k)
    return inner
writer.RunWriter.close = during_close(writer.RunWriter.close)
original = getattr(mcap_fast.McapWriter, method)
def tripped(self, *a, **k):
    if state["closing"]:
        state["n"] += 1
        if state["n"] == at:
            for _ in range(times):
                os.kill(os.getpid(), sig)
    return original(self, *a, **k)
setattr(mcap_fast.McapWriter, method, tripped)
# classic: the message counts below were chosen in that town (in the calibrated town the trips
# at messages 172 and 371 also exit 130: 6 of 6 tries on the final code of stop 26)
main(["record", "-o", out, "--steps", steps, "--npcs", "8", "--town", "classic", "--force"])
"""


def _record(*args: str, **kw: object) -> subprocess.CompletedProcess:
    return subprocess.run(
        [PYTHON, "-c", TRIP, *args], capture_output=True, text=True, timeout=600, env=ENV, **kw
    )


def _consistent(path: Path) -> tuple[int, dict | None]:
    """Steps in the file, and its run_end; asserts state rows == decisions == run_end's count."""
    log = read(path)
    n = log.states.n_steps
    assert len(log.decisions) == n, (len(log.decisions), n)
    if log.end is not None:
        assert log.end["steps_written"] == n, (log.end, n)
    return n, log.end


def _count_close_writes(tmp_path: Path) -> int:
    """How many `_write` calls the close of a STEPS-step recording makes (counted, no signal)."""
    probe = TRIP.replace(
        "main([", "import atexit; atexit.register(lambda: print('N', state['n']))\nmain(["
    )
    r = subprocess.run(
        [PYTHON, "-c", probe, "_write", "0", "10", "0", str(tmp_path / "c.mcap"), str(STEPS)],
        capture_output=True, text=True, timeout=600, env=ENV,
    )
    assert r.returncode == 0, r.stderr
    return int(r.stdout.split("N ")[-1])


def test_ctrl_c_or_kill_at_every_write_of_the_close(tmp_path: Path) -> None:
    """Each write of the close (last chunk, run_end, data end, summary, footer): SIGINT gives a
    complete file (the close holds it back) and says so; SIGKILL leaves a prefix whose run_end,
    when present, counts exactly the steps the file holds."""
    writes = _count_close_writes(tmp_path)
    assert writes >= 4  # last chunk, run_end, data end, summary ... (the count is the file's)
    for at in range(1, writes + 1):
        out = tmp_path / f"int{at}.mcap"
        r = _record("_write", str(at), str(int(signal.SIGINT)), "2", str(out), str(STEPS))
        # The close holds SIGINT back: the run ends complete; the Ctrl-C then either stops
        # nothing (exit 0) or, raised after the close, is reported as such (exit 130).
        assert r.returncode in (0, 130), r.stderr
        n, end = _consistent(out)
        assert n == STEPS and end is not None and not end["interrupted"] and read(out).complete
        if r.returncode == 130:
            assert f"was complete ({STEPS} steps)" in r.stderr.splitlines()[-1]
        assert "Traceback" not in r.stderr
        out = tmp_path / f"kill{at}.mcap"
        r = _record("_write", str(at), str(int(signal.SIGKILL)), "1", str(out), str(STEPS))
        assert r.returncode == -signal.SIGKILL
        n, end = _consistent(out)
        assert n == STEPS or end is None  # run_end never before the last chunk


def test_ctrl_c_inside_a_step_keeps_rows_and_count_equal(tmp_path: Path) -> None:
    """Two Ctrl-C (the second raises at once) between the messages of one step: the step is
    all in, states == decisions == run_end's steps_written, marked interrupted."""
    for at in (3 * 57 + 1, 3 * 123 + 2):  # between the state and the decision of a step
        out = tmp_path / f"step{at}.mcap"
        r = _record("add_message", str(at), str(int(signal.SIGINT)), "2", str(out), str(STEPS))
        assert r.returncode == 130, r.stderr
        n, end = _consistent(out)
        assert end is not None and end["interrupted"] and 0 < n < STEPS
        assert f"marked interrupted after {n} steps" in r.stderr.splitlines()[-1]


def test_two_writers_of_one_path_only_one_succeeds(tmp_path: Path) -> None:
    """Writer A holds the path (paused after its 20th step until told to go on); writer B,
    `record --force` to the same path meanwhile, fails in one line, exit 2; A then completes."""
    out, go = tmp_path / "run.mcap", tmp_path / "go"
    paused = TRIP.replace(
        "            for _ in range(times):\n                os.kill(os.getpid(), sig)",
        "            open(out + '.paused', 'w').close()\n"
        "            while not os.path.exists(sys.argv[7]): __import__('time').sleep(0.05)",
    )
    a = subprocess.Popen(
        [PYTHON, "-c", paused, "add_message", "60", "0", "0", str(out), str(STEPS), str(go)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
    )
    try:
        deadline = time.monotonic() + 600
        while not Path(str(out) + ".paused").exists():
            assert a.poll() is None and time.monotonic() < deadline, a.stderr and a.stderr.read()
            time.sleep(0.05)
        b = subprocess.run(
            [PYTHON, "-m", "sffaudit.cli", "record", "-o", str(out), "--steps", "50", "--force"],
            capture_output=True, text=True, timeout=600, env=ENV,
        )
        assert b.returncode == 2, b.stderr
        assert b.stderr.count("\n") == 1 and "being written by another process" in b.stderr
        go.touch()
        assert a.wait(timeout=600) == 0, a.stderr.read()
    finally:
        a.kill() if a.poll() is None else None
    n, end = _consistent(out)
    assert n == STEPS and end is not None and not end["interrupted"]
    assert not list(tmp_path.glob(".*.lock"))  # released


def test_second_writer_in_process_is_refused_and_lock_released(tmp_path: Path) -> None:
    path = tmp_path / "x.mcap"
    refused = pytest.raises(OutputError, match="being written by another process")
    with RunWriter(path, run_meta(1), road_map()), refused:
        RunWriter(path, run_meta(1), road_map(), force=True)
    assert not list(tmp_path.glob(".*.lock"))
    with RunWriter(path, run_meta(1), road_map(), force=True):  # free again
        pass


def test_full_disk_record_is_one_line_and_leaves_nothing(tmp_path: Path) -> None:
    with small_disk(tmp_path, 160) as (disk, kw):
        r = subprocess.run(
            [PYTHON, "-m", "sffaudit.cli", "record", "-o", str(disk / "run.mcap"),
             "--steps", "600", "--npcs", "30"],
            capture_output=True, text=True, timeout=600, env=ENV, **kw,
        )
        assert r.returncode == 2, r.stderr
        assert r.stderr.count("\n") == 1 and "cannot write" in r.stderr, r.stderr
        assert sorted(os.listdir(disk)) == [], os.listdir(disk)  # no log, no lock file


def test_empty_output_path_is_one_line(tmp_path: Path) -> None:
    r = subprocess.run(
        [PYTHON, "-m", "sffaudit.cli", "record", "-o", "", "--steps", "5"],
        capture_output=True, text=True, timeout=600, env=ENV, cwd=tmp_path,
    )
    assert r.returncode == 2 and "output path is empty" in r.stderr, r.stderr
    assert r.stderr.count("\n") == 1


