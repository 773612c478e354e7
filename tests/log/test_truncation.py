"""Files cut short (a hard kill) are read up to their last whole chunk; Ctrl-C and exceptions
inside `with RunWriter(...)` leave a complete file marked interrupted."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sffaudit.errors import LogFormatError, TruncatedLogError
from sffaudit.log import RunWriter, info, read
from tests.log.conftest import DT_S, SyntheticRun, make_meta, make_road_map, write_run

HERE = Path(__file__).parent


@pytest.fixture(scope="module")
def full(tmp_path_factory: pytest.TempPathFactory, small_run: SyntheticRun) -> Path:
    # small chunks so the file holds many of them
    return write_run(tmp_path_factory.mktemp("trunc") / "full.mcap", small_run, chunk_size=2048)


def test_truncated_at_many_offsets(full: Path, tmp_path: Path) -> None:
    data = full.read_bytes()
    whole = read(full)
    assert whole.complete
    offsets = sorted({*np.linspace(0, len(data) - 1, 60).astype(int).tolist(), 1, 8, 9, 30})
    recovered_by_offset = []
    cut = tmp_path / "cut.mcap"
    for off in offsets:
        cut.write_bytes(data[:off])
        try:
            log = read(cut)
        except TruncatedLogError as exc:
            assert str(cut) in str(exc)
            recovered_by_offset.append(-1)
            continue
        except LogFormatError as exc:  # empty file or cut inside the magic
            assert off < 8 and str(cut) in str(exc)
            recovered_by_offset.append(-1)
            continue
        assert log.truncated and not log.complete
        k = log.recovered_steps
        recovered_by_offset.append(k)
        assert k <= whole.recovered_steps  # == when cut inside the summary
        # the recovered steps are exactly the first k steps, with the same values
        np.testing.assert_array_equal(log.states.steps, whole.states.steps[:k])
        cols = np.searchsorted(whole.states.ids, log.states.ids)
        np.testing.assert_array_equal(log.states.valid, whole.states.valid[:k][:, cols])
        np.testing.assert_array_equal(log.states.x, whole.states.x[:k][:, cols])
        # a step's decision follows its state, so at most the last recovered step lacks one
        assert set(log.decisions["step"]) <= set(range(k)) and len(log.decisions) >= k - 1
        with pytest.raises(TruncatedLogError, match="cut short"):
            read(cut, allow_truncated=False)
    got = [r for r in recovered_by_offset if r >= 0]
    assert got == sorted(got), "a longer prefix never recovers fewer steps"
    assert max(got) > 0 and recovered_by_offset[0] == -1
    assert len(set(got)) > 5, "small chunks should give many distinct recovery points"


def test_info_of_truncated_file(full: Path, tmp_path: Path) -> None:
    data = full.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.7)])
    d = info(cut)
    assert d["truncated"] and not d["complete"]
    assert 0 < d["steps"] < 120


def test_exception_inside_with_closes_interrupted(tmp_path: Path, small_run: SyntheticRun) -> None:
    path = tmp_path / "ctrl_c.mcap"
    with pytest.raises(KeyboardInterrupt), RunWriter(path, make_meta(), make_road_map()) as w:
        for k in range(30):
            w.write_step(k, k * DT_S, small_run.states[k], small_run.lights[k])
        raise KeyboardInterrupt
    log = read(path)
    assert log.complete and not log.truncated and log.interrupted
    assert log.recovered_steps == 30
    assert log.end["steps_written"] == 30 and "KeyboardInterrupt" in log.end["reason"]
    w.close()  # idempotent


def test_runtime_error_reason(tmp_path: Path, small_run: SyntheticRun) -> None:
    path = tmp_path / "boom.mcap"
    with pytest.raises(RuntimeError), RunWriter(path, make_meta(), make_road_map()) as w:
        w.write_step(0, 0.0, small_run.states[0])
        raise RuntimeError("policy crashed")
    log = read(path)
    assert log.interrupted and log.end["reason"] == "RuntimeError('policy crashed')"


_CHILD = """
import sys, time
sys.path.insert(0, {here!r})
from tests.log.conftest import synthetic_run, make_meta, make_road_map, DT_S
from sffaudit.log import RunWriter
run = synthetic_run(60, 9, seed=5)
with RunWriter({path!r}, make_meta(), make_road_map(), chunk_size=2048) as w:
    k = 0
    while True:
        s = k % 60
        w.write_step(k, k * DT_S, run.states[s], run.lights[s])
        if k == 400:
            print("ready", flush=True)
        k += 1
        if k > 400:
            time.sleep(0.001)
"""


def _default_sigint() -> None:
    """In the child: SIGINT back to its default, so Python installs its KeyboardInterrupt
    handler even when the test runner was started with SIGINT ignored (a background job)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _run_child(path: Path, sig: int) -> None:
    code = _CHILD.format(here=str(HERE), path=str(path))
    proc = subprocess.Popen(
        [sys.executable, "-c", code],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.strip() == "ready", proc.stderr.read() if proc.stderr else ""
        time.sleep(0.05)
        os.kill(proc.pid, sig)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_real_ctrl_c_leaves_complete_interrupted_file(tmp_path: Path) -> None:
    path = tmp_path / "sigint.mcap"
    _run_child(path, signal.SIGINT)
    log = read(path)
    assert log.complete and log.interrupted and not log.truncated
    assert log.recovered_steps == log.end["steps_written"] > 400
    assert "KeyboardInterrupt" in log.end["reason"]


def test_hard_kill_leaves_recoverable_prefix(tmp_path: Path) -> None:
    path = tmp_path / "sigkill.mcap"
    _run_child(path, signal.SIGKILL)
    log = read(path)
    assert log.truncated and not log.complete and log.end is None
    assert log.recovered_steps > 300
    np.testing.assert_array_equal(log.states.steps, np.arange(log.recovered_steps))
