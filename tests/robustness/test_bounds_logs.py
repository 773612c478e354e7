"""The hostile corpus of issue 18 against the log reader: crafted metadata and tables are
refused in one line naming the file, the field and the value (no misleading success); bombs end
in a clear error or complete, each in under 10 s and 500 MB (peak RSS of a child process);
a log of off-map actors projects in bounded memory."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from sffaudit.audit.collisions import MAX_CONTACT_PAIR_STEPS
from sffaudit.errors import LogFormatError
from sffaudit.log import read

from . import _hostile
from ._support import LAUNCHER, PYTHON, ROOT, check_message, split_peak, traced_peak_mb

METADATA = _hostile.crafted_metadata()
TABLES = _hostile.crafted_tables()
MAX_S = 10.0
MAX_RSS_MB = 500.0


def _refused(name: str, data: bytes, tmp_path: Path) -> str:
    path = tmp_path / name
    path.write_bytes(data)
    with pytest.raises(LogFormatError) as exc:
        read(path)
    check_message(exc.value, path)
    return str(exc.value)


def test_the_unchanged_parts_read(tmp_path: Path) -> None:
    """The base the corpus changes is valid, so every refusal below is caused by its change."""
    path = tmp_path / "base.mcap"
    path.write_bytes(_hostile.parts().build())
    run = read(path)
    assert run.states.n_steps == 20 and run.complete and run.interrupted is False
    assert len(run.events) == 0 and run.lights.shape == (20, 1)


@pytest.mark.parametrize("name", sorted(METADATA))
def test_crafted_metadata_refused(name: str, tmp_path: Path) -> None:
    message = _refused(name, METADATA[name], tmp_path)
    if name.startswith("meta_") and name != "meta_nan_dt.mcap":
        assert "run metadata" in message, message


@pytest.mark.parametrize("name", sorted(TABLES))
def test_crafted_tables_refused(name: str, tmp_path: Path) -> None:
    message = _refused(name, TABLES[name], tmp_path)
    topic = {"event": "/sim/events", "light": "/sim/lights", "decision": "/ego/decision"}.get(
        name.split("_")[0], "/sim/state"
    )
    assert topic in message and " is " in message, message


def test_named_field_and_value(tmp_path: Path) -> None:
    message = _refused("dt.mcap", METADATA["meta_dt_zero.mcap"], tmp_path)
    assert "'dt_s' is 0," in message
    message = _refused("lane.mcap", TABLES["lane_99999.mcap"], tmp_path)
    assert "lane at step 3 is 99999" in message
    message = _refused("event.mcap", TABLES["event_step_1e12.mcap"], tmp_path)
    assert str(10**12) in message


# ============================================================================ bombs
def _children(paths: dict[str, Path], code: str) -> dict[str, tuple[int, float, float, str]]:
    """Run `code` (with PATH set to each file) in one child per file, two at a time; returns
    name -> (exit code, wall s, peak RSS MB, stderr)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out: dict[str, tuple[int, float, float, str]] = {}
    todo = list(paths.items())
    running: dict[int, tuple[str, subprocess.Popen[bytes], float]] = {}
    while todo or running:
        while todo and len(running) < 2:
            name, path = todo.pop(0)
            proc = subprocess.Popen(
                [PYTHON, "-c", LAUNCHER, code.replace("PATH", repr(str(path)))], cwd=ROOT, env=env,
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            )
            running[proc.pid] = (name, proc, time.monotonic())
        pid, status, usage = os.wait4(-1, 0)
        if pid not in running:
            continue
        name, proc, t0 = running.pop(pid)
        assert proc.stderr is not None
        err, peak_mb = split_peak(proc.stderr.read().decode())
        out[name] = (os.waitstatus_to_exitcode(status), time.monotonic() - t0, peak_mb, err)
    return out


# The child reads the log after importing the package (whose import and kernel load are not
# the input's cost): the time is measured inside, from before the read to its end, as CPU time
# (on a machine shared by many jobs the wall clock measures the neighbours).
READ_CODE = (
    "import sys, time\n"
    "from sffaudit.errors import SffauditError\n"
    "from sffaudit.log import read\n"
    "t0 = time.process_time()\n"
    "try:\n"
    "    read(PATH)\n"
    "    code = 0\n"
    "except SffauditError as exc:\n"
    "    print(exc, file=sys.stderr)\n"
    "    code = 2\n"
    "print(f'elapsed {time.process_time() - t0:.3f}', file=sys.stderr)\n"
    "sys.exit(code)\n"
)


