"""read(path) -> RunLog: a recording back as whole-run arrays and tables.

The file is read into memory once and walked record by record in file order (`_scan`). The same
pass reads a complete file and one cut short by a hard kill: it opens every chunk (decompress,
CRC check) and stops at the footer or at the first record that runs past the end of the file,
so a truncated file yields every whole chunk before the cut (inside a chunk, one numba kernel
walks the record headers: mcap_scan). Every length allocated for is bounded by the file size.
Each channel's payloads are then decoded at once (`codec`).
Every problem a user can meet raises a `LogFormatError` / `InputFileError` naming the file.
"""

from __future__ import annotations

import hashlib
import io
import json
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Footer, Header, Metadata, Schema, Statistics

from sffaudit.errors import InputFileError, LogFormatError, TruncatedLogError
from sffaudit.log import codec, mcap_scan
from sffaudit.log.roadmap import RoadMap
from sffaudit.log.types import SCHEMA_VERSION, LightState, RunMeta, StateSeries
from sffaudit.log.writer import (
    DECISION_TOPIC,
    EVENTS_TOPIC,
    LIGHTS_TOPIC,
    RUN_END_METADATA,
    RUN_METADATA,
    STATE_TOPIC,
    TOWN_ATTACHMENT,
)

MAGIC = bytes([137, 77, 67, 65, 80, 48, 13, 10])
_REC = struct.Struct("<BQ")  # opcode, record length
_SLACK_BYTES = 16 << 20
_MAX_RATIO = 64  # a chunk may inflate to at most this many times the file size (+ slack)
_MAX_CELLS = 200_000_000  # T * N cap of the dense state arrays
_EXPECTED_SCHEMA = {
    STATE_TOPIC: codec.STATE_SCHEMA,
    LIGHTS_TOPIC: codec.LIGHTS_SCHEMA,
    DECISION_TOPIC: codec.DECISION_SCHEMA,
    EVENTS_TOPIC: codec.EVENT_SCHEMA,
}


@dataclass(frozen=True, eq=False)
class RunLog:
    """One recording. `states` columns are (T, N), column j is actor `states.ids[j]` (sorted by
    id), rows are the recorded steps in order. `lights` is (T, G) int8 `LightState` for the
    signal groups `light_ids` (G,), OFF where a step has no state for a group. `decisions` has
    one row per decision (see `codec.DECISION_COLUMNS`, plus `term.<name>` columns), `events`
    one row per event (`codec.EVENT_COLUMNS`). `complete`: run_end and summary present;
    `truncated`: the file was cut short and read up to its last whole chunk."""

    path: Path
    sha256: str
    meta: RunMeta
    road_map: RoadMap
    states: StateSeries
    light_ids: np.ndarray
    lights: np.ndarray
    decisions: pd.DataFrame
    events: pd.DataFrame
    complete: bool
    interrupted: bool
    recovered_steps: int
    truncated: bool
    end: dict[str, Any] | None
    # topic -> {"schema": schema name, "messages": count recovered}
    channels: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def ego_id(self) -> int:
        return int(self.meta.ego_id)

    @property
    def dt_s(self) -> float:
        return float(self.meta.dt_s)

    def decision_at(self, step: int) -> dict[str, Any] | None:
        """The decision recorded at `step` as a dict of its row, or None."""
        steps = self.decisions["step"].to_numpy() if len(self.decisions) else np.zeros(0)
        i = int(np.searchsorted(steps, step))
        if i < steps.shape[0] and int(steps[i]) == step:
            return self.decisions.iloc[i].to_dict()
        return None


# ============================================================================ the record walk
@dataclass
class _Scan:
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
            f"{where}: a chunk declares {size} bytes, more than the file can hold."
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


def _walk_records(data: bytes, scan: _Scan, where: str) -> None:
    """Schema, Channel and Message records in `data` (a chunk's inside) -> `scan`, in order."""
    status, opcode, start, stop, channel = mcap_scan.chunk_records(data)
    others = np.flatnonzero(opcode != Opcode.MESSAGE).tolist()
    first = 0
    for r in [*others, opcode.shape[0]]:  # runs of messages between the other records
        if r > first:
            _add_messages(data, scan, where, start[first:r], stop[first:r], channel[first:r])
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
    data: bytes, scan: _Scan, where: str, start: np.ndarray, stop: np.ndarray, channel: np.ndarray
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


