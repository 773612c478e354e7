"""read(path) -> RunLog: a recording back as whole-run arrays and tables.

The file is read into memory once and walked record by record in file order (`mcap_walk`), a
file cut short by a hard kill up to its last whole chunk. Each channel's payloads are then
decoded at once (`codec`).
Every problem a user can meet raises a `LogFormatError` / `InputFileError` naming the file.
Before anything is returned the whole log passes `validate` (types, ranges, indices, time,
events, resource caps), so every consumer may trust what it gets.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sffaudit.errors import InputFileError, LogFormatError, TruncatedLogError
from sffaudit.log import codec, validate
from sffaudit.log.mcap_walk import McapScan, scan_mcap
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

    def __repr__(self) -> str:
        """One line (the dataclass repr printed every array: tens of KB in a notebook)."""
        state = "truncated" if self.truncated else ("interrupted" if self.interrupted else "")
        state = state or ("complete" if self.complete else "incomplete")
        return (
            f"RunLog({self.path.name}: policy {self.meta.policy}, seed {self.meta.seed}, "
            f"{self.states.n_steps} steps x {self.states.n_actors} actors, "
            f"{len(self.decisions)} decisions, {len(self.events)} events, {state})"
        )

    def states_long(self) -> pd.DataFrame:
        """The states as a long table, one row per (step, actor) where the actor exists:
        step, t_s [s], id, kind, x_m, y_m, yaw_rad, speed_mps, accel_mps2, steer_rad,
        length_m, width_m, lane, flags; ordered by step, then id."""
        s = self.states
        rows, cols = np.nonzero(s.valid)
        out = {"step": s.steps[rows], "t_s": s.t_s[rows], "id": s.ids[cols]}
        names = {
            "kind": "kind", "x": "x_m", "y": "y_m", "yaw": "yaw_rad", "speed": "speed_mps",
            "accel": "accel_mps2", "steer": "steer_rad", "length": "length_m",
            "width": "width_m", "lane": "lane", "flags": "flags",
        }
        for field_name, column in names.items():
            out[column] = getattr(s, field_name)[rows, cols]
        return pd.DataFrame(out)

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


# ============================================================================ decoding
def json_record(text: str | bytes | None, what: str) -> Any:
    """The JSON document `text` (NaN and Infinity refused); `LogFormatError` naming `what`."""

    def reject(name: str) -> Any:
        raise ValueError(f"{name} is not JSON")

    try:
        return json.loads(text, parse_constant=reject)  # type: ignore[arg-type]
    except (ValueError, TypeError, RecursionError) as exc:
        raise LogFormatError(f"{what} is not valid JSON ({exc}).") from None


def _meta(scan: McapScan, where: str, truncated: bool) -> RunMeta:
    record = scan.metadata.get(RUN_METADATA)
    if record is None or "json" not in record:
        if truncated:
            raise TruncatedLogError(
                f"{where} ends before its run metadata, so nothing can be recovered; re-record it."
            )
        raise LogFormatError(f"{where} has no 'run' metadata record; it is not an sffaudit log.")
    d = json_record(record["json"], f"{where}: the 'run' metadata")
    if not isinstance(d, dict):
        raise LogFormatError(f"{where}: the 'run' metadata is not a JSON object.")
    version = d.get("schema_version")
    if version != SCHEMA_VERSION:
        raise LogFormatError(
            f"{where} has log schema version {version!r} but this sffaudit reads version "
            f"{SCHEMA_VERSION}; re-record it or use the sffaudit version that wrote it."
        )
    validate.check_meta(d, where)
    return RunMeta.from_dict(d)


def _road_map(scan: McapScan, where: str, truncated: bool) -> RoadMap:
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
    d = json_record(raw, f"{where}: town.json")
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
    scan: McapScan, where: str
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
    validate.check_state_size(t, n, col.shape[0], int(counts.max()) if t else 0, where)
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
    scan = scan_mcap(data, where)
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
    if light_cols is not None:
        validate.check_lights(
            light_cols["ids"], light_cols["states"], road_map.signal_junction.shape[0], where
        )
    light_ids, lights = _lights(light_cols, states.steps, where)
    decisions = _decode(
        codec.decode_decisions, payloads.get(DECISION_TOPIC, []), f"{where} {DECISION_TOPIC}"
    )
    events = _decode(codec.decode_events, payloads.get(EVENTS_TOPIC, []), f"{where} {EVENTS_TOPIC}")
    validate.check_states(states, road_map.n_lanes, where)
    validate.check_ego(int(meta.ego_id), states, where)
    validate.check_decisions(decisions, states, where)
    validate.check_events(events, states, where)
    end = None
    if RUN_END_METADATA in scan.metadata:
        end = json_record(scan.metadata[RUN_END_METADATA].get("json"), f"{where}: run_end")
        validate.check_run_end(end, where)
    end, mismatch = validate.reconcile_run_end(end, states.n_steps)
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
        complete=bool(scan.complete and end is not None and not mismatch),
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
