"""Shared pieces of the robustness tests: small valid inputs, byte mutations, and the outcome
check every reader must pass (success, or one `SffauditError` line naming the file, in bounded
time and memory)."""

from __future__ import annotations

import contextlib
import functools
import io
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from sffaudit.errors import SffauditError
from sffaudit.log import SCHEMA_VERSION, ActorFlag, ActorStates, Decision, RoadMap, RunMeta
from sffaudit.log.types import TrafficLights
from sffaudit.log.writer import RunWriter
from tests.log.conftest import DT_S, SEDAN_SPEC  # the shared sedan of the synthetic logs

ROOT = Path(__file__).resolve().parents[2]
PYTHON = sys.executable
# A hang guard, not a speed test: one reader call on a damaged small file takes well under a
# second; only an unbounded loop (a length or count taken from the damaged bytes) gets near this.
MAX_WALL_S = 60.0
MAX_PEAK_MB = 200.0  # traced peak of one reader call on a file that declares a huge length

FUZZ = settings(
    derandomize=True,
    deadline=None,
    max_examples=120,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    database=None,
)


# ============================================================================ valid inputs
def road_map() -> RoadMap:
    """Two parallel 100 m lanes and one signalised junction connector."""
    points = np.array(
        [[0.0, 0.0], [50.0, 0.0], [100.0, 0.0], [0.0, 3.5], [100.0, 3.5], [100.0, 0.0], [110, 5]]
    )
    return RoadMap(
        points=points,
        lane_start=np.array([0, 3, 5, 7]),
        width_m=np.array([3.5, 3.5, 3.0]),
        speed_limit_mps=np.array([13.9, 13.9, 8.0]),
        left=np.array([1, -1, -1], dtype=np.int32),
        right=np.array([-1, 0, -1], dtype=np.int32),
        succ_start=np.array([0, 1, 1, 1]),
        succ=np.array([2], dtype=np.int32),
        junction=np.array([-1, -1, 0], dtype=np.int32),
        turn=np.array([0, 0, 2], dtype=np.int8),
        stop_lane=np.array([0], dtype=np.int32),
        stop_s=np.array([98.0]),
        stop_signal=np.array([0], dtype=np.int32),
        signal_junction=np.array([0], dtype=np.int32),
        junction_center=np.array([[105.0, 2.0]]),
        junction_radius_m=np.array([12.0]),
        name="two-lane",
    )


def run_meta(steps: int) -> RunMeta:
    return RunMeta(
        schema_version=SCHEMA_VERSION,
        source="sffaudit-sim",
        seed=1,
        dt_s=DT_S,
        steps_planned=steps,
        policy="autopilot",
        policy_params={},
        scenario={"name": "robustness", "aggression": "no", "n_npc": 3},
        ego_id=0,
        vehicle_specs={"0": SEDAN_SPEC},
        package_versions={"numpy": np.__version__},
        git_commit="0" * 40,
    )


