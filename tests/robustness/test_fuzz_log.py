"""MCAP logs: `read` and `info` on truncated, bit-flipped, spliced and oversized recordings end
in success or one `SffauditError` line naming the file, quickly and in bounded memory."""

from __future__ import annotations

import zstandard
from hypothesis import event, given, settings
from mcap.writer import CompressionType

from sffaudit.errors import LogFormatError, TruncatedLogError
from sffaudit.log import read
from sffaudit.log.info import info

from ._support import (
    FUZZ,
    MAX_PEAK_MB,
    chunk_record,
    clean_outcome,
    damaged,
    insert_before_first_chunk,
    length_fields,
    log_bytes,
    log_records,
    plain_log_bytes,
    relink_log,
    traced_peak_mb,
)

VALID = log_bytes()
PLAIN = plain_log_bytes()


def _read(path):  # noqa: ANN001, ANN202 - a reader callable for clean_outcome
    run = read(path, allow_truncated=True)
    assert run.states.n_steps == run.recovered_steps
    return run


def _read_strict(path):  # noqa: ANN001, ANN202
    return read(path, allow_truncated=False)


def test_valid_inputs_read() -> None:
    assert clean_outcome(_read, VALID) == "ok"
    assert clean_outcome(_read, PLAIN) == "ok"
    assert clean_outcome(info, VALID) == "ok"
    assert clean_outcome(_read, relink_log(VALID)) == "ok"


@settings(FUZZ, max_examples=300)
@given(damaged(VALID, length_fields(VALID)))
def test_read_damaged_zstd_log(data: bytes) -> None:
    event(clean_outcome(_read, data))
    clean_outcome(_read_strict, data)


@settings(FUZZ, max_examples=300)
@given(damaged(PLAIN, length_fields(PLAIN)))
def test_read_damaged_plain_log(data: bytes) -> None:
    """Uncompressed chunks: flips reach the protobuf payloads and the inner record lengths."""
    event(clean_outcome(_read, data))


@settings(FUZZ, max_examples=300)
@given(damaged(VALID, length_fields(VALID)))
def test_info_damaged_log(data: bytes) -> None:
    event(clean_outcome(info, data))


def test_every_cut_recovers_or_says_truncated() -> None:
    """A cut at every record boundary (and one byte either side): whole chunks before the cut
    are recovered, or `TruncatedLogError` says nothing can be; strict mode always refuses."""
    full_steps = read_steps(VALID)
    for rec in log_records():
        for cut in (rec.offset - 1, rec.offset, rec.offset + 1):
            if not 0 < cut < len(VALID):
                continue
            outcome = clean_outcome(_read, VALID[:cut])
            assert outcome in ("ok", "TruncatedLogError", "LogFormatError"), outcome
            assert clean_outcome(_read_strict, VALID[:cut]) in (
                "TruncatedLogError",
                "LogFormatError",
            )
    assert full_steps == 40


def read_steps(data: bytes) -> int:
    out: list[int] = []
    clean_outcome(lambda p: out.append(read(p).states.n_steps), data)
    return out[0]


def test_huge_declared_lengths_stay_bounded() -> None:
    """Every length field of the file set to 2^62 / 2^40: no allocation of the declared size."""
    for at in length_fields(VALID):
        for value in (2**62, 2**32 - 1):
            data = bytearray(VALID)
            data[at : at + 8] = value.to_bytes(8, "little")
            for reader in (_read, info):
                peak = traced_peak_mb(lambda d=bytes(data), r=reader: clean_outcome(r, d))
                assert peak < MAX_PEAK_MB, (at, value, reader.__name__, peak)


def _zeros_frame(n_bytes: int, declare: bool) -> bytes:
    """A zstd frame inflating to `n_bytes` zeros, its content size in the header or not."""
    cctx = zstandard.ZstdCompressor(level=1, write_content_size=declare)
    obj = cctx.compressobj(size=n_bytes if declare else -1)
    block = bytes(1 << 20)
    parts = [obj.compress(block) for _ in range(n_bytes >> 20)]
    return b"".join(parts) + obj.flush()


def test_zstd_bomb_is_refused_in_bounded_memory() -> None:
    """A chunk that inflates to 1 GiB (honestly declared, or declared small with the frame's
    size left out) is refused before it is inflated."""
    honest = _zeros_frame(1 << 30, declare=True)
    hidden = _zeros_frame(1 << 30, declare=False)
    for frame, declared in ((honest, 1 << 30), (hidden, 4096), (hidden, 1 << 30)):
        data = insert_before_first_chunk(VALID, chunk_record(frame, declared))
        outcomes: list[str] = []
        peak = traced_peak_mb(lambda d=data, o=outcomes: o.append(clean_outcome(_read, d)))
        assert peak < MAX_PEAK_MB, (declared, peak)
        assert outcomes == ["LogFormatError"], outcomes


def test_unknown_compression_and_lying_chunk_sizes() -> None:
    for record in (
        chunk_record(b"abc", 3, compression="lz4"),
        chunk_record(b"\x00" * 9, 2**63),
        chunk_record(b"\x06" + (2**62).to_bytes(8, "little"), 9, compression=""),
        chunk_record(b"\x05" + (4).to_bytes(8, "little") + b"\x00" * 4, 13, compression=""),
    ):
        data = insert_before_first_chunk(VALID, record)
        assert clean_outcome(_read, data) == "LogFormatError"
        assert clean_outcome(info, data) in ("ok", "LogFormatError")


def test_plain_and_zstd_logs_agree() -> None:
    """The plain re-write is the same run (so the plain fuzz exercises a meaningful file)."""
    runs: list = []
    clean_outcome(lambda p: runs.append(read(p)), VALID)
    clean_outcome(lambda p: runs.append(read(p)), PLAIN)
    a, b = runs
    assert a.states.n_steps == b.states.n_steps == 40
    assert (a.states.x == b.states.x).all()
    assert len(a.decisions) == len(b.decisions)
    assert CompressionType.NONE is not None


def test_not_mcap_and_empty() -> None:
    for data in (b"", b"hello", VALID[:8], VALID[::-1]):
        assert clean_outcome(_read, data) in ("LogFormatError", "TruncatedLogError")
    assert issubclass(TruncatedLogError, LogFormatError)


def _summary_flips_that_break_mcap(limit: int) -> list[bytes]:
    """Single-bit flips after DATA_END that make mcap's SeekingReader raise a raw
    `struct.error` (the summary's index records run short)."""
    import io
    import struct

    from mcap.reader import SeekingReader

    start = next(r.offset for r in log_records() if r.opcode == 0x0F)
    found: list[bytes] = []
    for i in range(start, len(VALID)):
        for bit in range(8):
            d = bytearray(VALID)
            d[i] ^= 1 << bit
            try:
                m = SeekingReader(io.BytesIO(bytes(d)), record_size_limit=len(d))
                m.get_summary()
                list(m.iter_metadata())
            except struct.error:
                found.append(bytes(d))
                if len(found) == limit:
                    return found
            except Exception:  # noqa: BLE001 - other errors are handled by info already
                pass
    return found


def test_info_survives_a_summary_that_breaks_mcap() -> None:
    """Regression: info() let mcap's struct.error escape (fixed in sffaudit/log/info.py)."""
    cases = _summary_flips_that_break_mcap(3)
    assert cases, "no summary flip breaks mcap's reader any more; pick another regression input"
    for data in cases:
        assert clean_outcome(info, data) in ("ok", "LogFormatError", "TruncatedLogError")
