"""Codecs between the data-contract types and the recording's protobuf messages.

Encoders turn one step's `ActorStates` / `TrafficLights` / `Decision` / `Event` into the bytes of
one MCAP message; the hot ones write the wire format directly (wire.py, the same bytes protobuf
writes) and keep a protobuf `*_pb` twin as reference and fallback. Decoders take every payload
of one channel at once and return whole-run columns: states and decisions through wire.py's
scanners, else (and for lights) the payloads are joined and parsed as a single `*Batch` message
(protobuf appends repeated fields when messages are concatenated, see sffaudit.proto) and each
column becomes a numpy array with one conversion; logs that do not fit that (other writers)
are parsed message by message.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from google.protobuf.message import DecodeError

from sffaudit.errors import InvalidStateError, LogFormatError
from sffaudit.log import wire
from sffaudit.log.proto import sffaudit_pb2 as pb
from sffaudit.log.types import ActorStates, Decision, Event, TrafficLights
from sffaudit.log.validate import check_term_keys

STATE_SCHEMA = "sffaudit.ActorStates"
LIGHTS_SCHEMA = "sffaudit.TrafficLights"
DECISION_SCHEMA = "sffaudit.Decision"
EVENT_SCHEMA = "sffaudit.Event"

STATE_COLUMNS = ActorStates.field_names()
_STATE_DTYPES: dict[str, Any] = {
    "id": np.int64,
    "kind": np.int8,
    "lane": np.int32,
    "flags": np.uint32,
}
FLOAT_STATE_COLUMNS = ("x", "y", "yaw", "speed", "accel", "steer", "length", "width")

DECISION_COLUMNS = (
    "step",
    "t_s",
    "policy",
    "nominal_accel_mps2",
    "nominal_steer_rad",
    "accel_mps2",
    "steer_rad",
    "binding_actor",
    "rho",
    "force_px",
    "force_py",
    "force_yaw",
    "force_v",
    "margin",
    "rationale",
)
EVENT_COLUMNS = ("step", "t_s", "kind", "actor", "other", "x", "y", "detail")


# ----------------------------------------------------------------------------- encoders
# The wire-format encoders (wire.py) write the bytes protobuf would; the `*_pb` functions are
# that protobuf reference (tests/log/test_wire_encoding.py), and the fallback for inputs the
# fast path does not take (non-canonical dtypes, non-finite values, lists).
def encode_states(step: int, t_s: float, states: ActorStates) -> bytes:
    """One `/sim/state` payload: `sffaudit.ActorStates` with N rows.

    Raises `InvalidStateError` (naming the step) if a float column holds NaN/inf.
    """
    fast = wire.states_bytes(int(step), float(t_s), states)
    return fast if fast is not None else encode_states_pb(step, t_s, states)


def encode_states_and_lights(
    step: int, t_s: float, states: ActorStates, lights: TrafficLights | None
) -> tuple[bytes, bytes | None]:
    """`encode_states` and, when `lights` is given, `encode_lights` of one step in one call
    (one numba dispatch: the recording's hot path). Raises as `encode_states`."""
    state, light = wire.step_bytes(int(step), float(t_s), states, lights)
    if state is None:
        state = encode_states_pb(step, t_s, states)
    if light is None and lights is not None:
        light = encode_lights_pb(step, t_s, lights)
    return state, light


def encode_lights(step: int, t_s: float, lights: TrafficLights) -> bytes:
    """One `/sim/lights` payload: `sffaudit.TrafficLights` with G signal groups."""
    fast = wire.lights_bytes(int(step), float(t_s), lights)
    return fast if fast is not None else encode_lights_pb(step, t_s, lights)


def encode_decision(decision: Decision, t_s: float) -> bytes:
    """One `/ego/decision` payload. Map keys are serialised sorted (deterministic bytes)."""
    return wire.decision_bytes(decision, t_s)


def encode_states_pb(step: int, t_s: float, states: ActorStates) -> bytes:
    """`encode_states` through protobuf (the reference)."""
    cols = {f: getattr(states, f).tolist() for f in STATE_COLUMNS}
    # One Python sum over the float columns finds any NaN/inf cheaply (it can also overflow,
    # hence the exact check); validate() names the value.
    if not math.isfinite(sum(sum(cols[f]) for f in FLOAT_STATE_COLUMNS)) and not all(
        math.isfinite(v) for f in FLOAT_STATE_COLUMNS for v in cols[f]
    ):
        try:
            states.validate()
        except InvalidStateError as exc:
            raise InvalidStateError(f"Step {step}: {exc}") from None
    msg = pb.ActorStates(step=int(step), t_s=float(t_s), n=states.n, **cols)
    return msg.SerializeToString(deterministic=True)


def encode_lights_pb(step: int, t_s: float, lights: TrafficLights) -> bytes:
    """`encode_lights` through protobuf (the reference)."""
    ids = np.asarray(lights.ids).tolist()
    msg = pb.TrafficLights(
        step=int(step),
        t_s=float(t_s),
        n=len(ids),
        ids=ids,
        states=np.asarray(lights.state).tolist(),
    )
    return msg.SerializeToString(deterministic=True)


def encode_decision_pb(decision: Decision, t_s: float) -> bytes:
    """`encode_decision` through protobuf (the reference)."""
    force = [float(v) for v in decision.force]
    if len(force) != 4:
        raise ValueError(f"Decision.force must have 4 components, got {len(force)}.")
    msg = pb.Decision(
        step=int(decision.step),
        t_s=float(t_s),
        policy=str(decision.policy),
        nominal_accel_mps2=float(decision.nominal_accel_mps2),
        nominal_steer_rad=float(decision.nominal_steer_rad),
        accel_mps2=float(decision.accel_mps2),
        steer_rad=float(decision.steer_rad),
        binding_actor=int(decision.binding_actor),
        rho=float(decision.rho),
        force=force,
        margin=float(decision.margin),
        rationale=str(decision.rationale),
        terms={str(k): float(v) for k, v in decision.terms.items()},
    )
    return msg.SerializeToString(deterministic=True)


def encode_event(event: Event) -> bytes:
    """One `/sim/events` payload."""
    msg = pb.Event(
        step=int(event.step),
        t_s=float(event.t_s),
        kind=str(getattr(event.kind, "value", event.kind)),
        actor=int(event.actor),
        other=int(event.other),
        x=float(event.x),
        y=float(event.y),
        detail=str(event.detail),
    )
    return msg.SerializeToString(deterministic=True)


# ----------------------------------------------------------------------------- decoders
def _parse(cls: Any, data: bytes, what: str) -> Any:
    try:
        return cls.FromString(data)
    except DecodeError:
        raise LogFormatError(f"{what} holds a message that is not valid protobuf.") from None


def _batch_ok(batch: Any, n_messages: int, scalars: Sequence[str], columns: Sequence[str]) -> bool:
    """True when every message carried its scalars and every column has sum(n) values."""
    if any(len(getattr(batch, s)) != n_messages for s in scalars):
        return False
    total = int(np.sum(np.asarray(batch.n, dtype=np.int64))) if n_messages else 0
    return all(len(getattr(batch, c)) == total for c in columns)


def decode_states(payloads: Sequence[bytes], what: str) -> dict[str, np.ndarray]:
    """All `/sim/state` payloads of a run -> flat columns.

    Returns `step` (T,) int64, `t_s` (T,) float64, `n` (T,) int64 rows per message, and every
    `ActorStates` column flattened over messages, shape (sum(n),), in its canonical dtype.
    `what` names the file and channel in error messages.
    """
    t = len(payloads)
    joined = b"".join(payloads)
    fast = wire.scan_states(joined, t)
    if fast is not None:
        return fast
    batch = _parse(pb.ActorStatesBatch, joined, what)
    if not _batch_ok(batch, t, ("step", "t_s", "n"), STATE_COLUMNS):
        # Written by a tool that omits `n` or zero scalars: parse message by message.
        msgs = [_parse(pb.ActorStates, p, what) for p in payloads]
        out = {
            "step": np.array([m.step for m in msgs], dtype=np.int64),
            "t_s": np.array([m.t_s for m in msgs], dtype=np.float64),
            "n": np.array([len(m.id) for m in msgs], dtype=np.int64),
        }
        for c in STATE_COLUMNS:
            out[c] = np.array(
                [v for m in msgs for v in getattr(m, c)],
                dtype=_STATE_DTYPES.get(c, np.float64),
            )
        total = int(out["n"].sum())
        if any(out[c].shape[0] != total for c in STATE_COLUMNS):
            raise LogFormatError(f"{what} holds a message whose columns differ in length.")
        return out
    out = {
        "step": np.array(batch.step, dtype=np.int64),
        "t_s": np.array(batch.t_s, dtype=np.float64),
        "n": np.array(batch.n, dtype=np.int64),
    }
    for c in STATE_COLUMNS:
        out[c] = np.array(getattr(batch, c), dtype=_STATE_DTYPES.get(c, np.float64))
    return out


def decode_lights(payloads: Sequence[bytes], what: str) -> dict[str, np.ndarray]:
    """All `/sim/lights` payloads -> `step`, `t_s`, `n` (T,) and `ids`, `states` (sum(n),)."""
    t = len(payloads)
    batch = _parse(pb.TrafficLightsBatch, b"".join(payloads), what)
    if _batch_ok(batch, t, ("step", "t_s", "n"), ("ids", "states")):
        return {
            "step": np.array(batch.step, dtype=np.int64),
            "t_s": np.array(batch.t_s, dtype=np.float64),
            "n": np.array(batch.n, dtype=np.int64),
            "ids": np.array(batch.ids, dtype=np.int32),
            "states": np.array(batch.states, dtype=np.int8),
        }
    msgs = [_parse(pb.TrafficLights, p, what) for p in payloads]
    out = {
        "step": np.array([m.step for m in msgs], dtype=np.int64),
        "t_s": np.array([m.t_s for m in msgs], dtype=np.float64),
        "n": np.array([len(m.ids) for m in msgs], dtype=np.int64),
        "ids": np.array([v for m in msgs for v in m.ids], dtype=np.int32),
        "states": np.array([v for m in msgs for v in m.states], dtype=np.int8),
    }
    if any(len(m.ids) != len(m.states) for m in msgs):
        raise LogFormatError(f"{what} holds a message with unequal ids and states.")
    return out


def decode_decisions(payloads: Sequence[bytes], what: str) -> pd.DataFrame:
    """All `/ego/decision` payloads -> one row per decision (`DECISION_COLUMNS` plus one
    `term.<name>` column per terms key, NaN where a decision lacks that term)."""
    fast = wire.scan_decisions(list(payloads), what)
    if fast is not None:
        return pd.DataFrame(fast)
    rows: dict[str, list[Any]] = {c: [] for c in DECISION_COLUMNS}
    terms: list[dict[str, float]] = []
    for p in payloads:
        m = _parse(pb.Decision, p, what)
        force = list(m.force) + [math.nan] * (4 - len(m.force))
        rows["step"].append(m.step)
        rows["t_s"].append(m.t_s)
        rows["policy"].append(m.policy)
        rows["nominal_accel_mps2"].append(m.nominal_accel_mps2)
        rows["nominal_steer_rad"].append(m.nominal_steer_rad)
        rows["accel_mps2"].append(m.accel_mps2)
        rows["steer_rad"].append(m.steer_rad)
        rows["binding_actor"].append(m.binding_actor)
        rows["rho"].append(m.rho)
        rows["force_px"].append(force[0])
        rows["force_py"].append(force[1])
        rows["force_yaw"].append(force[2])
        rows["force_v"].append(force[3])
        rows["margin"].append(m.margin)
        rows["rationale"].append(m.rationale)
        terms.append(dict(m.terms))
    cols: dict[str, Any] = {
        c: np.array(v, dtype=np.int64) if c in ("step", "binding_actor") else v
        for c, v in rows.items()
    }
    for c in DECISION_COLUMNS:
        if c not in ("step", "binding_actor", "policy", "rationale"):
            cols[c] = np.array(cols[c], dtype=np.float64)
    cols["policy"] = np.array(cols["policy"], dtype=object)
    cols["rationale"] = np.array(cols["rationale"], dtype=object)
    keys = sorted({k for d in terms for k in d})
    check_term_keys(len(keys), sum(len(d) for d in terms), len(terms), what)
    for key in keys:
        cols[f"term.{key}"] = np.array([d.get(key, math.nan) for d in terms], dtype=np.float64)
    return pd.DataFrame(cols)


def decode_events(payloads: Sequence[bytes], what: str) -> pd.DataFrame:
    """All `/sim/events` payloads -> one row per event (`EVENT_COLUMNS`)."""
    msgs = [_parse(pb.Event, p, what) for p in payloads]
    return pd.DataFrame(
        {
            "step": np.array([m.step for m in msgs], dtype=np.int64),
            "t_s": np.array([m.t_s for m in msgs], dtype=np.float64),
            "kind": np.array([m.kind for m in msgs], dtype=object),
            "actor": np.array([m.actor for m in msgs], dtype=np.int64),
            "other": np.array([m.other for m in msgs], dtype=np.int64),
            "x": np.array([m.x for m in msgs], dtype=np.float64),
            "y": np.array([m.y for m in msgs], dtype=np.float64),
            "detail": np.array([m.detail for m in msgs], dtype=object),
        }
    )