def write_log(path: Path, n_steps: int = 40, n_actors: int = 4, chunk_size: int = 4096) -> Path:
    """A small valid log: `n_actors` cars on lane 0 (ego id 0), lights, decisions; several
    zstd chunks so a cut keeps some of them."""
    ids = np.arange(n_actors, dtype=np.int64)
    with RunWriter(path, run_meta(n_steps), road_map(), chunk_size=chunk_size, force=True) as w:
        for k in range(n_steps):
            flags = np.where(ids == 0, ActorFlag.EGO, 0).astype(np.uint32)
            states = ActorStates.from_arrays(
                id=ids,
                kind=np.zeros(n_actors, dtype=np.int8),
                x=10.0 + 12.0 * ids + 0.5 * k,
                y=np.zeros(n_actors),
                yaw=np.zeros(n_actors),
                speed=np.full(n_actors, 10.0),
                accel=np.zeros(n_actors),
                steer=np.zeros(n_actors),
                length=np.full(n_actors, 4.5),
                width=np.full(n_actors, 1.9),
                lane=np.zeros(n_actors, dtype=np.int32),
                flags=flags,
            )
            lights = TrafficLights(
                ids=np.array([0], dtype=np.int32), state=np.array([k // 10 % 3], dtype=np.int8)
            )
            decision = Decision(
                step=k,
                policy="autopilot",
                nominal_accel_mps2=0.0,
                nominal_steer_rad=0.0,
                accel_mps2=0.0,
                steer_rad=0.0,
                binding_actor=-1,
                rho=0.0,
                force=(0.0, 0.0, 0.0, 0.0),
                margin=1.0,
                rationale="keep lane",
                terms={"gap_m": 12.0},
            )
            w.write_step(k, k * DT_S, states, lights, decision, [])
    return path


@functools.cache
def log_bytes() -> bytes:
    """The bytes of the small valid log (built once per test session)."""
    with tempfile.TemporaryDirectory() as tmp:
        return write_log(Path(tmp) / "valid.mcap").read_bytes()


@dataclass(frozen=True)
class McapRecord:
    """One top-level record of a valid file: opcode, offset of its opcode byte, body length."""

    opcode: int
    offset: int
    length: int


@functools.cache
def log_records() -> tuple[McapRecord, ...]:
    """Top-level records of `log_bytes()`, in file order."""
    data = log_bytes()
    out, pos = [], 8
    while pos + 9 <= len(data):
        opcode = data[pos]
        length = int.from_bytes(data[pos + 1 : pos + 9], "little")
        out.append(McapRecord(opcode, pos, length))
        if opcode == 0x02:  # footer
            break
        pos += 9 + length
    return tuple(out)


def relink_log(
    data: bytes,
    town: bytes | None = None,
    drop_town: bool = False,
    compression: CompressionType = CompressionType.ZSTD,
) -> bytes:
    """Re-write an MCAP with mcap's own Writer, replacing (or dropping) the town.json bytes and
    keeping every other record, so only the attachment is hostile. `compression=NONE` gives
    plain chunks, whose protobuf payloads a bit flip reaches directly."""
    src = make_reader(io.BytesIO(data))
    summary = src.get_summary()
    assert summary is not None
    out = io.BytesIO()
    w = Writer(out, chunk_size=4096, compression=compression)
    header = src.get_header()
    w.start(profile=header.profile, library=header.library)
    for md in src.iter_metadata():
        if md.name == "run":
            w.add_metadata(md.name, dict(md.metadata))
    for att in src.iter_attachments():
        if att.name == "town.json" and drop_town:
            continue
        payload = town if (att.name == "town.json" and town is not None) else att.data
        w.add_attachment(att.create_time, att.log_time, att.name, att.media_type, payload)
    schema_ids = {
        sid: w.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()
    }
    channel_ids = {
        cid: w.register_channel(c.topic, c.message_encoding, schema_ids[c.schema_id], c.metadata)
        for cid, c in summary.channels.items()
    }
    for _, channel, message in src.iter_messages(log_time_order=False):
        w.add_message(channel_ids[channel.id], message.log_time, message.data, message.publish_time)
    for md in src.iter_metadata():
        if md.name != "run":
            w.add_metadata(md.name, dict(md.metadata))
    w.finish()
    return out.getvalue()


@functools.cache
def plain_log_bytes() -> bytes:
    """`log_bytes()` with uncompressed chunks."""
    return relink_log(log_bytes(), compression=CompressionType.NONE)


def length_fields(data: bytes) -> tuple[int, ...]:
    """Offsets of the length fields of a valid MCAP: every record length, and inside chunks the
    declared uncompressed size, compression-name length and records length."""
    out, pos = [], 8
    while pos + 9 <= len(data):
        opcode = data[pos]
        length = int.from_bytes(data[pos + 1 : pos + 9], "little")
        out.append(pos + 1)
        if opcode == 0x06:  # chunk: start, end, uncompressed_size, crc, compression, records
            body = pos + 9
            clen = int.from_bytes(data[body + 28 : body + 32], "little")
            out += [body + 16, body + 28, body + 32 + clen]
        if opcode == 0x02:  # footer
            break
        pos += 9 + length
    return tuple(out)


def chunk_record(records: bytes, uncompressed_size: int, compression: str = "zstd") -> bytes:
    """A raw MCAP Chunk record (opcode 0x06) around already-compressed `records`."""
    name = compression.encode()
    body = (
        (0).to_bytes(8, "little") * 2
        + uncompressed_size.to_bytes(8, "little")
        + (0).to_bytes(4, "little")  # crc 0: not checked
        + len(name).to_bytes(4, "little")
        + name
        + len(records).to_bytes(8, "little")
        + records
    )
    return b"\x06" + len(body).to_bytes(8, "little") + body


def insert_before_first_chunk(data: bytes, record: bytes) -> bytes:
    """`data` with `record` inserted just before its first chunk."""
    first = next(r.offset for r in log_records() if r.opcode == 0x06)
    assert data == log_bytes()
    return data[:first] + record + data[first:]


# ============================================================================ mutations
JUNK = st.sampled_from(
    [
        b"\x00",
        b"\xff" * 8,
        b"\x89MCAP0\r\n",
        b"\x06" + b"\xff" * 8,
        b"{",
        b"\x80\x02",
        b"PK\x03\x04",
    ]
)


@st.composite
def damaged(draw: st.DrawFn, original: bytes, hot: tuple[int, ...] = ()) -> bytes:
    """Truncated, bit-flipped, spliced (junk or a copy of another slice inserted) or oversized
    (a u64/u32 at one of the `hot` offsets, e.g. length fields, set to a huge value)."""
    n = len(original)
    ways = ["truncate", "flip", "splice", "duplicate"] + (["oversize"] if hot else [])
    how = draw(st.sampled_from(ways))
    if how == "truncate":
        return original[: draw(st.integers(0, n - 1))]
    if how == "flip":
        data = bytearray(original)
        for _ in range(draw(st.integers(1, 6))):
            data[draw(st.integers(0, n - 1))] ^= 1 << draw(st.integers(0, 7))
        return bytes(data)
    if how == "splice":
        i = draw(st.integers(0, n))
        return original[:i] + draw(JUNK) * draw(st.integers(1, 4)) + original[i:]
    if how == "duplicate":
        i, j = draw(st.integers(0, n)), draw(st.integers(0, n - 1))
        return original[:i] + original[j : j + draw(st.integers(1, 512))] + original[i:]
    data = bytearray(original)
    at = draw(st.sampled_from(hot))
    width = draw(st.sampled_from([4, 8]))
    value = draw(st.sampled_from([2**31 - 1, 2**32 - 1, 2**40, 2**62, 2**64 - 1]))
    value &= (1 << (8 * width)) - 1
    data[at : at + width] = value.to_bytes(width, "little")
    return bytes(data)


# ============================================================================ the outcome
def clean_outcome(
    reader: Callable[[Path], Any],
    data: bytes,
    name: str = "input.mcap",
    *,
    max_s: float = MAX_WALL_S,
    files: dict[str, bytes] | None = None,
) -> str:
    """Write `data` to a fresh `name` (plus any side `files`) and call `reader` on it.

    Returns "ok" or the error's class name. Fails the test if the reader raised anything but
    an `SffauditError`, if the message is not one line naming the file, or if the call took
    longer than `max_s`."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / name
        path.write_bytes(data)
        for side, content in (files or {}).items():
            (Path(tmp) / side).write_bytes(content)
        t0 = time.perf_counter()
        try:
            reader(path)
            outcome = "ok"
        except SffauditError as exc:
            check_message(exc, path)
            outcome = type(exc).__name__
        elapsed = time.perf_counter() - t0
        assert elapsed < max_s, f"{reader.__name__} took {elapsed:.1f} s on a damaged input"
        return outcome


def check_message(exc: BaseException, path: Path) -> None:
    """One line that names the file (the input itself, or the .json configuration beside it)."""
    msg = str(exc)
    assert "\n" not in msg, f"multi-line message: {msg!r}"
    named = (str(path), str(path.with_suffix(".json")))
    assert any(n in msg for n in named), f"message does not name the file: {msg!r}"


def traced_peak_mb(fn: Callable[[], Any]) -> float:
    """Peak traced memory [MB] of `fn()` (numpy and Python allocations; errors swallowed only
    if they are `SffauditError`)."""
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        with contextlib.suppress(SffauditError):
            fn()
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


# A child's ru_maxrss starts at the RSS of the process that forked it (Linux keeps it across
# exec), so a child forked by a large pytest process reports pytest's size. A bare launcher
# (a few MB) forks the measured child and reports RUSAGE_CHILDREN, the child's own peak.
LAUNCHER = (
    "import resource, subprocess, sys\n"
    "p = subprocess.run([sys.executable, '-c', sys.argv[1]], capture_output=True)\n"
    "sys.stdout.buffer.write(p.stdout)\n"
    "sys.stderr.buffer.write(p.stderr)\n"
    "kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss\n"
    "sys.stderr.write(f'\\nchild-peak-kb {kb}\\n')\n"
    "sys.exit(p.returncode)\n"
)


def split_peak(stderr: str) -> tuple[str, float]:
    """(stderr without the launcher's last line, the child's peak RSS [MB])."""
    head, _, last = stderr.rstrip().rpartition("\n")
    return head.rstrip("\n"), int(last.split()[-1]) / 1024


def child_peak_rss_mb(code: str, timeout_s: float = 60.0) -> tuple[int, float, str]:
    """Run `code` in a fresh interpreter; return (exit code, peak RSS [MB] of that child alone,
    stderr + stdout). Used where allocations are not visible to tracemalloc (torch)."""
    proc = subprocess.Popen(
        [PYTHON, "-c", LAUNCHER, code],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    deadline = time.monotonic() + timeout_s
    assert proc.stderr is not None
    while True:
        pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            break
        if time.monotonic() > deadline:
            proc.kill()
            raise AssertionError(f"child did not finish in {timeout_s} s")
        time.sleep(0.02)
    proc.returncode = os.waitstatus_to_exitcode(status)
    assert proc.stdout is not None
    err, peak_mb = split_peak(proc.stderr.read().decode())
    return proc.returncode, peak_mb, err + proc.stdout.read().decode()


@contextlib.contextmanager
def small_disk(tmp_path: Path, size_kb: int) -> Iterator[tuple[Path, dict]]:
    """A folder where writes fail past about `size_kb`: a real tmpfs of that size when this
    process may mount one (ENOSPC), else an RLIMIT_FSIZE on the child (EFBIG)."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    mounted = (
        os.geteuid() == 0
        and subprocess.run(
            ["mount", "-t", "tmpfs", "-o", f"size={size_kb}k", "tmpfs", str(mnt)],
            capture_output=True,
        ).returncode
        == 0
    )
    limit = size_kb * 1024

    def preexec() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    try:
        yield mnt, ({} if mounted else {"preexec_fn": preexec})
    finally:
        if mounted:
            subprocess.run(["umount", "-l", str(mnt)], check=False)
