"""The numba decoders (wire.scan_states, wire.scan_decisions, mcap_scan.chunk_records) read what
protobuf and the Python record walk read, fall back where they should, and survive damaged
bytes: whatever they accept, protobuf reads the same way."""

from __future__ import annotations

import math
import struct

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_wire_encoding import actor_states, decisions

from sffaudit.log import codec, mcap_scan, wire
from sffaudit.log.proto import sffaudit_pb2 as pb
from sffaudit.log.types import ActorStates, Decision
from tests.log.conftest import DT_S, SyntheticRun


def protobuf_states(payloads: list[bytes]) -> dict[str, np.ndarray]:
    """decode_states with the fast path switched off."""
    saved = wire.scan_states
    wire.scan_states = lambda data, n: None
    try:
        return codec.decode_states(payloads, "test")
    finally:
        wire.scan_states = saved


def protobuf_decisions(payloads: list[bytes]) -> pd.DataFrame:
    saved = wire.scan_decisions
    wire.scan_decisions = lambda p, what="": None
    try:
        return codec.decode_decisions(payloads, "test")
    finally:
        wire.scan_decisions = saved


def assert_same_columns(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype, k
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@settings(max_examples=60, deadline=None)
@given(runs=st.lists(actor_states(max_n=10), max_size=6))
def test_states_fast_equals_protobuf(runs: list) -> None:
    payloads = [codec.encode_states(k, k * DT_S, s) for k, s in enumerate(runs)]
    assert wire.scan_states(b"".join(payloads), len(payloads)) is not None
    assert_same_columns(codec.decode_states(payloads, "test"), protobuf_states(payloads))


@settings(max_examples=150, deadline=None)
@given(decs=st.lists(decisions(), max_size=6), t_s=st.floats(0, 1e6))
def test_decisions_fast_equals_protobuf(decs: list, t_s: float) -> None:
    payloads = [codec.encode_decision(d, t_s) for d in decs]
    assert wire.scan_decisions(payloads) is not None
    pd.testing.assert_frame_equal(
        codec.decode_decisions(payloads, "test"), protobuf_decisions(payloads), check_exact=True
    )


def _double(tag: int, v: float) -> bytes:
    return struct.pack("<Bd", tag, v)


def test_foreign_decisions() -> None:
    """Fields missing, repeated (the last wins), force unpacked or longer than 4, map entries
    without key or value or repeated: the fast path reads them as protobuf does."""
    encode = codec.encode_decision_pb
    base = Decision(7, "rss", 1.0, 2.0, 3.0, 4.0, 9, 0.5, (1.0, 2.0, 3.0, 4.0), 0.1, "r", {"a": 1})
    entry_no_key = b"\x6a\x09" + _double(0x11, 5.0)
    entry_no_value = b"\x6a\x03\x0a\x01b"
    payloads = [
        pb.Decision(step=3).SerializeToString(),  # nearly everything absent
        encode(base, 0.35) + _double(0x49, -7.0) + b"\x08\x05",  # rho, step again
        encode(base, 0.4) + _double(0x51, 9.0) + entry_no_key + entry_no_value,
        b"\x52\x08" + struct.pack("<d", 1.5) + _double(0x51, 2.5),  # packed, then unpacked
        encode(base, 0.5) + b"\x6a\x0f\x0a\x01a" + _double(0x11, 8.0) + b"\x0a\x01c",
        b"",  # an empty message
    ]
    assert wire.scan_decisions(payloads) is not None
    pd.testing.assert_frame_equal(
        codec.decode_decisions(payloads, "t"), protobuf_decisions(payloads), check_exact=True
    )


def test_foreign_states_fall_back() -> None:
    """Unpacked columns, unknown fields or a missing `n` are left to protobuf."""
    good = codec.encode_states(0, 0.0, ActorStates.empty())
    for extra in (b"\x20\x05", b"\xa0\x01\x01", b"\x1d\x00\x00\x00\x00"):
        payloads = [good + extra]
        assert wire.scan_states(b"".join(payloads), 1) is None
    m = pb.ActorStates(step=1, t_s=0.05, id=[3], kind=[1], x=[1.0], y=[2.0], yaw=[0.0])
    m.speed.append(1.0)
    payload = m.SerializeToString()  # no n, and columns of unequal length
    assert wire.scan_states(payload, 1) is None


@settings(max_examples=300, deadline=None)
@given(data=st.data())
def test_damaged_state_bytes(small_run: SyntheticRun, data: st.DataObject) -> None:
    """Flipped bytes and cuts never crash the kernel; what it accepts protobuf reads alike."""
    payloads = [codec.encode_states(k, k * DT_S, small_run.states[k]) for k in range(4)]
    raw = bytearray(b"".join(payloads))
    for _ in range(data.draw(st.integers(1, 4))):
        raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
    raw = bytes(raw[: data.draw(st.integers(0, len(raw)))])
    got = wire.scan_states(raw, 4)
    if got is not None:
        batch = pb.ActorStatesBatch.FromString(raw)
        for c in codec.STATE_COLUMNS:
            np.testing.assert_array_equal(got[c], np.array(getattr(batch, c)).astype(got[c].dtype))


@settings(max_examples=300, deadline=None)
@given(data=st.data())
def test_damaged_decision_bytes(small_run: SyntheticRun, data: st.DataObject) -> None:
    payloads = [codec.encode_decision(d, d.step * DT_S) for d in small_run.decisions[:3]]
    i = data.draw(st.integers(0, 2))
    raw = bytearray(payloads[i])
    for _ in range(data.draw(st.integers(1, 3))):
        raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
    payloads[i] = bytes(raw[: data.draw(st.integers(0, len(raw)))])
    got = wire.scan_decisions(payloads)
    if got is not None:
        want = protobuf_decisions(payloads)
        pd.testing.assert_frame_equal(pd.DataFrame(got), want, check_exact=True)


def _python_walk(data: bytes) -> tuple[int, list[tuple[int, int, int, int]]]:
    """The record walk the reader used to do in Python."""
    pos, out = 0, []
    while pos < len(data):
        if pos + 9 > len(data):
            return mcap_scan.CUT_IN_HEADER, out
        op, length = struct.unpack_from("<BQ", data, pos)
        if pos + 9 + length > len(data):
            return mcap_scan.RUNS_PAST, out
        if op == 5 and length < 22:
            return mcap_scan.SHORT_MESSAGE, out
        ch = struct.unpack_from("<H", data, pos + 9)[0] if op == 5 else 0
        out.append((op, pos + 9, pos + 9 + length, ch))
        pos += 9 + length
    return mcap_scan.OK, out


@settings(max_examples=300, deadline=None)
@given(data=st.data())
def test_chunk_records_match_python_walk(data: st.DataObject) -> None:
    records = []
    for _ in range(data.draw(st.integers(0, 6))):
        op = data.draw(st.sampled_from([3, 4, 5, 5, 5]))
        body = data.draw(st.binary(min_size=0, max_size=40))
        records.append(struct.pack("<BQ", op, len(body)) + body)
    raw = bytearray(b"".join(records))
    if raw and data.draw(st.booleans()):
        raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
    raw = bytes(raw[: data.draw(st.integers(0, len(raw)))])
    status, opcode, start, stop, channel = mcap_scan.chunk_records(raw)
    want_status, want = _python_walk(raw)
    assert status == want_status
    got = list(zip(opcode.tolist(), start.tolist(), stop.tolist(), channel.tolist(), strict=True))
    assert got == want


@pytest.mark.parametrize("bad", [b"\xff\xfe", b"\xc3"])
def test_non_utf8_strings_fall_back(bad: bytes) -> None:
    """Invalid UTF-8 in a string: the fast path declines and protobuf names the error."""
    payload = b"\x1a" + bytes([len(bad)]) + bad
    assert wire.scan_decisions([payload]) is None
    with pytest.raises(Exception, match="not valid protobuf"):
        codec.decode_decisions([payload], "x")


def test_terms_nan_where_absent() -> None:
    decs = [
        Decision(0, "p", 0.0, 0.0, 0.0, 0.0, terms={"gap": 1.0}),
        Decision(1, "p", 0.0, 0.0, 0.0, 0.0, terms={"gap_m": 2.0, "gap": 3.0}),
        Decision(2, "p", 0.0, 0.0, 0.0, 0.0),
    ]
    df = codec.decode_decisions([codec.encode_decision(d, 0.0) for d in decs], "x")
    assert list(df.columns[-2:]) == ["term.gap", "term.gap_m"]
    assert df["term.gap"].tolist()[:2] == [1.0, 3.0] and math.isnan(df["term.gap"][2])
    assert math.isnan(df["term.gap_m"][0]) and df["term.gap_m"][1] == 2.0
