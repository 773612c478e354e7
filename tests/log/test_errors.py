"""Bad input gives one clear sentence naming the file, never a raw exception."""

from __future__ import annotations

import json
import struct
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import Writer

from sffaudit.errors import (
    ConfigError,
    InputFileError,
    InvalidStateError,
    LogFormatError,
    OutputExistsError,
    TruncatedLogError,
)
from sffaudit.log import ActorStates, RunWriter, codec, info, read
from sffaudit.log.proto import sffaudit_pb2 as pb
from sffaudit.log.writer import dumps_json, file_descriptor_set
from tests.log.conftest import DT_S, SyntheticRun, make_meta, make_road_map, write_run


def assert_clear(exc: BaseException, path: Path) -> None:
    msg = str(exc)
    assert str(path) in msg and "\n" not in msg and msg.endswith("."), msg


def craft(
    path: Path,
    *,
    meta_json: str | None = None,
    town: bytes | None = None,
    state_payloads: list[bytes] | None = None,
    state_schema: str = "sffaudit.ActorStates",
) -> Path:
    """An MCAP file built by hand with the plain mcap writer, to inject one defect at a time."""
    if meta_json is None:
        meta_json = dumps_json(make_meta().to_dict(), "meta")
    if town is None:
        town = dumps_json(make_road_map().to_json_dict(), "town").encode()
    with path.open("wb") as f:
        w = Writer(f)
        w.start()
        w.add_metadata("run", {"json": meta_json})
        w.add_attachment(0, 0, "town.json", "application/json", town)
        if state_payloads is not None:
            sid = w.register_schema(
                state_schema,
                "protobuf",
                file_descriptor_set(pb.ActorStates).SerializeToString(),
            )
            cid = w.register_channel("/sim/state", "protobuf", sid)
            for k, p in enumerate(state_payloads):
                w.add_message(cid, int(k * DT_S * 1e9), p, int(k * DT_S * 1e9))
        w.finish()
    return path


def _meta_with(**changes: object) -> str:
    return json.dumps({**make_meta().to_dict(), **changes})


def good_payloads(run: SyntheticRun, n: int = 5) -> list[bytes]:
    return [codec.encode_states(k, k * DT_S, run.states[k]) for k in range(n)]


def test_missing_file_and_directory(tmp_path: Path) -> None:
    with pytest.raises(InputFileError) as e:
        read(tmp_path / "nope.mcap")
    assert_clear(e.value, tmp_path / "nope.mcap")
    with pytest.raises(InputFileError) as e:
        read(tmp_path)
    assert_clear(e.value, tmp_path)
    with pytest.raises(InputFileError):
        info(tmp_path / "nope.mcap")


def test_empty_and_random_files(tmp_path: Path) -> None:
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(LogFormatError, match="empty") as e:
        read(empty)
    assert_clear(e.value, empty)
    rnd = tmp_path / "random.mcap"
    rnd.write_bytes(np.random.default_rng(0).bytes(10_000))
    for fn in (read, info):
        with pytest.raises(LogFormatError, match="not an MCAP file") as e:
            fn(rnd)
        assert_clear(e.value, rnd)
    text = tmp_path / "notes.txt"
    text.write_text("hello world, this is not a recording\n" * 10)
    with pytest.raises(LogFormatError):
        read(text)


def test_magic_then_garbage(tmp_path: Path) -> None:
    p = tmp_path / "garbage.mcap"
    p.write_bytes(bytes([137, 77, 67, 65, 80, 48, 13, 10]) + np.random.default_rng(1).bytes(5000))
    with pytest.raises(LogFormatError) as e:
        read(p)
    assert_clear(e.value, p)


def test_huge_declared_record_length(tmp_path: Path, small_run: SyntheticRun) -> None:
    good = write_run(tmp_path / "good.mcap", small_run)
    data = bytearray(good.read_bytes())
    # the header record starts right after the 8-byte magic: opcode (1) then length (8)
    data[9:17] = struct.pack("<Q", 2**62)
    bad = tmp_path / "huge.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(TruncatedLogError) as e:
        read(bad)
    assert_clear(e.value, bad)


def test_huge_declared_chunk_size(tmp_path: Path, small_run: SyntheticRun) -> None:
    good = write_run(tmp_path / "good.mcap", small_run)
    data = bytearray(good.read_bytes())
    pos = 8  # walk the records from the header to the first chunk (opcode 0x06)
    while data[pos] != 0x06:
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        pos += 9 + length
    at = pos + 9 + 16  # uncompressed_size field of the chunk
    data[at : at + 8] = struct.pack("<Q", 2**50)
    bad = tmp_path / "bigchunk.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(LogFormatError) as e:
        read(bad)
    assert_clear(e.value, bad)


def test_corrupt_chunk_fails_crc(tmp_path: Path, small_run: SyntheticRun) -> None:
    good = write_run(tmp_path / "good.mcap", small_run)
    data = bytearray(good.read_bytes())
    mid = len(data) // 2
    data[mid] ^= 0xFF
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(LogFormatError) as e:
        read(bad)
    assert_clear(e.value, bad)