def _scan(data: bytes, where: str) -> _Scan:
    """Walk a whole MCAP file in `data`; `where` names it in errors. An early end is not an
    error here: `stop_offset` says where the data stopped."""
    if not data:
        raise LogFormatError(f"{where} is empty, not an MCAP recording; re-record the run.")
    if data[:8] != MAGIC:
        raise LogFormatError(f"{where} is not an MCAP file (it does not start with MCAP magic).")
    scan = _Scan()
    limit = _MAX_RATIO * len(data) + _SLACK_BYTES
    pos, end = 8, len(data)
    in_summary = False
    while True:
        if pos + 9 > end:
            scan.stop_offset = pos
            return scan
        opcode, length = _REC.unpack_from(data, pos)
        stop = pos + 9 + length
        if stop > end:  # cut short here, or a length no file of this size can hold
            scan.stop_offset = pos
            return scan
        body = data[pos + 9 : stop]
        at = f"{where} (record at byte {pos})"
        try:
            if opcode == Opcode.CHUNK:
                _walk_records(_open_chunk(body, limit, at), scan, at)
                scan.chunks += 1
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
        except (McapError, struct.error, UnicodeDecodeError, ValueError, KeyError) as exc:
            raise LogFormatError(f"{at}: the record is malformed ({exc}).") from None
        pos = stop


# ============================================================================ decoding
def _json_record(text: str | bytes | None, what: str) -> Any:
    def reject(name: str) -> Any:
        raise ValueError(f"{name} is not JSON")

    try:
        return json.loads(text, parse_constant=reject)  # type: ignore[arg-type]
    except (ValueError, TypeError, RecursionError) as exc:
        raise LogFormatError(f"{what} is not valid JSON ({exc}).") from None


def _meta(scan: _Scan, where: str, truncated: bool) -> RunMeta:
    record = scan.metadata.get(RUN_METADATA)
    if record is None or "json" not in record:
        if truncated:
            raise TruncatedLogError(
                f"{where} ends before its run metadata, so nothing can be recovered; re-record it."
            )
        raise LogFormatError(f"{where} has no 'run' metadata record; it is not an sffaudit log.")
    d = _json_record(record["json"], f"{where}: the 'run' metadata")
    if not isinstance(d, dict):
        raise LogFormatError(f"{where}: the 'run' metadata is not a JSON object.")
    version = d.get("schema_version")
    if version != SCHEMA_VERSION:
        raise LogFormatError(
            f"{where} has log schema version {version!r} but this sffaudit reads version "
            f"{SCHEMA_VERSION}; re-record it or use the sffaudit version that wrote it."
        )
    try:
        return RunMeta.from_dict(d)
    except TypeError as exc:
        raise LogFormatError(f"{where}: the 'run' metadata lacks fields ({exc}).") from None


def _road_map(scan: _Scan, where: str, truncated: bool) -> RoadMap:
    raw = scan.attachments.get(TOWN_ATTACHMENT)
    if raw is None:
        if truncated:
            raise TruncatedLogError(
                f"{where} ends before its town.json attachment, so nothing can be recovered."
            )
        raise LogFormatError(f"{where} has no town.json attachment; it is not an sffaudit log.")
    for cached_raw, cached_map in _ROAD_MAPS:
        if cached_raw == raw:
            return cached_map
    d = _json_record(raw, f"{where}: town.json")
    if not isinstance(d, dict):
        raise LogFormatError(f"{where}: town.json is not a JSON object.")
    road_map = RoadMap.from_json_dict(d, source=f"{where}: town.json")
    for value in vars(road_map).values():  # shared by every log with this town: read-only
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
    _ROAD_MAPS.insert(0, (bytes(raw), road_map))
    del _ROAD_MAPS[4:]
    return road_map


# The road maps of the last few town.json attachments read, newest first: logs of one town (a
# benchmark's 800) share one RoadMap object, so the caches keyed by it (lane tables, RSS frames,
# lane geometry) are built once per process instead of once per log.
_ROAD_MAPS: list[tuple[bytes, RoadMap]] = []


