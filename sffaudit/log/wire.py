"""Protobuf wire format of the recording's hot messages, written and read without protobuf.

Encoders write exactly the bytes of `msg.SerializeToString(deterministic=True)` (protobuf's
upb backend) for `sffaudit.ActorStates`, `sffaudit.TrafficLights` (`step_bytes`, one numba call
per step) and `sffaudit.Decision` (`decision_bytes`, struct): fields in field-number order,
optional scalars always written, varints (negative int64/int32 as 10-byte two's complement,
`sint32` zigzag), packed repeated fields as tag + length + payload, empty repeated fields
omitted, map entries in upb's order. The schema (proto/sffaudit.proto) is unchanged; codec.py
keeps the protobuf encoders as the reference (tests/log/test_wire_encoding.py).

Decoders read many payloads of one channel at once: `scan_states` the concatenated ActorStates
into numpy columns, `scan_decisions` the Decision fields, strings and terms. They accept only
the fields of the schema in the wire types protobuf writes and return None otherwise, so the
caller parses with protobuf (logs of other tools, damaged bytes; tests/log/test_wire_decoding.py).

Kernels with explicit signatures reject other dtypes and layouts with a TypeError at dispatch,
which the wrappers answer with None (the caller then takes protobuf: same bytes, same errors);
numba raises ValueError instead for an empty list.
All kernels live in this one file on purpose: numba's disk cache is invalidated per source
file, and a cached kernel embeds the helpers it calls.
"""

from __future__ import annotations

import functools
import struct
import sys
from collections.abc import Mapping

import numpy as np
from numba import njit

from sffaudit.log.types import ActorStates, Decision, TrafficLights

_LITTLE_ENDIAN = sys.byteorder == "little"  # packed doubles are little-endian on the wire


# ----------------------------------------------------------------------------- varints
@njit(cache=True)
def _varint_size(v: int) -> int:
    """Bytes of the varint of int64 `v` (negative values take 10)."""
    if v < 0:
        return 10
    n = 1
    while v >= 128:
        v >>= 7
        n += 1
    return n


@njit(cache=True)
def _put_varint(out: np.ndarray, pos: int, v: int) -> int:
    """Write int64 `v` as a varint at out[pos]; return the position after it."""
    if v < 0:  # two's complement over 64 bits: 9 groups of 7 bits, then the sign bit
        for i in range(9):
            out[pos + i] = ((v >> (7 * i)) & 0x7F) | 0x80
        out[pos + 9] = 1
        return pos + 10
    while v >= 128:
        out[pos] = (v & 0x7F) | 0x80
        v >>= 7
        pos += 1
    out[pos] = v
    return pos + 1


@njit(cache=True)
def _copy_bytes(dst: np.ndarray, at: int, src: np.ndarray, start: int, n: int) -> None:
    """dst[at:at + n] = src[start:start + n]. Loop indices over slice views are known to be
    non-negative, so numba drops its wraparound checks and LLVM vectorises the loop (an order
    of magnitude faster than indexing with `at + i`, and faster than slice assignment)."""
    d = dst[at : at + n]
    s = src[start : start + n]
    for i in range(n):
        d[i] = s[i]


@njit(cache=True)
def _packed_varints_size(a: np.ndarray, zigzag: bool) -> int:
    """Payload bytes of a packed varint column (sint32 columns zigzag-encoded)."""
    s = 0
    for i in range(a.shape[0]):
        v = np.int64(a[i])
        if zigzag:
            v = (v << 1) ^ (v >> 63)
        s += _varint_size(v)
    return s


@njit(cache=True)
def _put_packed_varints(out: np.ndarray, pos: int, tag: int, a: np.ndarray, zigzag: bool) -> int:
    """A packed varint field (omitted when `a` is empty) at out[pos]; the position after it."""
    size = _packed_varints_size(a, zigzag)
    if size == 0:
        return pos
    out[pos] = tag
    pos = _put_varint(out, pos + 1, size)
    for i in range(a.shape[0]):
        v = np.int64(a[i])
        if zigzag:
            v = (v << 1) ^ (v >> 63)
        pos = _put_varint(out, pos, v)
    return pos


