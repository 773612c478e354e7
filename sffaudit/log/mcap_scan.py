"""The records inside an MCAP chunk, walked by one numba kernel instead of a Python loop.

A 5000-step run holds about 16,000 message records; reading their headers one by one in Python
cost more than decompressing the chunks. `chunk_records` returns every record's opcode, body
span and (for messages) channel id as arrays, and stops at the first record that is cut short,
runs past the chunk or is a message too short to hold its header, saying which.
"""

from __future__ import annotations

import numpy as np
from numba import njit

OPCODE_MESSAGE = 0x05
MESSAGE_HEADER_BYTES = 22  # channel u16, sequence u32, log time u64, publish time u64

OK = 0
CUT_IN_HEADER = 1  # the chunk ends inside a record's opcode and length
RUNS_PAST = 2  # a record's length runs past the chunk
SHORT_MESSAGE = 3  # a message record shorter than its fixed header


@njit(cache=True)
def _walk(data):
    """Count the records, then fill (opcode, body start, body stop, channel id) arrays."""
    end = data.shape[0]
    status = OK
    count = 0
    pos = 0
    while pos < end:
        if pos + 9 > end:
            status = CUT_IN_HEADER
            break
        length = np.int64(0)
        for i in range(8):
            length |= np.int64(data[pos + 1 + i]) << (8 * i)
        if length < 0 or length > end - pos - 9:
            status = RUNS_PAST
            break
        if data[pos] == OPCODE_MESSAGE and length < MESSAGE_HEADER_BYTES:
            status = SHORT_MESSAGE
            break
        count += 1
        pos += 9 + length
    opcode = np.empty(count, dtype=np.uint8)
    start = np.empty(count, dtype=np.int64)
    stop = np.empty(count, dtype=np.int64)
    channel = np.zeros(count, dtype=np.int64)
    pos = 0
    for r in range(count):
        length = np.int64(0)
        for i in range(8):
            length |= np.int64(data[pos + 1 + i]) << (8 * i)
        op = data[pos]
        opcode[r] = op
        start[r] = pos + 9
        stop[r] = pos + 9 + length
        if op == OPCODE_MESSAGE:
            channel[r] = np.int64(data[pos + 9]) | (np.int64(data[pos + 10]) << 8)
        pos += 9 + length
    return status, opcode, start, stop, channel


def chunk_records(
    data: bytes,
) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(status, opcode (R,) uint8, body start (R,), body stop (R,), channel id (R,) int64, 0
    for records other than messages) of the records in `data`, a chunk's decompressed inside.
    The R records are those before the first problem; `status` names it (`OK` if none)."""
    status, opcode, start, stop, channel = _walk(np.frombuffer(data, dtype=np.uint8))
    return int(status), opcode, start, stop, channel
