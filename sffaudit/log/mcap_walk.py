"""One pass over an MCAP file in memory, record by record in file order: `scan_mcap(data, where)`.

The same pass reads a complete file and one cut short by a hard kill: it opens every chunk
(decompress, CRC check) and stops at the footer or at the first record that runs past the end of
the file, so a truncated file yields every whole chunk before the cut (inside a chunk, one numba
kernel walks the record headers: `mcap_scan`). Every length allocated for is bounded by the file
size; a malformed record raises `LogFormatError` naming the file and the byte offset.

Budget per file: all chunks together may inflate to at most `_MAX_RATIO` times the file size
plus `_SLACK_BYTES` (our zstd logs inflate about 6x), the walk may take at most
`_BASE_BUDGET_S` plus `_BUDGET_S_PER_MB` per MB of file of CPU time, counted from the end of the
first chunk (which may compile the chunk kernel; a 12 MB run takes about 0.5 s), and the
chunks may hold at most `_MAX_SCHEMA_CHANNEL_RECORDS` schema and channel records (a log has a
dozen); records of reserved opcode 0 are refused, others that are not schema, channel or
message are skipped without a Python loop.
"""

from __future__ import annotations

import io
import struct
import time
import zlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Footer, Header, Metadata, Schema, Statistics

from sffaudit.errors import LogFormatError
from sffaudit.log import mcap_scan

MAGIC = bytes([137, 77, 67, 65, 80, 48, 13, 10])
"""The 8 bytes that open and close every MCAP file."""
_RECORD_HEAD = struct.Struct("<BQ")  # opcode, record length
_SLACK_BYTES = 16 << 20
_MAX_RATIO = 64  # the chunks may inflate to at most this many times the file size (+ slack)
_BASE_BUDGET_S = 20.0
_BUDGET_S_PER_MB = 2.0
_MAX_SCHEMA_CHANNEL_RECORDS = 65_536


@dataclass
class McapScan:
    """What one pass found; `messages[channel_id]` lists payloads in file order."""

    header: Header | None = None
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: dict[int, list[bytes]] = field(default_factory=dict)
    statistics: Statistics | None = None
    chunks: int = 0
    complete: bool = False  # footer and closing magic read, summary present
    stop_offset: int = -1  # byte offset where the file ended early (-1: read to its end)
    inflated_bytes: int = 0  # sum of the chunks' decompressed sizes so far
    schema_channel_records: int = 0


def _record(cls: Any, body: bytes) -> Any:
    return cls.read(ReadDataStream(io.BytesIO(body)))


def _open_chunk(body: bytes, limit: int, where: str) -> bytes:
    """A Chunk record's body -> its decompressed, CRC-checked inner records."""
    # start u64, end u64, uncompressed_size u64, crc u32, compression str, records (u64 + bytes)
    if len(body) < 32:
        raise LogFormatError(f"{where}: a chunk record is too short.")
    size, crc, clen = struct.unpack_from("<QII", body, 16)
    pos = 32 + clen
    if pos + 8 > len(body):
        raise LogFormatError(f"{where}: a chunk record is malformed.")
    compression = body[32:pos].decode("utf-8", "replace")
    (rlen,) = struct.unpack_from("<Q", body, pos)
    records = body[pos + 8 : pos + 8 + rlen]
    if len(records) != rlen:
        raise LogFormatError(f"{where}: a chunk's data is shorter than it declares.")
    if size > limit:
        raise LogFormatError(
            f"{where}: a chunk declares {size} bytes, more than the file's decompression "
            "budget allows."
        )
    if compression == "zstd":
        try:
            if zstandard.frame_content_size(records) > limit:
                raise LogFormatError(f"{where}: a chunk declares an impossible size.")
            data = zstandard.ZstdDecompressor().decompress(records, max_output_size=size)
        except zstandard.ZstdError:
            raise LogFormatError(f"{where}: a chunk's zstd data is corrupt.") from None
    elif compression == "":
        data = records
    else:
        raise LogFormatError(f"{where}: chunk compression {compression!r} is not supported.")
    if len(data) != size:
        raise LogFormatError(f"{where}: a chunk inflates to {len(data)} bytes, not {size}.")
    if crc and zlib.crc32(data) != crc:
        raise LogFormatError(f"{where}: a chunk fails its CRC check; the file is corrupt.")
    return data