@njit(cache=True)
def _put_packed_doubles(out: np.ndarray, pos: int, tag: int, a: np.ndarray) -> int:
    """A packed double field (omitted when `a` is empty) at out[pos]; the position after it."""
    n = a.shape[0]
    if n == 0:
        return pos
    out[pos] = tag
    pos = _put_varint(out, pos + 1, 8 * n)
    _copy_bytes(out, pos, a.view(np.uint8), 0, 8 * n)
    return pos + 8 * n


@njit(cache=True)
def _put_header(out: np.ndarray, pos: int, step: int, t_s: float, n: int) -> int:
    """Fields 1-3 shared by ActorStates and TrafficLights: step (int64), t_s (double), n."""
    out[pos] = 0x08
    pos = _put_varint(out, pos + 1, step)
    out[pos] = 0x11
    tbuf = np.empty(1, dtype=np.float64)
    tbuf[0] = t_s
    _copy_bytes(out, pos + 1, tbuf.view(np.uint8), 0, 8)
    out[pos + 9] = 0x18
    return _put_varint(out, pos + 10, n)


# ----------------------------------------------------------------------------- encoders
# Upper bounds for the output buffer: header (step, t_s, n) and a tag with a length varint per
# column, then per row: ActorStates 10 + 10 (id, kind varints) + 8 x 8 (doubles) + 5 + 5 (lane,
# flags varints); TrafficLights 10 + 10 (id and state varints).
_STATES_FIXED_BYTES = 26 + 12 * 11
_STATES_ROW_BYTES = 94
_LIGHTS_FIXED_BYTES = 26 + 2 * 11
_LIGHTS_ROW_BYTES = 20


@njit(cache=True)
def _write_states(
    out, pos, step, t_s, ids, kind, x, y, yaw, speed, accel, steer, length, width, lane, flags
):
    """One ActorStates message at out[pos:]; the position after it, or -1 when a float column
    holds NaN/inf, the columns differ in length or `out` is too small."""
    n = ids.shape[0]
    for a in (x, y, yaw, speed, accel, steer, length, width):
        if a.shape[0] != n:
            return -1
        for i in range(n):
            if not np.isfinite(a[i]):
                return -1
    if kind.shape[0] != n or lane.shape[0] != n or flags.shape[0] != n:
        return -1
    if out.shape[0] - pos < _STATES_FIXED_BYTES + _STATES_ROW_BYTES * n:
        return -1
    pos = _put_header(out, pos, step, t_s, n)
    pos = _put_packed_varints(out, pos, 0x22, ids, False)
    pos = _put_packed_varints(out, pos, 0x2A, kind, False)
    pos = _put_packed_doubles(out, pos, 0x32, x)
    pos = _put_packed_doubles(out, pos, 0x3A, y)
    pos = _put_packed_doubles(out, pos, 0x42, yaw)
    pos = _put_packed_doubles(out, pos, 0x4A, speed)
    pos = _put_packed_doubles(out, pos, 0x52, accel)
    pos = _put_packed_doubles(out, pos, 0x5A, steer)
    pos = _put_packed_doubles(out, pos, 0x62, length)
    pos = _put_packed_doubles(out, pos, 0x6A, width)
    pos = _put_packed_varints(out, pos, 0x72, lane, True)
    return _put_packed_varints(out, pos, 0x7A, flags, False)


@njit(cache=True)
def _write_lights(out, pos, step, t_s, ids, states):
    """One TrafficLights message (`n` = len(ids)) at out[pos:]; the position after it, or -1
    when ids and states differ in length or `out` is too small."""
    n = ids.shape[0]
    if states.shape[0] != n or out.shape[0] - pos < _LIGHTS_FIXED_BYTES + _LIGHTS_ROW_BYTES * n:
        return -1
    pos = _put_header(out, pos, step, t_s, n)
    pos = _put_packed_varints(out, pos, 0x22, ids, False)
    return _put_packed_varints(out, pos, 0x2A, states, False)


_STEP_SIG = (
    "UniTuple(int64, 2)(uint8[::1], int64, float64, int64[::1], int8[::1], float64[::1], "
    "float64[::1], float64[::1], float64[::1], float64[::1], float64[::1], float64[::1], "
    "float64[::1], int32[::1], uint32[::1], int32[::1], int8[::1], boolean)"
)


