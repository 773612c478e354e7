"""McapWriter: the subset of `mcap.writer.Writer` that RunWriter uses, with a cheap message path.

`mcap.writer.Writer` (mcap 1.6) builds a dataclass and several small writes per message, about
20 us of Python each. Here a message is one precompiled struct and two list appends (the chunk
is joined once when it closes), its index entry two more; times, counts and indexes are settled
once per chunk. For the same calls and the same `chunk_size` the output is byte-identical to
mcap's Writer with `compression=ZSTD` (or NONE) and its defaults (all indexes, repeated schemas
and channels, statistics, summary offsets, chunk and summary CRCs, no data-section CRC):
tests/log/test_mcap_fast.py compares the two.

Mirrored details: a chunk holds the schema and channel records registered while it was open and
is closed once its uncompressed size exceeds `chunk_size` after a record is added; a chunk
without messages is never written (its schemas and channels then live in the summary only);
zstd is `zstandard.compress` at its default level 3 over the whole chunk; metadata and
attachments go straight to the file, before the open chunk. Each chunk, with its message
indexes, is written and flushed to the file as it closes, so a hard kill loses at most the
open chunk.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Mapping
from typing import IO

import zstandard

from sffaudit.log.mcap_walk import MAGIC

ZSTD_LEVEL = 3  # zstandard.compress's default, which mcap's Writer uses

_OP_HEADER = 0x01
_OP_FOOTER = 0x02
_OP_SCHEMA = 0x03
_OP_CHANNEL = 0x04
_OP_MESSAGE = 0x05
_OP_CHUNK = 0x06
_OP_MESSAGE_INDEX = 0x07
_OP_CHUNK_INDEX = 0x08
_OP_ATTACHMENT = 0x09
_OP_ATTACHMENT_INDEX = 0x0A
_OP_STATISTICS = 0x0B
_OP_METADATA = 0x0C
_OP_METADATA_INDEX = 0x0D
_OP_SUMMARY_OFFSET = 0x0E
_OP_DATA_END = 0x0F

_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, length, channel, sequence, log, publish time
_MESSAGE_HEAD = 22  # channel u16 + sequence u32 + two u64 times
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_RECORD = struct.Struct("<BQ")
_CHUNK_HEAD = struct.Struct("<QQQI")  # start, end, uncompressed size, uncompressed crc
_ID_U64 = struct.Struct("<HQ")
_SUMMARY_OFFSET = struct.Struct("<BQBQQ")  # record header, group opcode, start, length


def _str(s: str) -> bytes:
    b = s.encode()
    return _U32.pack(len(b)) + b


def _record(opcode: int, body: bytes) -> bytes:
    return _RECORD.pack(opcode, len(body)) + body


def _string_map(d: Mapping[str, str]) -> bytes:
    body = b"".join(_str(k) + _str(v) for k, v in d.items())
    return _U32.pack(len(body)) + body


class McapWriter:
    """Write MCAP to `stream` (binary, positioned where the file starts or continues).

    Methods mirror `mcap.writer.Writer`: `start`, `add_metadata`, `add_attachment`,
    `register_schema`, `register_channel`, `add_message`, `finish`. `compression` is "zstd" or
    "" (none). `chunk_size` [bytes] of uncompressed records closes a chunk.
    """

    def __init__(self, stream: IO[bytes], chunk_size: int = 1 << 20, compression: str = "zstd"):
        if compression not in ("zstd", ""):
            raise ValueError(f"compression must be 'zstd' or '', not {compression!r}")
        self._stream = stream
        self._pos = stream.tell()
        self._chunk_size = int(chunk_size)
        self._compression = compression
        self._zstd = zstandard.ZstdCompressor(level=ZSTD_LEVEL) if compression else None
        # the open chunk's records as parts (joined once when it closes) and their total size
        self._chunk: list[bytes] = []
        self._chunk_bytes = 0
        # channel id -> flat [log_time, offset, log_time, offset, ...] of the open chunk,
        # in order of each channel's first message in the chunk (the message index order)
        self._index: dict[int, list[int]] = {}
        self._schemas: list[bytes] = []  # Schema records, by id
        self._channels: list[bytes] = []  # Channel records, by id
        self._message_counts: dict[int, int] = {}  # in order of first message in the file
        self._message_count = 0
        self._start_time = 0
        self._end_time = 0
        self._chunk_indexes: list[bytes] = []
        self._attachment_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._attachment_count = 0
        self._metadata_count = 0

    # ------------------------------------------------------------------ direct records
    def _write(self, data: bytes | bytearray) -> None:
        self._stream.write(data)
        self._pos += len(data)

    def start(self, profile: str = "", library: str = "") -> None:
        self._write(MAGIC)
        self._write(_record(_OP_HEADER, _str(profile) + _str(library)))

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        rec = _record(_OP_METADATA, _str(name) + _string_map(data))
        self._metadata_indexes.append(
            _record(_OP_METADATA_INDEX, _U64.pack(self._pos) + _U64.pack(len(rec)) + _str(name))
        )
        self._metadata_count += 1
        self._write(rec)

    def add_attachment(
        self, create_time: int, log_time: int, name: str, media_type: str, data: bytes
    ) -> None:
        body = (
            _U64.pack(log_time)
            + _U64.pack(create_time)
            + _str(name)
            + _str(media_type)
            + _U64.pack(len(data))
            + bytes(data)
        )
        body += _U32.pack(zlib.crc32(body))
        rec = _record(_OP_ATTACHMENT, body)
        self._attachment_indexes.append(
            _record(
                _OP_ATTACHMENT_INDEX,
                _U64.pack(self._pos)
                + _U64.pack(len(rec))
                + _U64.pack(log_time)
                + _U64.pack(create_time)
                + _U64.pack(len(data))
                + _str(name)
                + _str(media_type),
            )
        )
        self._attachment_count += 1
        self._write(rec)

    # ------------------------------------------------------------------ chunked records
    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema_id = len(self._schemas) + 1
        rec = _record(
            _OP_SCHEMA,
            _U16.pack(schema_id) + _str(name) + _str(encoding) + _U32.pack(len(data)) + data,
        )
        self._schemas.append(rec)
        self._add_to_chunk(rec)
        return schema_id

    def register_channel(
        self,
        topic: str,
        message_encoding: str,
        schema_id: int,
        metadata: Mapping[str, str] | None = None,
    ) -> int:
        channel_id = len(self._channels) + 1
        rec = _record(
            _OP_CHANNEL,
            _U16.pack(channel_id)
            + _U16.pack(schema_id)
            + _str(topic)
            + _str(message_encoding)
            + _string_map(metadata or {}),
        )
        self._channels.append(rec)
        self._add_to_chunk(rec)
        return channel_id

    def add_message(
        self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0
    ) -> None:
        size = self._chunk_bytes
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = []
        index += (log_time, size)
        self._chunk += (
            _MESSAGE.pack(
                _OP_MESSAGE, _MESSAGE_HEAD + len(data), channel_id, sequence, log_time, publish_time
            ),
            data,
        )
        size += _MESSAGE.size + len(data)
        self._chunk_bytes = size
        if size > self._chunk_size:
            self._close_chunk()

    def _add_to_chunk(self, rec: bytes) -> None:
        self._chunk.append(rec)
        self._chunk_bytes += len(rec)
        if self._chunk_bytes > self._chunk_size:
            self._close_chunk()

    def _close_chunk(self) -> None:
        """Compress and write the open chunk and its message indexes (nothing without
        messages: its schema and channel records then stay for the next chunk)."""
        if not self._index:
            return
        records = b"".join(self._chunk)
        times = [t for index in self._index.values() for t in index[::2]]
        start, end = min(times), max(0, *times)
        if self._message_count == 0:
            self._start_time = start
        else:
            self._start_time = min(self._start_time, start)
        self._end_time = max(self._end_time, end)
        self._message_count += len(times)
        counts = self._message_counts
        for channel_id, index in self._index.items():
            counts[channel_id] = counts.get(channel_id, 0) + len(index) // 2
        data = self._zstd.compress(records) if self._zstd is not None else records
        compression = _str(self._compression)
        body = (
            _CHUNK_HEAD.pack(start, end, len(records), zlib.crc32(records))
            + compression
            + _U64.pack(len(data))
        )
        chunk_start = self._pos
        chunk_length = 9 + len(body) + len(data)
        out = bytearray(_RECORD.pack(_OP_CHUNK, len(body) + len(data)) + body)
        out += data
        index_start = chunk_start + chunk_length
        offsets = bytearray()
        for channel_id, index in self._index.items():
            offsets += _ID_U64.pack(channel_id, index_start + len(out) - chunk_length)
            n = len(index)
            out += _RECORD.pack(_OP_MESSAGE_INDEX, 6 + 8 * n)
            out += _U16.pack(channel_id) + _U32.pack(8 * n)
            out += struct.pack(f"<{n}Q", *index)
        index_length = len(out) - chunk_length
        self._chunk_indexes.append(
            _record(
                _OP_CHUNK_INDEX,
                _U64.pack(start)
                + _U64.pack(end)
                + _U64.pack(chunk_start)
                + _U64.pack(chunk_length)
                + _U32.pack(len(offsets))
                + bytes(offsets)
                + _U64.pack(index_length)
                + compression
                + _U64.pack(len(data))
                + _U64.pack(len(records)),
            )
        )
        self._write(out)
        self._stream.flush()  # the chunk survives a hard kill from here on
        self._chunk = []
        self._chunk_bytes = 0
        self._index = {}

    # ------------------------------------------------------------------ summary
    def _statistics(self) -> bytes:
        counts = b"".join(_ID_U64.pack(c, n) for c, n in self._message_counts.items())
        return _record(
            _OP_STATISTICS,
            _U64.pack(self._message_count)
            + _U16.pack(len(self._schemas))
            + _U32.pack(len(self._channels))
            + _U32.pack(self._attachment_count)
            + _U32.pack(self._metadata_count)
            + _U32.pack(len(self._chunk_indexes))
            + _U64.pack(self._start_time)
            + _U64.pack(self._end_time)
            + _U32.pack(len(counts))
            + counts,
        )

    def flush(self) -> None:
        """Compress and write the open chunk now (none without messages), then flush the
        stream, as mcap's `Writer.flush`. RunWriter calls it before its `run_end` metadata,
        which goes straight to the file, so that a kill during the close never leaves a
        `run_end` counting steps that are not in the file."""
        self._close_chunk()
        self._stream.flush()

    def finish(self) -> None:
        """Close the open chunk, write data end, the summary, its offsets, the footer and the
        closing magic. Does not close the stream."""
        self._close_chunk()
        self._write(_record(_OP_DATA_END, _U32.pack(0)))  # no data-section CRC
        summary_start = self._pos
        summary = bytearray()
        groups = (
            (_OP_SCHEMA, self._schemas),
            (_OP_CHANNEL, self._channels),
            (_OP_STATISTICS, [self._statistics()]),
            (_OP_CHUNK_INDEX, self._chunk_indexes),
            (_OP_ATTACHMENT_INDEX, self._attachment_indexes),
            (_OP_METADATA_INDEX, self._metadata_indexes),
        )
        offsets = bytearray()
        for opcode, records in groups:
            group_start = len(summary)
            for rec in records:
                summary += rec
            offsets += _SUMMARY_OFFSET.pack(
                _OP_SUMMARY_OFFSET,
                17,
                opcode,
                summary_start + group_start,
                len(summary) - group_start,
            )
        summary_offset_start = summary_start + len(summary)
        summary += offsets
        footer_head = struct.pack("<BQQQ", _OP_FOOTER, 20, summary_start, summary_offset_start)
        crc = zlib.crc32(footer_head, zlib.crc32(summary))
        self._write(summary + footer_head + _U32.pack(crc) + MAGIC)
        self._stream.flush()
