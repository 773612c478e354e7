"""The schema check every log passes before any work: metadata types and ranges, indices within
their tables, finite values, strictly increasing time, events that name actors and steps that
exist, and the resource caps below. A violation raises `LogFormatError` in one line naming the
file, the field and the value (the CLI prints it and exits 2).

Resource caps (what a real log needs, with room): our town runs 51 actors at a time and a SUMO
city district a few hundred, so at most `MAX_ACTORS_PER_STEP` actors in one step; the dense
(T, N) state table may hold at most `DENSE_PER_ROW` cells per recorded (step, actor) row plus
`DENSE_SLACK_CELLS` (vehicles entering and leaving a SUMO drive fill about 1/12 of it; a log
with each actor in one step only fills 1/N) and never more than `MAX_STATE_CELLS`; light ids
are signal groups of the log's own map; a decision carries at most `MAX_TERM_KEYS` distinct
term names over the run (a policy's trace has about a dozen).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from sffaudit.errors import LogFormatError
from sffaudit.log.types import ActorKind, EventKind, LightState, StateSeries, VehicleSpec

MAX_ACTORS_PER_STEP = 4096
DENSE_PER_ROW = 32
DENSE_SLACK_CELLS = 1 << 20
MAX_STATE_CELLS = 50_000_000
MAX_TERM_KEYS = 256
# Plausibility bounds far outside any drive, so squares, float32 casts (viewers) and sums stay
# finite: coordinates within 10,000 km, boxes up to 1 km, speeds and accelerations up to 1,000.
MAX_DT_S = 60.0  # a simulator step, or a sparse SUMO FCD period, is far below a minute
MAX_COORD_M = 1e7
MAX_SIZE_M = 1e3
MAX_SPEED_MPS = 1e3

_FIX = "re-record or re-import the log"


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _bad(where: str, field: str, value: Any, expected: str) -> LogFormatError:
    return LogFormatError(
        f"{where}: {field} is {_show(value)}, expected {expected}; {_FIX}."
    )


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v: Any) -> bool:
    return (isinstance(v, int | float) and not isinstance(v, bool)) and math.isfinite(v)


# ============================================================================ metadata
_META_TYPES: dict[str, tuple[str, Any]] = {
    "schema_version": ("an integer", _is_int),
    "source": ("a string", lambda v: isinstance(v, str)),
    "seed": ("an integer", _is_int),
    "dt_s": (f"a finite number in (0, {MAX_DT_S:g}] [s]",
             lambda v: _is_number(v) and 0 < v <= MAX_DT_S),
    "steps_planned": ("an integer >= 0", lambda v: _is_int(v) and v >= 0),
    "policy": ("a string", lambda v: isinstance(v, str)),
    "policy_params": ("a JSON object", lambda v: isinstance(v, Mapping)),
    "scenario": ("a JSON object", lambda v: isinstance(v, Mapping)),
    "ego_id": ("an integer (-1: no ego)", lambda v: _is_int(v) and v >= -1),
    "vehicle_specs": ("a JSON object", lambda v: isinstance(v, Mapping)),
    "package_versions": ("a JSON object", lambda v: isinstance(v, Mapping)),
    "git_commit": ("a string", lambda v: isinstance(v, str)),
}
# max_brake_mps2 > 0: the safety procedure brakes at it (a 0 would never stop)
_SPEC_POSITIVE = ("length_m", "width_m", "wheelbase_m", "max_brake_mps2")
_SPEC_NON_NEGATIVE = ("max_accel_mps2", "comfort_brake_mps2", "max_steer_rad")


def check_meta(d: Mapping[str, Any], where: str) -> None:
    """The `run` metadata document (already JSON-decoded, version checked) or raise."""
    for name, (expected, ok) in _META_TYPES.items():
        if name not in d:
            raise LogFormatError(f"{where}: the run metadata lacks field {name!r}; {_FIX}.")
        if not ok(d[name]):
            raise _bad(where, f"run metadata field {name!r}", d[name], expected)
    kinds = {int(k) for k in ActorKind}
    for key, spec in d["vehicle_specs"].items():
        field = f"run metadata vehicle_specs[{key!r}]"
        if not isinstance(spec, Mapping):
            raise _bad(where, field, spec, "a JSON object")
        if not (key.lstrip("-").isdigit() and int(key) in kinds):
            raise _bad(where, f"run metadata vehicle_specs key {key!r}", key, "an ActorKind")
        try:
            VehicleSpec.from_dict(spec)
        except LogFormatError as exc:
            raise LogFormatError(f"{where}: {exc}") from None
        if not (_is_int(spec["kind"]) and spec["kind"] == int(key)):
            raise _bad(where, f"{field}.kind", spec["kind"], f"the integer {int(key)}")
        if not isinstance(spec["name"], str):
            raise _bad(where, f"{field}.name", spec["name"], "a string")
        for name in _SPEC_POSITIVE + _SPEC_NON_NEGATIVE:
            v = spec[name]
            low = 0.0 if name in _SPEC_NON_NEGATIVE else math.nextafter(0.0, 1.0)
            if not (_is_number(v) and v >= low):
                what = "> 0" if low > 0 else ">= 0"
                raise _bad(where, f"{field}.{name}", v, f"a finite number {what}")


def check_run_end(end: Any, where: str) -> None:
    """The `run_end` metadata document: an object, `interrupted` a bool, counts >= 0."""
    if not isinstance(end, Mapping):
        raise _bad(where, "the run_end metadata", end, "a JSON object")
    if "interrupted" in end and not isinstance(end["interrupted"], bool):
        raise _bad(where, "run_end field 'interrupted'", end["interrupted"], "true or false")
    if "steps_written" in end and not (_is_int(end["steps_written"]) and end["steps_written"] >= 0):
        raise _bad(where, "run_end field 'steps_written'", end["steps_written"], "an integer >= 0")
    if "reason" in end and not isinstance(end["reason"], str):
        raise _bad(where, "run_end field 'reason'", end["reason"], "a string")


def reconcile_run_end(end: Any, steps_read: int) -> tuple[dict[str, Any] | None, bool]:
    """The `run_end` document (checked by `check_run_end`) against the `steps_read` state
    steps the file actually holds. A claim of `steps_written` that differs from them (a lying or
    damaged close) makes the recording interrupted with the true count: returns a copy with
    `interrupted` true, `steps_written` the steps read, `steps_claimed` the claim and `reason`
    saying so, and True; otherwise (`end`, False). None (no run_end) stays None."""
    if end is None or "steps_written" not in end or int(end["steps_written"]) == steps_read:
        return (dict(end) if end is not None else None), False
    claimed = int(end["steps_written"])
    said = str(end.get("reason") or "")
    reason = f"run_end claims {claimed} steps written but the file holds {steps_read}"
    return {
        **end,
        "interrupted": True,
        "steps_written": int(steps_read),
        "steps_claimed": claimed,
        "reason": f"{reason}; {said}" if said else reason,
    }, True


# ============================================================================ resource caps
def check_state_size(steps: int, actors: int, rows: int, per_step_max: int, where: str) -> None:
    """Before the dense (T, N) state table is built: the caps of the module docstring."""
    if per_step_max > MAX_ACTORS_PER_STEP:
        raise LogFormatError(
            f"{where}: /sim/state holds {per_step_max} actors in one step, more than the "
            f"{MAX_ACTORS_PER_STEP} this reader handles; split the log."
        )
    cells = steps * actors
    if cells > min(MAX_STATE_CELLS, DENSE_PER_ROW * rows + DENSE_SLACK_CELLS):
        raise LogFormatError(
            f"{where}: /sim/state has {steps} steps x {actors} distinct actors for only {rows} "
            f"rows, too sparse or too large to load ({cells} cells); split the log."
        )


def check_term_keys(n_keys: int, n_entries: int, n_decisions: int, where: str) -> None:
    """Before the (decisions x term keys) table is built."""
    cells = n_keys * n_decisions
    if n_keys > MAX_TERM_KEYS or cells > DENSE_PER_ROW * n_entries + DENSE_SLACK_CELLS:
        raise LogFormatError(
            f"{where}: /ego/decision names {n_keys} distinct terms over {n_decisions} "
            f"decisions, more than the {MAX_TERM_KEYS} a decision trace carries."
        )


# ============================================================================ tables
def _first_bad(where: str, field: str, values: np.ndarray, bad: np.ndarray, expected: str,
               steps: np.ndarray | None = None) -> None:
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        at = f" at step {int(steps[i])}" if steps is not None else ""
        value = values[i]
        raise _bad(where, f"{field}{at}", value.item() if hasattr(value, "item") else value,
                   expected)


def check_states(s: StateSeries, n_lanes: int, where: str) -> None:
    """Times finite and strictly increasing, kinds `ActorKind`, lanes -1 or a lane of the map,
    sizes, coordinates, speeds (>= 0) and accelerations within the plausibility bounds above
    (every float is checked finite on decode)."""
    _first_bad(where, "/sim/state t_s", s.t_s, ~np.isfinite(s.t_s), "a finite time [s]", s.steps)
    if s.n_steps > 1:
        back = np.concatenate(([False], np.diff(s.t_s) <= 0))
        _first_bad(where, "/sim/state t_s", s.t_s, back, "a time after the step before", s.steps)
    _first_bad(where, "/sim/state step", s.steps, s.steps < 0, "a step >= 0")
    v = s.valid
    row_steps = np.broadcast_to(s.steps[:, None], v.shape)[v]
    kinds = s.kind[v]
    _first_bad(where, "/sim/state kind", kinds, (kinds < 0) | (kinds > max(ActorKind)),
               f"an ActorKind 0..{int(max(ActorKind))}", row_steps)
    lanes = s.lane[v]
    _first_bad(where, "/sim/state lane", lanes, (lanes < -1) | (lanes >= n_lanes),
               f"-1 or a lane index below {n_lanes}", row_steps)
    for f in ("length", "width"):
        a = getattr(s, f)[v]
        _first_bad(where, f"/sim/state {f}", a, ~((a > 0) & (a <= MAX_SIZE_M)),
                   f"a size in (0, {MAX_SIZE_M:g}] [m]", row_steps)
    for f in ("x", "y"):
        a = getattr(s, f)[v]
        _first_bad(where, f"/sim/state {f}", a, np.abs(a) > MAX_COORD_M,
                   f"a coordinate within +-{MAX_COORD_M:g} m", row_steps)
    speed = s.speed[v]
    _first_bad(where, "/sim/state speed", speed, (speed < 0) | (speed > MAX_SPEED_MPS),
               f"a speed in [0, {MAX_SPEED_MPS:g}] [m/s]", row_steps)
    accel = s.accel[v]
    _first_bad(where, "/sim/state accel", accel, np.abs(accel) > MAX_SPEED_MPS,
               f"an acceleration within +-{MAX_SPEED_MPS:g} [m/s^2]", row_steps)


def check_ego(ego_id: int, s: StateSeries, where: str) -> None:
    """An ego id >= 0 names an actor of /sim/state (-1: a log without an ego) once the log
    holds a step: an ego that never appears would be audited as "no ego collision" instead of
    as no ego at all. (A log without steps, or cut before its first chunk, is judged by the
    reader and the audit as such.)"""
    if ego_id >= 0 and s.n_steps > 0 and not np.isin(ego_id, s.ids):
        raise _bad(where, "run metadata field 'ego_id'", ego_id,
                   "an actor id of /sim/state or -1 (no ego)")


def check_lights(ids: np.ndarray, states: np.ndarray, n_signals: int, where: str) -> None:
    """Light ids (flat, every message) are signal groups of the map; states `LightState`."""
    _first_bad(where, "/sim/lights id", ids, (ids < 0) | (ids >= n_signals),
               f"a signal group below {n_signals}")
    _first_bad(where, "/sim/lights state", states, (states < 0) | (states > max(LightState)),
               f"a LightState 0..{int(max(LightState))}")


def check_decisions(decisions: pd.DataFrame, s: StateSeries, where: str) -> None:
    """One decision per recorded step at most, at a step that exists, with finite controls."""
    if not len(decisions):
        return
    steps = decisions["step"].to_numpy()
    t_s = decisions["t_s"].to_numpy()
    _first_bad(where, "/ego/decision step", steps, ~np.isin(steps, s.steps),
               "a step of /sim/state")
    if steps.shape[0] > 1:
        back = np.concatenate(([False], np.diff(steps) <= 0))
        _first_bad(where, "/ego/decision step", steps, back, "a step after the one before")
    _first_bad(where, "/ego/decision t_s", t_s, ~np.isfinite(t_s), "a finite time [s]", steps)
    for c in ("nominal_accel_mps2", "nominal_steer_rad", "accel_mps2", "steer_rad"):
        a = decisions[c].to_numpy(dtype=np.float64)
        _first_bad(where, f"/ego/decision {c}", a, ~np.isfinite(a), "a finite number", steps)


def check_events(events: pd.DataFrame, s: StateSeries, where: str) -> None:
    """Known kinds, at a recorded step, naming actors of the log (-1 where none applies;
    a collision names its actor)."""
    if not len(events):
        return
    steps = events["step"].to_numpy()
    kinds = events["kind"].to_numpy(dtype=object)
    known = np.isin(kinds, np.array([k.value for k in EventKind], dtype=object))
    _first_bad(where, "/sim/events kind", kinds, ~known, "an EventKind", steps)
    _first_bad(where, "/sim/events step", steps, ~np.isin(steps, s.steps),
               "a step of /sim/state")
    for c in ("t_s", "x", "y"):
        a = events[c].to_numpy(dtype=np.float64)
        _first_bad(where, f"/sim/events {c}", a, ~np.isfinite(a), "a finite number", steps)
    collision = kinds == EventKind.COLLISION.value
    for c in ("actor", "other"):
        a = events[c].to_numpy()
        bad = ~np.isin(a, s.ids) & ((a != -1) | (collision & (c == "actor")))
        _first_bad(where, f"/sim/events {c}", a, bad, "an actor id of /sim/state", steps)
    other = events["other"].to_numpy()
    _first_bad(where, "/sim/events other", other, collision & (other == events["actor"].to_numpy()),
               "an actor other than the colliding one", steps)


__all__ = [
    "MAX_ACTORS_PER_STEP",
    "MAX_DT_S",
    "MAX_STATE_CELLS",
    "MAX_TERM_KEYS",
    "check_decisions",
    "check_ego",
    "check_events",
    "check_lights",
    "check_meta",
    "check_run_end",
    "reconcile_run_end",
    "check_state_size",
    "check_states",
    "check_term_keys",
]