@njit(_STEP_SIG, cache=True)
def _step_kernel(
    out, step, t_s, ids, kind, x, y, yaw, speed, accel, steer, length, width, lane, flags,
    light_ids, light_states, with_lights,
):  # fmt: skip
    """ActorStates at out[0:a] and, `with_lights`, TrafficLights at out[a:b]: (a, b); -1 in
    place of a message that cannot be written (see `_write_states`, `_write_lights`)."""
    a = _write_states(
        out, 0, step, t_s, ids, kind, x, y, yaw, speed, accel, steer, length, width, lane, flags
    )
    if a < 0 or not with_lights:
        return a, -1
    return a, _write_lights(out, a, step, t_s, light_ids, light_states)


@njit("int64(uint8[::1], int64, float64, int32[::1], int8[::1])", cache=True)
def _lights_kernel(out, step, t_s, ids, states):
    """One TrafficLights message into `out`; its length or -1 (see `_write_lights`)."""
    return _write_lights(out, 0, step, t_s, ids, states)


_INT64_MIN, _INT64_MAX = -(1 << 63), (1 << 63) - 1
_NO_LIGHT_IDS = np.zeros(0, dtype=np.int32)
_NO_LIGHT_STATES = np.zeros(0, dtype=np.int8)


def step_bytes(
    step: int, t_s: float, states: ActorStates, lights: TrafficLights | None
) -> tuple[bytes | None, bytes | None]:
    """`sffaudit.ActorStates` and `sffaudit.TrafficLights` bytes of one step, in one kernel
    call. Either is None when the fast path cannot write it: columns not in their canonical
    dtypes (int64 id, int8 kind, float64 floats, int32 lane, uint32 flags; int32 light ids,
    int8 light states; contiguous), a float column with NaN/inf, or no `lights`. The caller
    then takes the protobuf path for it, which validates."""
    if not (_LITTLE_ENDIAN and _INT64_MIN <= step <= _INT64_MAX):
        return None, None
    s = states
    args = (s.id, s.kind, s.x, s.y, s.yaw, s.speed, s.accel, s.steer, s.length, s.width)
    try:
        size = _STATES_FIXED_BYTES + _STATES_ROW_BYTES * len(s.id)
        if lights is None:
            light_ids, light_states = _NO_LIGHT_IDS, _NO_LIGHT_STATES
        else:
            light_ids, light_states = lights.ids, lights.state
            size += _LIGHTS_FIXED_BYTES + _LIGHTS_ROW_BYTES * len(light_ids)
        out = np.empty(size, dtype=np.uint8)
        a, b = _step_kernel(
            out, step, t_s, *args, s.lane, s.flags, light_ids, light_states, lights is not None
        )
    except (TypeError, ValueError):  # no compiled kernel for these types: try each alone
        if lights is None:
            return None, None
        return states_bytes(step, t_s, states), lights_bytes(step, t_s, lights)
    view = memoryview(out)
    return (
        view[:a].tobytes() if a > 0 else None,
        view[a:b].tobytes() if b > 0 else None,
    )


def states_bytes(step: int, t_s: float, states: ActorStates) -> bytes | None:
    """`sffaudit.ActorStates` bytes, or None (see `step_bytes`)."""
    return step_bytes(step, t_s, states, None)[0]


def lights_bytes(step: int, t_s: float, lights: TrafficLights) -> bytes | None:
    """`sffaudit.TrafficLights` bytes, or None when ids/state are not contiguous int32/int8
    arrays of equal length (the caller then takes the protobuf path)."""
    if not (_LITTLE_ENDIAN and _INT64_MIN <= step <= _INT64_MAX):
        return None
    ids = lights.ids
    try:
        out = np.empty(_LIGHTS_FIXED_BYTES + _LIGHTS_ROW_BYTES * len(ids), dtype=np.uint8)
        size = _lights_kernel(out, step, t_s, ids, lights.state)
    except (TypeError, ValueError):  # no compiled kernel for these types
        return None
    return out[:size].tobytes() if size > 0 else None


# ----------------------------------------------------------------------------- Decision
_T_POLICY = struct.Struct("<BdB")  # t_s (field 2), tag of policy (field 3)
_CONTROLS = struct.Struct("<BdBdBdBdB")  # fields 4-7, tag of binding_actor (field 8)
_TAIL = struct.Struct("<BdBB4dBdB")  # rho (9), packed force (10), margin (11), tag of 12
_DOUBLE = struct.Struct("<d")


