"""Protobuf wire primitives shared by the message codecs: varints, packed fields and raw bytes,
written into and read from uint8 buffers by numba kernels."""

from __future__ import annotations

import sys

import numpy as np
from numba import njit

LITTLE_ENDIAN = sys.byteorder == "little"  # packed doubles are little-endian on the wire
INT64_MIN, INT64_MAX = -(1 << 63), (1 << 63) - 1


@njit(cache=True)
def varint_size(v: int) -> int:
    """Bytes of the varint of int64 `v` (negative values take 10)."""
    if v < 0:
        return 10
    n = 1
    while v >= 128:
        v >>= 7
        n += 1
    return n


@njit(cache=True)
def put_varint(out: np.ndarray, pos: int, v: int) -> int:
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
def copy_bytes(dst: np.ndarray, at: int, src: np.ndarray, start: int, n: int) -> None:
    """dst[at:at + n] = src[start:start + n]. Loop indices over slice views are known to be
    non-negative, so numba drops its wraparound checks and LLVM vectorises the loop (an order
    of magnitude faster than indexing with `at + i`, and faster than slice assignment)."""
    d = dst[at : at + n]
    s = src[start : start + n]
    for i in range(n):
        d[i] = s[i]


@njit(cache=True)
def packed_varints_size(a: np.ndarray, zigzag: bool) -> int:
    """Payload bytes of a packed varint column (sint32 columns zigzag-encoded)."""
    s = 0
    for i in range(a.shape[0]):
        v = np.int64(a[i])
        if zigzag:
            v = (v << 1) ^ (v >> 63)
        s += varint_size(v)
    return s


@njit(cache=True)
def put_packed_varints(out: np.ndarray, pos: int, tag: int, a: np.ndarray, zigzag: bool) -> int:
    """A packed varint field (omitted when `a` is empty) at out[pos]; the position after it."""
    size = packed_varints_size(a, zigzag)
    if size == 0:
        return pos
    out[pos] = tag
    pos = put_varint(out, pos + 1, size)
    for i in range(a.shape[0]):
        v = np.int64(a[i])
        if zigzag:
            v = (v << 1) ^ (v >> 63)
        pos = put_varint(out, pos, v)
    return pos


@njit(cache=True)
def put_packed_doubles(out: np.ndarray, pos: int, tag: int, a: np.ndarray) -> int:
    """A packed double field (omitted when `a` is empty) at out[pos]; the position after it."""
    n = a.shape[0]
    if n == 0:
        return pos
    out[pos] = tag
    pos = put_varint(out, pos + 1, 8 * n)
    copy_bytes(out, pos, a.view(np.uint8), 0, 8 * n)
    return pos + 8 * n


@njit(cache=True)
def get_varint(buf: np.ndarray, pos: int, end: int) -> tuple[int, int]:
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
def get_packed(buf: np.ndarray, pos: int, stop: int, out: np.ndarray, k: int, mode: int) -> int:
    """Varints of buf[pos:stop] -> out[k:] as protobuf reads them for mode 0 int64, 1 sint32
    (zigzag over the low 32 bits), 2 uint32 (low 32 bits), 3 int32 (low 32 bits, signed).
    Returns the next k, or -1 when a varint is longer than 10 bytes or runs past `stop`."""
    while pos < stop:
        b = np.int64(buf[pos])
        if b < 0x80:  # the common one-byte case
            v = b
            pos += 1
        else:
            v, pos = get_varint(buf, pos, stop)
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


@njit(cache=True)
def get_double(buf: np.ndarray, pos: int, scratch: np.ndarray) -> float:
    """The little-endian double at buf[pos] (through `scratch`, a float64 array of one)."""
    copy_bytes(scratch.view(np.uint8), 0, buf, pos, 8)
    return scratch[0]
