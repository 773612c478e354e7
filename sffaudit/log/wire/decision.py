"""`sffaudit.Decision` on the wire: `decision_bytes` writes one message (struct, no numba),
`scan_decisions` reads many payloads at once into columns, strings and terms (see the package
docstring for the contract)."""

from __future__ import annotations

import functools
import struct
from collections.abc import Mapping

import numpy as np
from numba import njit

from sffaudit.log.types import Decision
from sffaudit.log.validate import check_term_keys
from sffaudit.log.wire.primitives import (
    INT64_MAX,
    INT64_MIN,
    LITTLE_ENDIAN,
    get_double,
    get_varint,
)

_T_POLICY = struct.Struct("<BdB")  # t_s (field 2), tag of policy (field 3)
_CONTROLS = struct.Struct("<BdBdBdBdB")  # fields 4-7, tag of binding_actor (field 8)
_TAIL = struct.Struct("<BdBB4dBdB")  # rho (9), packed force (10), margin (11), tag of 12
_DOUBLE = struct.Struct("<d")


def _varint_loop(v: int) -> bytes:
    """Varint of a Python int in the int64 range (negative: 10 bytes); else ValueError."""
    if not INT64_MIN <= v <= INT64_MAX:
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


def varint(v: int) -> bytes:
    """Protobuf varint of `v` (also the Foxglove scene encoder's): `_varint_loop` with the
    common cases (small ids, -1, steps below 16384) looked up."""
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
        body_len = 1 + len(varint(len(kb))) + len(kb) + 9
        head = b"\x6a" + varint(body_len) + b"\x0a" + varint(len(kb)) + kb + b"\x11"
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
    return varint(len(raw)) + raw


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
        varint(int(d.step)),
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
        varint(int(d.binding_actor)),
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
        varint(len(rationale)),
        rationale,
    ]
    if d.terms:
        parts += _terms_bytes(d.terms)
    return b"".join(parts)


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
            key, pos = get_varint(buf, pos, end)
            if pos < 0:
                break
            wire_type = key & 7
            if wire_type == 0:
                _, pos = get_varint(buf, pos, end)
            elif wire_type == 1:
                pos += 8
            elif wire_type == 2:
                length, pos = get_varint(buf, pos, end)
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
        tag, pos = get_varint(buf, pos, stop)
        if pos < 0:
            return False
        if tag == 0x0A:
            length, pos = get_varint(buf, pos, stop)
            if pos < 0 or length < 0 or length > stop - pos:
                return False
            e_key[e, 0], e_key[e, 1] = pos, length
            pos += length
        elif tag == 0x11 and pos + 8 <= stop:
            e_value[e] = get_double(buf, pos, scratch)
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
        key, pos = get_varint(buf, pos, end)
        if pos < 0:
            return -1
        field = key >> 3
        wire_type = key & 7
        if wire_type == 0 and (field == 1 or field == 8):
            v, pos = get_varint(buf, pos, end)
            if pos < 0:
                return -1
            ints[m, 0 if field == 1 else 1] = v
        elif wire_type == 1 and 0 < field < 16 and (slot[field] >= 0 or field == 10):
            if pos + 8 > end:
                return -1
            if field == 10:  # one unpacked force component
                if n_force < 4:
                    force[m, n_force] = get_double(buf, pos, scratch)
                n_force += 1
            else:
                doubles[m, slot[field]] = get_double(buf, pos, scratch)
            pos += 8
        elif wire_type == 2 and (field == 3 or field == 10 or field == 12 or field == 13):
            length, pos = get_varint(buf, pos, end)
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
                        force[m, n_force] = get_double(buf, p, scratch)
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


def scan_decisions(
    payloads: list[bytes], what: str = "/ego/decision"
) -> dict[str, np.ndarray] | None:
    """Decision payloads -> the columns of `codec.decode_decisions` (`term.<name>` columns
    last, sorted by name, NaN where a decision lacks the term), or None when a message holds
    anything but the fields of sffaudit.Decision or a string is not UTF-8 (the caller then
    parses with protobuf, which either reads it or names the error). More distinct term names
    than `validate.check_term_keys` allows raise `LogFormatError` naming `what`."""
    if not LITTLE_ENDIAN:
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
        terms = _terms(data, buf, len(payloads), e_msg, e_key, e_hash, e_value, what)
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
    what: str,
) -> dict[str, np.ndarray] | None:
    """`term.<name>` columns (T,) from the terms entries, grouped by key hash; None when two
    keys share a hash (the caller falls back)."""
    if e_msg.shape[0] == 0:
        return {}
    _, first, group = np.unique(e_hash, return_index=True, return_inverse=True)
    check_term_keys(first.shape[0], e_msg.shape[0], t, what)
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