@pytest.mark.parametrize(
    ("name", "make", "match"),
    [
        ("version", lambda run: {"meta_json": _meta_with(schema_version=99)}, "schema version 99"),
        ("badjson", lambda run: {"meta_json": "{not json"}, "not valid JSON"),
        ("nanjson", lambda run: {"meta_json": '{"seed": NaN}'}, "not valid JSON"),
        ("fields", lambda run: {"meta_json": json.dumps({"schema_version": 1})}, "lacks field"),
        ("town", lambda run: {"town": b"[1, 2"}, "town.json"),
        ("townshape", lambda run: {"town": b'{"format": "x"}'}, "road map is malformed"),
        ("nostate", lambda run: {}, "no /sim/state channel"),
        ("protobuf", lambda run: {"state_payloads": [b"\xff\xff\xff\xff"]}, "not valid protobuf"),
        ("schema", lambda run: {"state_payloads": good_payloads(run), "state_schema": "foo.Bar"},
         "expected sffaudit.ActorStates"),
    ],
)  # fmt: skip
def test_bad_content(
    tmp_path: Path,
    small_run: SyntheticRun,
    name: str,
    make: Callable[[SyntheticRun], dict],
    match: str,
) -> None:
    p = craft(tmp_path / f"{name}.mcap", **make(small_run))
    with pytest.raises(LogFormatError, match=match) as e:
        read(p)
    assert_clear(e.value, p)


def test_nan_in_states(tmp_path: Path, small_run: SyntheticRun) -> None:
    payloads = good_payloads(small_run)
    m = pb.ActorStates.FromString(payloads[3])
    m.speed[1] = float("nan")
    payloads[3] = m.SerializeToString()
    p = craft(tmp_path / "nan.mcap", state_payloads=payloads)
    with pytest.raises(LogFormatError, match="non-finite 'speed'.*step 3") as e:
        read(p)
    assert_clear(e.value, p)


def test_repeated_step_and_actor(tmp_path: Path, small_run: SyntheticRun) -> None:
    payloads = good_payloads(small_run)
    p = craft(tmp_path / "dupstep.mcap", state_payloads=[*payloads, payloads[-1]])
    with pytest.raises(LogFormatError, match="does not follow"):
        read(p)
    s = small_run.states[0]
    twice = ActorStates(**{f: np.concatenate([getattr(s, f)] * 2) for f in s.field_names()})
    p = craft(tmp_path / "dupactor.mcap", state_payloads=[codec.encode_states(0, 0.0, twice)])
    with pytest.raises(LogFormatError, match="twice"):
        read(p)


def test_writer_refuses_overwrite_and_bad_input(tmp_path: Path, small_run: SyntheticRun) -> None:
    p = write_run(tmp_path / "run.mcap", small_run)
    with pytest.raises(OutputExistsError) as e:
        RunWriter(p, make_meta(), make_road_map())
    assert_clear(e.value, p)
    write_run(p, small_run, force=True)  # force overwrites
    assert read(p).complete
    with pytest.raises(ConfigError, match="schema"):
        RunWriter(tmp_path / "v.mcap", replace(make_meta(), schema_version=2), make_road_map())
    with RunWriter(tmp_path / "nan.mcap", make_meta(), make_road_map()) as w:
        s = small_run.states[60]
        assert s.n >= 2
        bad = s.replace(x=np.where(np.arange(s.n) == 1, np.inf, s.x))
        with pytest.raises(InvalidStateError, match="Step 4"):
            w.write_step(4, 0.2, bad)
        w.write_step(4, 0.2, s)
        with pytest.raises(ValueError, match="does not follow"):
            w.write_step(4, 0.2, s)
    assert read(tmp_path / "nan.mcap").recovered_steps == 1
    with pytest.raises(ValueError, match="closed"):
        w.write_step(5, 0.25, s)


def test_random_corruption_never_raises_raw(tmp_path: Path, small_run: SyntheticRun) -> None:
    """Flip bytes anywhere (headers, lengths, chunk data, summary): read either succeeds or
    raises a LogFormatError; nothing else escapes."""
    data = write_run(tmp_path / "good.mcap", small_run, chunk_size=4096).read_bytes()
    rng = np.random.default_rng(11)
    p = tmp_path / "fuzz.mcap"
    outcomes = {"ok": 0, "error": 0}
    for _ in range(150):
        buf = bytearray(data)
        for pos in rng.integers(0, len(buf), rng.integers(1, 4)):
            buf[pos] = int(rng.integers(0, 256))
        if rng.uniform() < 0.3:
            buf = buf[: int(rng.integers(1, len(buf)))]
        p.write_bytes(bytes(buf))
        try:
            read(p)
            outcomes["ok"] += 1
        except LogFormatError as exc:
            assert str(p) in str(exc)
            outcomes["error"] += 1
    assert outcomes["error"] > 0
