"""`sffaudit.ActorStates` and `sffaudit.TrafficLights` on the wire: `step_bytes` writes both
messages of one step in one numba call, `scan_states` reads many ActorStates payloads at once
into numpy columns (see the package docstring for the contract)."""

from __future__ import annotations

import numpy as np
from numba import njit

from sffaudit.log.types import ActorStates, TrafficLights
from sffaudit.log.wire.primitives import (
    INT64_MAX,
    INT64_MIN,
    LITTLE_ENDIAN,
    copy_bytes,
    get_packed,
    get_varint,
    put_packed_doubles,
    put_packed_varints,
    put_varint,
)


@njit(cache=True)
def _put_header(out: np.ndarray, pos: int, step: int, t_s: float, n: int) -> int:
    """Fields 1-3 shared by ActorStates and TrafficLights: step (int64), t_s (double), n."""
    out[pos] = 0x08
    pos = put_varint(out, pos + 1, step)
    out[pos] = 0x11
    tbuf = np.empty(1, dtype=np.float64)
    tbuf[0] = t_s
    copy_bytes(out, pos + 1, tbuf.view(np.uint8), 0, 8)
    out[pos + 9] = 0x18
    return put_varint(out, pos + 10, n)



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
    pos = put_packed_varints(out, pos, 0x22, ids, False)
    pos = put_packed_varints(out, pos, 0x2A, kind, False)
    pos = put_packed_doubles(out, pos, 0x32, x)
    pos = put_packed_doubles(out, pos, 0x3A, y)
    pos = put_packed_doubles(out, pos, 0x42, yaw)
    pos = put_packed_doubles(out, pos, 0x4A, speed)
    pos = put_packed_doubles(out, pos, 0x52, accel)
    pos = put_packed_doubles(out, pos, 0x5A, steer)
    pos = put_packed_doubles(out, pos, 0x62, length)
    pos = put_packed_doubles(out, pos, 0x6A, width)
    pos = put_packed_varints(out, pos, 0x72, lane, True)
    return put_packed_varints(out, pos, 0x7A, flags, False)


@njit(cache=True)
def _write_lights(out, pos, step, t_s, ids, states):
    """One TrafficLights message (`n` = len(ids)) at out[pos:]; the position after it, or -1
    when ids and states differ in length or `out` is too small."""
    n = ids.shape[0]
    if states.shape[0] != n or out.shape[0] - pos < _LIGHTS_FIXED_BYTES + _LIGHTS_ROW_BYTES * n:
        return -1
    pos = _put_header(out, pos, step, t_s, n)
    pos = put_packed_varints(out, pos, 0x22, ids, False)
    return put_packed_varints(out, pos, 0x2A, states, False)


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
    if not (LITTLE_ENDIAN and INT64_MIN <= step <= INT64_MAX):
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
    if not (LITTLE_ENDIAN and INT64_MIN <= step <= INT64_MAX):
        return None
    ids = lights.ids
    try:
        out = np.empty(_LIGHTS_FIXED_BYTES + _LIGHTS_ROW_BYTES * len(ids), dtype=np.uint8)
        size = _lights_kernel(out, step, t_s, ids, lights.state)
    except (TypeError, ValueError):  # no compiled kernel for these types
        return None
    return out[:size].tobytes() if size > 0 else None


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
        key, pos = get_varint(buf, pos, end)
        if pos < 0:
            fail = True
            break
        field = key >> 3
        wire_type = key & 7
        if (field == 1 or field == 3) and wire_type == 0:
            _, pos = get_varint(buf, pos, end)
            if pos < 0:
                fail = True
                break
            counts[field] += 1
        elif field == 2 and wire_type == 1:
            pos += 8
            counts[2] += 1
        elif 4 <= field <= 15 and wire_type == 2:
            length, pos = get_varint(buf, pos, end)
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
        key, pos = get_varint(buf, pos, end)
        field = key >> 3
        if field == 1:
            v, pos = get_varint(buf, pos, end)
            step[filled[1]] = v
            filled[1] += 1
        elif field == 3:
            v, pos = get_varint(buf, pos, end)
            n[filled[3]] = v & 0xFFFFFFFF
            filled[3] += 1
        elif field == 2:
            copy_bytes(t_raw, 8 * filled[2], buf, pos, 8)
            pos += 8
            filled[2] += 1
        else:
            length, pos = get_varint(buf, pos, end)
            stop = pos + length
            k = filled[field]
            if 6 <= field <= 13:
                copy_bytes(f_raw, (field - 6) * row_bytes + 8 * k, buf, pos, length)
                k += length // 8
            elif field == 4:
                k = get_packed(buf, pos, stop, ids, k, 0)
            elif field == 5:
                k = get_packed(buf, pos, stop, kind, k, 3)
            elif field == 14:
                k = get_packed(buf, pos, stop, lane, k, 1)
            else:
                k = get_packed(buf, pos, stop, flags, k, 2)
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
    if not LITTLE_ENDIAN:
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