def _walk_records(data: bytes, scan: McapScan, where: str) -> None:
    """Schema, Channel and Message records in `data` (a chunk's inside) -> `scan`, in order."""
    status, opcode, start, stop, channel = mcap_scan.chunk_records(data)
    if np.any(opcode == 0):
        raise LogFormatError(f"{where}: a chunk holds a record of opcode 0, which MCAP reserves.")
    is_message = opcode == Opcode.MESSAGE
    others = np.flatnonzero((opcode == Opcode.SCHEMA) | (opcode == Opcode.CHANNEL)).tolist()
    scan.schema_channel_records += len(others)
    if scan.schema_channel_records > _MAX_SCHEMA_CHANNEL_RECORDS:
        raise LogFormatError(
            f"{where}: the file holds more than {_MAX_SCHEMA_CHANNEL_RECORDS} schema and "
            "channel records; it is not a recording."
        )
    first = 0
    for r in [*others, opcode.shape[0]]:  # runs of messages between schemas and channels
        run = slice(first, r)
        if r > first and is_message[run].all():
            _add_messages(data, scan, where, start[run], stop[run], channel[run])
        elif r > first and is_message[run].any():  # skip records of other opcodes
            pick = np.flatnonzero(is_message[run]) + first
            _add_messages(data, scan, where, start[pick], stop[pick], channel[pick])
        if r < opcode.shape[0]:
            body = data[int(start[r]) : int(stop[r])]
            if opcode[r] == Opcode.SCHEMA:
                schema = _record(Schema, body)
                scan.schemas[schema.id] = schema
            elif opcode[r] == Opcode.CHANNEL:
                ch = _record(Channel, body)
                scan.channels[ch.id] = ch
        first = r + 1
    if status == mcap_scan.CUT_IN_HEADER:
        raise LogFormatError(f"{where}: a chunk ends inside a record header.")
    if status == mcap_scan.RUNS_PAST:
        raise LogFormatError(f"{where}: a record inside a chunk runs past the chunk.")
    if status == mcap_scan.SHORT_MESSAGE:
        raise LogFormatError(f"{where}: a message record is too short.")


def _add_messages(
    data: bytes,
    scan: McapScan,
    where: str,
    start: np.ndarray,
    stop: np.ndarray,
    channel: np.ndarray,
) -> None:
    """A run of message records (body spans, channel ids) -> payload lists per channel."""
    ids = np.unique(channel).tolist()
    unknown = [c for c in ids if c not in scan.messages and c not in scan.channels]
    if unknown:
        c = int(channel[np.isin(channel, unknown)][0])
        raise LogFormatError(f"{where}: a message names unknown channel {c}.")
    payload_start = start + mcap_scan.MESSAGE_HEADER_BYTES
    for c in ids:
        box = scan.messages.setdefault(c, [])
        if len(ids) == 1:
            spans = zip(payload_start.tolist(), stop.tolist(), strict=True)
        else:
            pick = channel == c
            spans = zip(payload_start[pick].tolist(), stop[pick].tolist(), strict=True)
        box.extend([data[a:b] for a, b in spans])


def scan_mcap(data: bytes, where: str) -> McapScan:
    """Walk a whole MCAP file in `data`; `where` names it in errors. An early end is not an
    error here: `stop_offset` says where the data stopped."""
    if not data:
        raise LogFormatError(f"{where} is empty, not an MCAP recording; re-record the run.")
    if data[:8] != MAGIC:
        raise LogFormatError(f"{where} is not an MCAP file (it does not start with MCAP magic).")
    scan = McapScan()
    limit = _MAX_RATIO * len(data) + _SLACK_BYTES
    budget_s = _BASE_BUDGET_S + _BUDGET_S_PER_MB * len(data) / 2**20
    deadline = float("inf")  # set once the first chunk is walked
    pos, end = 8, len(data)
    in_summary = False
    while True:
        if pos + 9 > end:
            scan.stop_offset = pos
            return scan
        opcode, length = _RECORD_HEAD.unpack_from(data, pos)
        stop = pos + 9 + length
        if stop > end:  # cut short here, or a length no file of this size can hold
            scan.stop_offset = pos
            return scan
        body = data[pos + 9 : stop]
        at = f"{where} (record at byte {pos})"
        try:
            if opcode == Opcode.CHUNK:
                inner = _open_chunk(body, limit - scan.inflated_bytes, at)
                scan.inflated_bytes += len(inner)
                _walk_records(inner, scan, at)
                scan.chunks += 1
                if scan.chunks == 1:
                    deadline = time.process_time() + budget_s
                elif time.process_time() > deadline:
                    raise LogFormatError(
                        f"{at}: reading the file takes longer than its budget of "
                        f"{budget_s:.0f} s of CPU time; it is not a recording of this size."
                    )
            elif opcode == Opcode.HEADER:
                scan.header = _record(Header, body)
            elif opcode == Opcode.METADATA:
                md = _record(Metadata, body)
                scan.metadata[md.name] = dict(md.metadata)
            elif opcode == Opcode.ATTACHMENT:
                att = _record(Attachment, body)
                scan.attachments[att.name] = bytes(att.data)
            elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL) or (
                opcode == Opcode.MESSAGE and not in_summary
            ):
                # outside a chunk; the summary repeats schemas and channels (and holds the only
                # copy when a channel never got a message)
                _walk_records(data[pos:stop], scan, at)
            elif opcode == Opcode.DATA_END:
                in_summary = True
            elif opcode == Opcode.STATISTICS:
                scan.statistics = _record(Statistics, body)
            elif opcode == Opcode.FOOTER:
                footer: Footer = _record(Footer, body)
                closed = data[stop : stop + 8] == MAGIC
                scan.complete = closed and footer.summary_start != 0
                scan.stop_offset = -1 if closed else stop
                return scan
        except LogFormatError:
            raise
        except (McapError, struct.error, UnicodeDecodeError, ValueError, KeyError,
                OverflowError) as exc:  # a length past any index: OverflowError
            raise LogFormatError(f"{at}: the record is malformed ({exc}).") from None
        pos = stop