def _varint_loop(v: int) -> bytes:
    """Varint of a Python int in the int64 range (negative: 10 bytes); else ValueError."""
    if not _INT64_MIN <= v <= _INT64_MAX:
        raise ValueError(f"Value out of range: {v}")
    if v < 0:
        v += 1 << 64
    out = bytearray()
    while v >= 128:
        out.append((v & 0x7F) | 0x80)
        v >>= 7
    out.append(v)
    return bytes(out)


_SMALL_VARINTS = tuple(_varint_loop(v) for v in range(128))
_NEG_VARINTS = tuple(_varint_loop(v) for v in range(-128, 0))  # index -k is -k


def _varint(v: int) -> bytes:
    """`_varint_loop` with the common cases (small ids, -1, steps below 16384) looked up."""
    if 0 <= v < 128:
        return _SMALL_VARINTS[v]
    if 0 < v < 16384:
        return bytes(((v & 0x7F) | 0x80, v >> 7))
    if -128 <= v < 0:
        return _NEG_VARINTS[v]
    return _varint_loop(v)


def upb_map_order(key: bytes) -> tuple[int, ...]:
    """Sort key of upb's deterministic map order: bytewise, except that a key sorts after every
    key it is a prefix of ("ab" before "a"); the 256 sentinel does exactly that."""
    return (*key, 256)


@functools.lru_cache(maxsize=256)
def _terms_layout(keys: tuple[object, ...]) -> tuple[tuple[object, bytes], ...] | None:
    """For one set of term names: (name as given, bytes of its map entry up to the value) in
    the order protobuf writes them; an entry is tag 13, length, key (field 1), value tag
    (field 2). None when two names become the same string."""
    named = {str(k).encode("utf-8"): k for k in keys}
    if len(named) != len(keys):
        return None
    out = []
    for kb in sorted(named, key=upb_map_order):
        body_len = 1 + len(_varint(len(kb))) + len(kb) + 9
        head = b"\x6a" + _varint(body_len) + b"\x0a" + _varint(len(kb)) + kb + b"\x11"
        out.append((named[kb], head))
    return tuple(out)


def _terms_bytes(terms: Mapping[object, float]) -> list[bytes]:
    layout = _terms_layout(tuple(terms))
    if layout is None:  # names that collide as strings: the last one wins, as in protobuf
        return _terms_bytes({str(k): v for k, v in terms.items()})
    parts = []
    for key, head in layout:
        parts += (head, _DOUBLE.pack(float(terms[key])))
    return parts


@functools.lru_cache(maxsize=256)
def _text_field(text: str) -> bytes:
    """Length varint and UTF-8 bytes of a string field (policy names repeat: cached)."""
    raw = text.encode("utf-8")
    return _varint(len(raw)) + raw


def decision_bytes(decision: Decision, t_s: float) -> bytes:
    """`sffaudit.Decision` bytes (map `terms` in upb's deterministic order)."""
    d = decision
    force = tuple(d.force)
    if len(force) != 4:
        raise ValueError(f"Decision.force must have 4 components, got {len(force)}.")
    f0, f1, f2, f3 = force
    rationale = str(d.rationale).encode("utf-8")
    parts = [
        b"\x08",
        _varint(int(d.step)),
        _T_POLICY.pack(0x11, float(t_s), 0x1A),
        _text_field(str(d.policy)),
        _CONTROLS.pack(
            0x21,
            float(d.nominal_accel_mps2),
            0x29,
            float(d.nominal_steer_rad),
            0x31,
            float(d.accel_mps2),
            0x39,
            float(d.steer_rad),
            0x40,
        ),
        _varint(int(d.binding_actor)),
        _TAIL.pack(
            0x49,
            float(d.rho),
            0x52,
            32,
            float(f0),
            float(f1),
            float(f2),
            float(f3),
            0x59,
            float(d.margin),
            0x62,
        ),
        _varint(len(rationale)),
        rationale,
    ]
    if d.terms:
        parts += _terms_bytes(d.terms)
    return b"".join(parts)


# ----------------------------------------------------------------------------- decoders
@njit(cache=True)
def _get_varint(buf: np.ndarray, pos: int, end: int) -> tuple[int, int]:
    """(value as int64, position after it) of the varint at buf[pos]; position -1 when it runs
    past `end` or is longer than 10 bytes (protobuf rejects both)."""
    result = np.int64(0)
    shift = 0
    while shift < 70:
        if pos >= end:
            return np.int64(0), -1
        b = np.int64(buf[pos])
        pos += 1
        result |= (b & 0x7F) << shift
        if b < 0x80:
            return result, pos
        shift += 7
    return np.int64(0), -1