def test_bombs_end_fast_in_bounded_memory() -> None:
    bombs = _hostile.bombs()
    bombs["bomb_zero_chunk_12mb.mcap"] = _hostile.zero_chunk_log(12 << 20)
    with tempfile.TemporaryDirectory() as tmp:
        paths = {}
        for name, data in bombs.items():
            paths[name] = Path(tmp) / name
            paths[name].write_bytes(data)
            with pytest.raises(LogFormatError):  # also fills numba's cache: children measure
                read(paths[name])  # the input's cost, not a first compile
        results = _children(paths, READ_CODE)
    for name, (code, _wall, rss_mb, err) in results.items():
        lines = err.strip().splitlines()
        elapsed = float(lines[-1].split()[-1])
        assert "Traceback" not in err, (name, err)
        assert elapsed < MAX_S and rss_mb < MAX_RSS_MB, (name, elapsed, rss_mb)
        # every bomb here lies about a size a real log never reaches: refused, not "read"
        assert code == 2 and len(lines) == 2 and str(paths[name]) in lines[0], (name, err)


def test_off_map_projection_is_chunked() -> None:
    """Points off the sample town's map, a little over eight blocks of them: the same answer as
    one point at a time (blocks do not change results), and the peak of a quarter of them
    (one block's temporaries) instead of all points' (M, segments, 2) arrays at once."""
    m = read(ROOT / "recordings" / "sample.mcap").road_map
    n_segments = int(m.points.shape[0] - m.n_lanes)
    rng = np.random.default_rng(0)
    n = 8 * (1 << 21) // n_segments + 7  # a little over eight blocks
    xy = rng.uniform(-1000, 1000, (n, 2))
    yaw = rng.uniform(-np.pi, np.pi, n)
    got = []
    peak = traced_peak_mb(lambda: got.append(m.project(xy, yaw)))
    peak_quarter = traced_peak_mb(lambda: m.project(xy[: n // 4], yaw[: n // 4]))
    lane, s, d, heading = got[0]
    for i in rng.integers(0, n, 30):
        one = m.project(xy[i : i + 1], yaw[i : i + 1])
        assert (one[0][0], one[1][0], one[2][0], one[3][0]) == (lane[i], s[i], d[i], heading[i])
    unchunked_mb = n * n_segments * 2 * 8 / 2**20  # one of its (M, segments, 2) arrays
    # four times the points, about the same peak (one block's temporaries, where the old code
    # grew 4x), and below a single one of the whole call's (M, segments, 2) arrays
    assert peak < 1.3 * peak_quarter and peak < unchunked_mb, (peak, peak_quarter, unchunked_mb)


# The child audits the stacked log after a warm-up audit of a small log of the same kind (the
# kernels' load and first calls are not the input's cost), CPU time of the audit call alone.
AUDIT_CODE = (
    "import sys, time\n"
    "import sffaudit.audit as A\n"
    "from sffaudit.log import read\n"
    "A.audit(read(WARM))\n"
    "log = read(PATH)\n"
    "t0 = time.process_time()\n"
    "res = A.audit(log)\n"
    "print(f'pairs {len(res.pairs)} elapsed {time.process_time() - t0:.3f}', file=sys.stderr)\n"
)
STACKED_AUDIT_MAX_S = 15.0
"""CPU bound of the test [s]: issue 18 asks <= 7 s (measured with this test's own child); the
bound leaves room for a slower or loaded CI machine and still catches a quadratic blow-up."""


def test_stacked_actors_audit_in_bounded_time() -> None:
    """51 cars stacked on one spot for 60 steps: every one of the 1,275 pairs overlaps at
    every step (76,500 exact potentials and forces, under `MAX_CONTACT_PAIR_STEPS`), all
    standing, audited in bounded CPU time (`STACKED_AUDIT_MAX_S`)."""
    with tempfile.TemporaryDirectory() as tmp:
        warm, path = Path(tmp) / "warm.mcap", Path(tmp) / "stacked.mcap"
        warm.write_bytes(_hostile.stacked(n_steps=3, n_actors=4))
        path.write_bytes(_hostile.stacked(n_steps=60))
        code = AUDIT_CODE.replace("WARM", repr(str(warm)))
        results = _children({"stacked": path}, code)
    code_, _wall, _rss_mb, err = results["stacked"]
    assert code_ == 0 and "Traceback" not in err, err
    last = err.strip().splitlines()[-1].split()
    assert int(last[1]) == 60 * 51 * 50 // 2, last  # every pair-step has rho > 0
    assert float(last[-1]) <= STACKED_AUDIT_MAX_S, last


def test_pile_up_refused_before_the_sff_stage(tmp_path: Path) -> None:
    """1,000 cars on one spot for 2 steps (499,500 contact episodes, more than
    MAX_CONTACT_EPISODES, and 999,000 overlapping pair-steps, more than MAX_CONTACT_PAIR_STEPS,
    found first): the CLI refuses the log in one line naming it, exit 2, without a traceback,
    in bounded time."""
    path = tmp_path / "pile_up.mcap"
    path.write_bytes(_hostile.stacked(n_steps=2, n_actors=1000))
    t0 = time.perf_counter()
    proc = subprocess.run(
        [PYTHON, "-m", "sffaudit.cli", "audit", str(path), "-o", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=120, cwd=ROOT,
    )
    wall_s = time.perf_counter() - t0
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0], proc.stderr
    assert f"{MAX_CONTACT_PAIR_STEPS:,} overlapping" in lines[0], proc.stderr
    assert not (tmp_path / "out").exists()
    assert wall_s < 60.0, wall_s  # about 8 s here, most of it start-up and contact detection


@pytest.mark.parametrize("shape", [(300, 51), (1000, 51), (300, 80)],
                         ids=["51-cars-300-steps", "51-cars-1000-steps", "80-cars-300-steps"])
def test_long_stacking_refused_before_the_sff_stage(shape: tuple[int, int],
                                                    tmp_path: Path) -> None:
    """Cars stacked on one spot for longer, or more of them, than `MAX_CONTACT_PAIR_STEPS`
    overlapping pair-steps allow (382,500, 1,275,000, 948,000): one line naming the log, exit 2,
    nothing written, refused within seconds and far below 500 MB (measured about 330 MB)."""
    n_steps, n_actors = shape
    path = tmp_path / "stacked_long.mcap"
    path.write_bytes(_hostile.stacked(n_steps=n_steps, n_actors=n_actors))
    proc = subprocess.run(
        [shutil.which("time") or "/usr/bin/time", "-f", "peak-kb %M", PYTHON, "-m",
         "sffaudit.cli", "audit", str(path), "-o", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=120, cwd=ROOT,
    )  # fmt: skip
    lines = [x for x in proc.stderr.strip().splitlines() if not x.startswith("Command exited")]
    peak_mb = int(lines.pop().split()[-1]) / 1024
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and str(path) in lines[0], proc.stderr
    assert f"{MAX_CONTACT_PAIR_STEPS:,} overlapping" in lines[0], lines
    assert not (tmp_path / "out").exists()
    assert peak_mb < 450.0, peak_mb


def test_crowded_potentials_refused_before_the_forces(monkeypatch: pytest.MonkeyPatch) -> None:
    """More pair-steps with rho > 0 than `sff.audit.MAX_POSITIVE_PAIR_STEPS` (lowered here to
    100 for a 12-car, 10-step stack: 660 of them) is a `LogFormatError` naming the count,
    raised before any force is computed."""
    import sffaudit.sff.audit as sff_audit
    from sffaudit.audit import audit

    monkeypatch.setattr(sff_audit, "MAX_POSITIVE_PAIR_STEPS", 100)
    monkeypatch.setattr(sff_audit, "smooth_grads", _no_forces)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "crowd.mcap"
        path.write_bytes(_hostile.stacked(n_steps=10, n_actors=12))
        with pytest.raises(LogFormatError, match="660 pair-steps with a positive safety"):
            audit(read(path))


def _no_forces(*args: object) -> None:
    raise AssertionError("the forces ran before the refusal")


def test_many_short_contacts_refused_by_episode_count(tmp_path: Path) -> None:
    """150 cars on one spot for 2 steps: 22,350 overlapping pair-steps (under
    MAX_CONTACT_PAIR_STEPS) but 11,175 contact episodes (over MAX_CONTACT_EPISODES): refused
    in one line naming the count."""
    path = tmp_path / "crowd.mcap"
    path.write_bytes(_hostile.stacked(n_steps=2, n_actors=150))
    proc = subprocess.run(
        [PYTHON, "-m", "sffaudit.cli", "audit", str(path), "-o", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=120, cwd=ROOT,
    )  # fmt: skip
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert "11,175 vehicle contact episodes" in lines[0], lines


def test_actors_far_off_every_lane_brake_straight() -> None:
    """Actors 1 km from every lane (lane -1) claim braking straight, not along a lane a
    kilometre away (`procedure.OFF_LANE_M`): their reach stays their stopping distance, so the
    sound reach pruning keeps almost every pair-step from the exact potential (before: all
    1,990,000 of 200 such actors over 100 steps were evaluated, 20 s of CPU)."""
    from sffaudit.audit import audit

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "off_map.mcap"
        path.write_bytes(_hostile.off_map(n_steps=10, n_actors=120))
        pairs = audit(read(path)).summary["sff_pairs"]
    assert pairs["pair_steps"] == 10 * 120 * 119 // 2, pairs
    assert pairs["evaluated"] < pairs["pair_steps"] // 10, pairs