def _topic_payloads(
    scan: _Scan, where: str
) -> tuple[dict[str, list[bytes]], dict[str, dict[str, Any]]]:
    """Payload lists per topic, checking the schema of our channels."""
    payloads: dict[str, list[bytes]] = {}
    schemas: dict[str, dict[str, Any]] = {}
    for cid, ch in scan.channels.items():
        schema = scan.schemas.get(ch.schema_id)
        name = schema.name if schema is not None else ""
        expected = _EXPECTED_SCHEMA.get(ch.topic)
        if expected is not None and (name != expected or ch.message_encoding != "protobuf"):
            raise LogFormatError(
                f"{where}: channel {ch.topic} carries {name or 'no schema'!s} "
                f"({ch.message_encoding}), expected {expected} (protobuf)."
            )
        box = payloads.setdefault(ch.topic, [])
        box.extend(scan.messages.get(cid, []))
        schemas[ch.topic] = {"schema": name, "messages": len(box)}
    return payloads, schemas


def _unique_ints(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(np.unique(a), index of each element of `a` in it), faster than np.unique's own: a
    lookup table when the values span a small range (actor and signal ids), else a sort."""
    if a.shape[0] == 0:
        return np.unique(a), np.zeros(0, dtype=np.intp)
    lo, hi = int(a.min()), int(a.max())
    if hi - lo <= 4 * a.shape[0] + 1024:
        shifted = a - lo
        present = np.bincount(shifted)
        ids = np.flatnonzero(present)
        lut = np.zeros(present.shape[0], dtype=np.intp)
        lut[ids] = np.arange(ids.shape[0])
        return (ids + lo).astype(a.dtype), lut[shifted]
    s = np.sort(a)
    ids = s[np.concatenate(([True], s[1:] != s[:-1]))]
    return ids, np.searchsorted(ids, a)


def _state_series(cols: dict[str, np.ndarray], where: str) -> StateSeries:
    """Flat per-message columns -> (T, N) arrays with a valid mask, columns sorted by id."""
    steps, counts = cols["step"], cols["n"]
    t = steps.shape[0]
    if t > 1 and np.any(np.diff(steps) <= 0):
        r = int(np.flatnonzero(np.diff(steps) <= 0)[0]) + 1
        raise LogFormatError(
            f"{where}: /sim/state step {int(steps[r])} does not follow the one before."
        )
    for f in codec.FLOAT_STATE_COLUMNS:
        bad = ~np.isfinite(cols[f])
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            row = int(np.searchsorted(np.cumsum(counts), i, side="right"))
            raise LogFormatError(
                f"{where}: /sim/state holds a non-finite {f!r} for actor {int(cols['id'][i])} "
                f"at step {int(steps[row])}; the log cannot be audited."
            )
    ids, col = _unique_ints(cols["id"])
    n = ids.shape[0]
    if t * n > _MAX_CELLS:
        raise LogFormatError(f"{where}: /sim/state has {t} steps x {n} actors, too many to load.")
    flat = np.repeat(np.arange(t) * n, counts) + col  # cell (row, col) of each value
    valid = np.zeros(t * n, dtype=bool)
    valid[flat] = True
    if np.count_nonzero(valid) != flat.shape[0]:  # two rows landed on one cell
        raise LogFormatError(f"{where}: /sim/state lists an actor twice in one step.")
    dense: dict[str, np.ndarray] = {}
    for f in codec.STATE_COLUMNS:
        if f == "id":
            continue
        a = np.zeros(t * n, dtype=cols[f].dtype)
        a[flat] = cols[f]
        dense[f] = a.reshape(t, n)
    valid = valid.reshape(t, n)
    return StateSeries(steps=steps, t_s=cols["t_s"], ids=ids, valid=valid, **dense)


def _lights(
    cols: dict[str, np.ndarray] | None, steps: np.ndarray, where: str
) -> tuple[np.ndarray, np.ndarray]:
    """Lights per message -> (G,) ids and (T, G) states aligned with the state rows."""
    off = np.int8(LightState.OFF)
    if cols is None or cols["ids"].shape[0] == 0:
        return np.zeros(0, dtype=np.int32), np.full((steps.shape[0], 0), off, dtype=np.int8)
    ids, col = _unique_ints(cols["ids"])
    out = np.full((steps.shape[0], ids.shape[0]), off, dtype=np.int8)
    t = steps.shape[0]
    msg_row = np.searchsorted(steps, cols["step"])
    if t:
        known = (msg_row < t) & (steps[np.minimum(msg_row, t - 1)] == cols["step"])
    else:  # lights that outlived the last recovered state step
        known = np.zeros(cols["step"].shape[0], dtype=bool)
    row = np.repeat(np.where(known, msg_row, -1), cols["n"])
    keep = row >= 0
    out[row[keep], col[keep]] = cols["states"][keep]
    return ids, out


def _decode(fn: Any, payloads: list[bytes], what: str) -> Any:
    try:
        return fn(payloads, what)
    except (OverflowError, ValueError) as exc:
        raise LogFormatError(f"{what} holds a value out of range ({exc}).") from None


def read(path: str | Path, *, allow_truncated: bool = True) -> RunLog:
    """Read a recording. A file cut short is read up to its last whole chunk (`truncated=True`)
    unless `allow_truncated=False`, which raises `TruncatedLogError` instead."""
    path = Path(path)
    where = str(path)
    if not path.exists():
        raise InputFileError(f"{where} does not exist; give the path of an .mcap recording.")
    if not path.is_file():
        raise InputFileError(f"{where} is not a file; give the path of an .mcap recording.")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputFileError(f"{where} cannot be read ({exc.strerror}).") from None
    scan = _scan(data, where)
    truncated = scan.stop_offset >= 0 or not scan.complete
    if truncated and not allow_truncated:
        raise TruncatedLogError(
            f"{where} is cut short at byte {max(scan.stop_offset, 0)} (no summary); "
            "read it with allow_truncated to recover its whole chunks."
        )
    meta = _meta(scan, where, truncated)
    road_map = _road_map(scan, where, truncated)
    payloads, schemas = _topic_payloads(scan, where)
    if STATE_TOPIC not in payloads and not truncated:
        raise LogFormatError(f"{where} has no {STATE_TOPIC} channel; it is not an sffaudit log.")
    state_cols = _decode(
        codec.decode_states, payloads.get(STATE_TOPIC, []), f"{where} {STATE_TOPIC}"
    )
    states = _state_series(state_cols, where)
    light_cols = (
        _decode(codec.decode_lights, payloads[LIGHTS_TOPIC], f"{where} {LIGHTS_TOPIC}")
        if payloads.get(LIGHTS_TOPIC)
        else None
    )
    light_ids, lights = _lights(light_cols, states.steps, where)
    decisions = _decode(
        codec.decode_decisions, payloads.get(DECISION_TOPIC, []), f"{where} {DECISION_TOPIC}"
    )
    events = _decode(codec.decode_events, payloads.get(EVENTS_TOPIC, []), f"{where} {EVENTS_TOPIC}")
    end = None
    if RUN_END_METADATA in scan.metadata:
        end = _json_record(scan.metadata[RUN_END_METADATA].get("json"), f"{where}: run_end")
        if not isinstance(end, dict):
            raise LogFormatError(f"{where}: the run_end metadata is not a JSON object.")
    return RunLog(
        path=path,
        sha256=hashlib.sha256(data).hexdigest(),
        meta=meta,
        road_map=road_map,
        states=states,
        light_ids=light_ids,
        lights=lights,
        decisions=decisions,
        events=events,
        complete=bool(scan.complete and end is not None),
        interrupted=bool(end.get("interrupted", False)) if end else False,
        recovered_steps=states.n_steps,
        truncated=truncated,
        end=end,
        channels=schemas,
    )


def duration_s(run: RunLog) -> float:
    """Recorded time span [s] (0 for fewer than two steps)."""
    t = run.states.t_s
    return float(t[-1] - t[0]) if t.shape[0] > 1 else 0.0


__all__ = ["RunLog", "duration_s", "read"]