@njit(cache=True)
def _get_packed(buf: np.ndarray, pos: int, stop: int, out: np.ndarray, k: int, mode: int) -> int:
    """Varints of buf[pos:stop] -> out[k:] as protobuf reads them for mode 0 int64, 1 sint32
    (zigzag over the low 32 bits), 2 uint32 (low 32 bits), 3 int32 (low 32 bits, signed).
    Returns the next k, or -1 when a varint is longer than 10 bytes or runs past `stop`."""
    while pos < stop:
        b = np.int64(buf[pos])
        if b < 0x80:  # the common one-byte case
            v = b
            pos += 1
        else:
            v, pos = _get_varint(buf, pos, stop)
            if pos < 0:
                return -1
        if mode == 1:
            u = v & 0xFFFFFFFF
            v = (u >> 1) ^ -(u & 1)
        elif mode == 2:
            v = v & 0xFFFFFFFF
        elif mode == 3:
            v = v & 0xFFFFFFFF
            if v >= 0x80000000:
                v -= 0x100000000
        out[k] = v
        k += 1
    return k


_N_STATE_FIELDS = 16


@njit(cache=True)
def _scan_states_kernel(buf):
    """Concatenated ActorStates messages -> (ok, counts (16,), step, t_s, n, id, kind, x, y,
    yaw, speed, accel, steer, length, width, lane, flags). `counts[f]` is how many values of
    field f were read; ok is False for anything our encoder never writes (unknown fields,
    unpacked columns, other wire types) and for malformed bytes."""
    end = buf.shape[0]
    counts = np.zeros(_N_STATE_FIELDS, dtype=np.int64)
    fail = False
    # pass 1: walk the fields and count values
    pos = 0
    while pos < end:
        key, pos = _get_varint(buf, pos, end)
        if pos < 0:
            fail = True
            break
        field = key >> 3
        wire_type = key & 7
        if (field == 1 or field == 3) and wire_type == 0:
            _, pos = _get_varint(buf, pos, end)
            if pos < 0:
                fail = True
                break
            counts[field] += 1
        elif field == 2 and wire_type == 1:
            pos += 8
            counts[2] += 1
        elif 4 <= field <= 15 and wire_type == 2:
            length, pos = _get_varint(buf, pos, end)
            if pos < 0 or length < 0 or length > end - pos:
                fail = True
                break
            stop = pos + length
            if 6 <= field <= 13:
                if length % 8:
                    fail = True
                    break
                counts[field] += length // 8
            else:
                if length and buf[stop - 1] >= 0x80:
                    fail = True
                    break
                c = 0
                for i in range(pos, stop):
                    if buf[i] < 0x80:
                        c += 1
                counts[field] += c
            pos = stop
        else:
            fail = True
            break
    if pos > end:
        fail = True
    if fail:
        counts[:] = 0
    step = np.empty(counts[1], dtype=np.int64)
    t_s = np.empty(counts[2], dtype=np.float64)
    n = np.empty(counts[3], dtype=np.int64)
    ids = np.empty(counts[4], dtype=np.int64)
    kind = np.empty(counts[5], dtype=np.int64)
    width_max = max(counts[6:14].max(), 0)
    floats = np.empty(8 * width_max, dtype=np.float64)  # (8, width_max) row-major
    lane = np.empty(counts[14], dtype=np.int32)
    flags = np.empty(counts[15], dtype=np.uint32)
    if fail:
        return False, counts, step, t_s, n, ids, kind, floats, lane, flags
    # pass 2: the same walk, storing values
    filled = np.zeros(_N_STATE_FIELDS, dtype=np.int64)
    t_raw = t_s.view(np.uint8)
    f_raw = floats.view(np.uint8)
    row_bytes = width_max * 8
    pos = 0
    while pos < end:
        key, pos = _get_varint(buf, pos, end)
        field = key >> 3
        if field == 1:
            v, pos = _get_varint(buf, pos, end)
            step[filled[1]] = v
            filled[1] += 1
        elif field == 3:
            v, pos = _get_varint(buf, pos, end)
            n[filled[3]] = v & 0xFFFFFFFF
            filled[3] += 1
        elif field == 2:
            _copy_bytes(t_raw, 8 * filled[2], buf, pos, 8)
            pos += 8
            filled[2] += 1
        else:
            length, pos = _get_varint(buf, pos, end)
            stop = pos + length
            k = filled[field]
            if 6 <= field <= 13:
                _copy_bytes(f_raw, (field - 6) * row_bytes + 8 * k, buf, pos, length)
                k += length // 8
            elif field == 4:
                k = _get_packed(buf, pos, stop, ids, k, 0)
            elif field == 5:
                k = _get_packed(buf, pos, stop, kind, k, 3)
            elif field == 14:
                k = _get_packed(buf, pos, stop, lane, k, 1)
            else:
                k = _get_packed(buf, pos, stop, flags, k, 2)
            if k < 0:  # a varint longer than 10 bytes
                return False, counts, step, t_s, n, ids, kind, floats, lane, flags
            filled[field] = k
            pos = stop
    return True, counts, step, t_s, n, ids, kind, floats, lane, flags


def scan_states(data: bytes, n_messages: int) -> dict[str, np.ndarray] | None:
    """The concatenation of `n_messages` ActorStates payloads -> the columns of
    `codec.decode_states`, or None when the bytes are not laid out as our encoder writes them
    (every message with step, t_s and n, packed columns of sum(n) values each) or a value does
    not fit its column dtype; the caller then parses with protobuf."""
    if not _LITTLE_ENDIAN:
        return None
    buf = np.frombuffer(data, dtype=np.uint8)
    ok, counts, step, t_s, n, ids, kind, floats, lane, flags = _scan_states_kernel(buf)
    if not ok or not (counts[1] == counts[2] == counts[3] == n_messages):
        return None
    total = int(n.sum())
    if np.any(counts[4:16] != total):
        return None
    if kind.shape[0] and (kind.min() < -128 or kind.max() > 127):
        return None  # protobuf's path raises the OverflowError
    out = {"step": step, "t_s": t_s, "n": n, "id": ids, "kind": kind.astype(np.int8)}
    floats = floats.reshape(8, -1) if total else np.zeros((8, 0))
    for j, name in enumerate(("x", "y", "yaw", "speed", "accel", "steer", "length", "width")):
        out[name] = floats[j, :total]
    out["lane"] = lane
    out["flags"] = flags
    return out


@njit(cache=True)
def _get_double(buf: np.ndarray, pos: int, scratch: np.ndarray) -> float:
    """The little-endian double at buf[pos] (through `scratch`, a float64 array of one)."""
    _copy_bytes(scratch.view(np.uint8), 0, buf, pos, 8)
    return scratch[0]


_FNV_OFFSET = np.uint64(0xCBF29CE484222325)
_FNV_PRIME = np.uint64(0x100000001B3)


@njit(cache=True)
def _count_entries(buf, offsets):
    """Length-delimited field-13 records (terms entries) over all messages: the size of the
    entry arrays. Stops early in a malformed message; `_read_decision` then rejects it."""
    count = 0
    for m in range(offsets.shape[0] - 1):
        pos, end = offsets[m], offsets[m + 1]
        while 0 <= pos < end:
            key, pos = _get_varint(buf, pos, end)
            if pos < 0:
                break
            wire_type = key & 7
            if wire_type == 0:
                _, pos = _get_varint(buf, pos, end)
            elif wire_type == 1:
                pos += 8
            elif wire_type == 2:
                length, pos = _get_varint(buf, pos, end)
                if pos < 0 or length < 0 or length > end - pos:
                    break
                pos += length
                count += (key >> 3) == 13
            else:
                break
    return count


@njit(cache=True)
def _read_entry(buf, pos, stop, e, e_key, e_hash, e_value, scratch):
    """One terms entry in buf[pos:stop] (key: field 1 string, value: field 2 double; either
    may be absent or repeat, the last one wins) -> row e of the entry arrays. False when it
    holds anything else."""
    e_key[e, 0], e_key[e, 1] = pos, 0
    while pos < stop:
        tag, pos = _get_varint(buf, pos, stop)
        if pos < 0:
            return False
        if tag == 0x0A:
            length, pos = _get_varint(buf, pos, stop)
            if pos < 0 or length < 0 or length > stop - pos:
                return False
            e_key[e, 0], e_key[e, 1] = pos, length
            pos += length
        elif tag == 0x11 and pos + 8 <= stop:
            e_value[e] = _get_double(buf, pos, scratch)
            pos += 8
        else:
            return False
    h = _FNV_OFFSET
    for p in range(e_key[e, 0], e_key[e, 0] + e_key[e, 1]):
        h = (h ^ np.uint64(buf[p])) * _FNV_PRIME
    e_hash[e] = h
    return True


@njit(cache=True)
def _read_decision(buf, pos, end, m, e, ints, doubles, force, strings, slot, entries, scratch):
    """Message m in buf[pos:end] -> row m of the arrays and entry rows from e on (protobuf's
    rules: a scalar that repeats keeps its last value, force components append, packed or
    not). Returns the next free entry row, or -1 for a field Decision does not have or
    malformed bytes."""
    e_msg, e_key, e_hash, e_value = entries
    n_force = 0
    while pos < end:
        key, pos = _get_varint(buf, pos, end)
        if pos < 0:
            return -1
        field = key >> 3
        wire_type = key & 7
        if wire_type == 0 and (field == 1 or field == 8):
            v, pos = _get_varint(buf, pos, end)
            if pos < 0:
                return -1
            ints[m, 0 if field == 1 else 1] = v
        elif wire_type == 1 and 0 < field < 16 and (slot[field] >= 0 or field == 10):
            if pos + 8 > end:
                return -1
            if field == 10:  # one unpacked force component
                if n_force < 4:
                    force[m, n_force] = _get_double(buf, pos, scratch)
                n_force += 1
            else:
                doubles[m, slot[field]] = _get_double(buf, pos, scratch)
            pos += 8
        elif wire_type == 2 and (field == 3 or field == 10 or field == 12 or field == 13):
            length, pos = _get_varint(buf, pos, end)
            if pos < 0 or length < 0 or length > end - pos:
                return -1
            stop = pos + length
            if field == 3 or field == 12:  # policy, rationale
                j = 0 if field == 3 else 2
                strings[m, j], strings[m, j + 1] = pos, length
            elif field == 10:  # packed force components
                if length % 8:
                    return -1
                for p in range(pos, stop, 8):
                    if n_force < 4:
                        force[m, n_force] = _get_double(buf, p, scratch)
                    n_force += 1
            else:
                if e >= e_msg.shape[0] or not _read_entry(
                    buf, pos, stop, e, e_key, e_hash, e_value, scratch
                ):
                    return -1
                e_msg[e] = m
                e += 1
            pos = stop
        else:
            return -1
    return e


@njit(cache=True)
def _scan_decisions_kernel(buf, offsets):
    """Decision messages buf[offsets[m]:offsets[m + 1]] -> (ok, ints (T, 2) step and
    binding_actor, doubles (T, 7) t_s, nominal accel and steer, accel, steer, rho, margin,
    force (T, 4) NaN-padded, strings (T, 4) start and length of policy and rationale (-1:
    absent), and per terms entry: message, key (start, length), key hash (FNV-1a), value).
    ok is False for anything but the fields of sffaudit.Decision in their wire types."""
    t = offsets.shape[0] - 1
    scratch = np.empty(1, dtype=np.float64)
    ints = np.zeros((t, 2), dtype=np.int64)
    doubles = np.zeros((t, 7), dtype=np.float64)
    force = np.full((t, 4), np.nan)
    strings = np.full((t, 4), -1, dtype=np.int64)
    n_entries = _count_entries(buf, offsets)
    e_msg = np.full(n_entries, -1, dtype=np.int64)
    e_key = np.zeros((n_entries, 2), dtype=np.int64)
    e_hash = np.zeros(n_entries, dtype=np.uint64)
    e_value = np.zeros(n_entries, dtype=np.float64)
    entries = (e_msg, e_key, e_hash, e_value)
    slot = np.full(16, -1, dtype=np.int64)  # double field number -> column of `doubles`
    slot[2], slot[4], slot[5], slot[6], slot[7], slot[9], slot[11] = 0, 1, 2, 3, 4, 5, 6
    e = 0
    for m in range(t):
        e = _read_decision(
            buf, offsets[m], offsets[m + 1], m, e, ints, doubles, force, strings, slot, entries,
            scratch,
        )  # fmt: skip
        if e < 0:
            break
    ok = e == n_entries
    return ok, ints, doubles, force, strings, e_msg, e_key, e_hash, e_value


@njit(cache=True)
def _same_keys(buf, e_key, group, first):
    """True when every terms entry has the key bytes of its group's first entry (the FNV-1a
    hashes that grouped them did not collide)."""
    for e in range(group.shape[0]):
        r = first[group[e]]
        n = e_key[e, 1]
        if n != e_key[r, 1]:
            return False
        a, b = e_key[e, 0], e_key[r, 0]
        for i in range(n):
            if buf[a + i] != buf[b + i]:
                return False
    return True


_DECISION_DOUBLES = (
    "t_s",
    "nominal_accel_mps2",
    "nominal_steer_rad",
    "accel_mps2",
    "steer_rad",
    "rho",
    "margin",
)
_FORCE_COLUMNS = ("force_px", "force_py", "force_yaw", "force_v")


def scan_decisions(payloads: list[bytes]) -> dict[str, np.ndarray] | None:
    """Decision payloads -> the columns of `codec.decode_decisions` (`term.<name>` columns
    last, sorted by name, NaN where a decision lacks the term), or None when a message holds
    anything but the fields of sffaudit.Decision or a string is not UTF-8 (the caller then
    parses with protobuf, which either reads it or names the error)."""
    if not _LITTLE_ENDIAN:
        return None
    data = b"".join(payloads)
    buf = np.frombuffer(data, dtype=np.uint8)
    offsets = np.zeros(len(payloads) + 1, dtype=np.int64)
    np.cumsum([len(p) for p in payloads], out=offsets[1:])
    ok, ints, doubles, force, strings, e_msg, e_key, e_hash, e_value = _scan_decisions_kernel(
        buf, offsets
    )
    if not ok:
        return None
    try:
        policy = _strings(data, strings[:, 0], strings[:, 1])
        rationale = _strings(data, strings[:, 2], strings[:, 3])
        terms = _terms(data, buf, len(payloads), e_msg, e_key, e_hash, e_value)
    except UnicodeDecodeError:
        return None
    if terms is None:
        return None
    dbl = dict(zip(_DECISION_DOUBLES, doubles.T.copy(), strict=True))
    cols: dict[str, np.ndarray] = {"step": ints[:, 0].copy(), "t_s": dbl["t_s"]}
    cols["policy"] = policy
    for name in _DECISION_DOUBLES[1:5]:
        cols[name] = dbl[name]
    cols["binding_actor"] = ints[:, 1].copy()
    cols["rho"] = dbl["rho"]
    cols.update(zip(_FORCE_COLUMNS, force.T.copy(), strict=True))
    cols["margin"] = dbl["margin"]
    cols["rationale"] = rationale
    cols.update(terms)
    return cols


def _strings(data: bytes, start: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Object array of the UTF-8 strings data[start:start + length] ("" where start < 0);
    repeated values are decoded once."""
    seen: dict[bytes, str] = {b"": ""}
    out = []
    for a, n in zip(start.tolist(), length.tolist(), strict=True):
        raw = data[a : a + n] if a >= 0 else b""
        text = seen.get(raw)
        if text is None:
            text = seen[raw] = raw.decode("utf-8")
        out.append(text)
    return np.array(out, dtype=object)


def _terms(
    data: bytes,
    buf: np.ndarray,
    t: int,
    e_msg: np.ndarray,
    e_key: np.ndarray,
    e_hash: np.ndarray,
    e_value: np.ndarray,
) -> dict[str, np.ndarray] | None:
    """`term.<name>` columns (T,) from the terms entries, grouped by key hash; None when two
    keys share a hash (the caller falls back)."""
    if e_msg.shape[0] == 0:
        return {}
    _, first, group = np.unique(e_hash, return_index=True, return_inverse=True)
    if not _same_keys(buf, e_key, group, first):
        return None
    names = [data[a : a + n].decode("utf-8") for a, n in e_key[first].tolist()]
    out = {}
    for g in sorted(range(len(names)), key=names.__getitem__):
        col = np.full(t, np.nan)
        pick = group == g
        col[e_msg[pick]] = e_value[pick]  # a key twice in one message: the last one wins
        out[f"term.{names[g]}"] = col
    return out
