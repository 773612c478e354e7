"""The data contract: the types every part of sffaudit exchanges.

Producers (the simulator, the SUMO importer) and consumers (policies, audit, predictor, reports)
share these, the way message definitions are shared in robotics stacks.

Frame: right-handed, x east, y north, metres; yaw in radians counter-clockwise from +x. An actor's
position is the centre of its bounding box. Speeds m/s, accelerations m/s^2, steer in radians
(front-wheel angle, positive = left). Time step k, t = k * dt_s.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from sffaudit.errors import InvalidStateError, LogFormatError

SCHEMA_VERSION = 1


class ActorKind(enum.IntEnum):
    """Vehicle kind (blueprint family). `OTHER` is for imported actors of unknown kind."""

    SEDAN = 0
    SUV = 1
    VAN = 2
    FIRE_ENGINE = 3
    OTHER = 4


class ActorFlag(enum.IntFlag):
    """Bit flags in `ActorStates.flags`."""

    NONE = 0
    EGO = 1
    COLLIDED = 2  # involved in a collision, stopped, waiting to be removed
    LANE_CHANGING = 4
    IGNORING_LIGHTS = 8  # an aggressive driver decided to run this light
    IGNORING_VEHICLES = (
        16  # an aggressive driver ignores the surroundings (e.g. forced lane change)
    )


class LightState(enum.IntEnum):
    """Traffic-light state of one signal group."""

    RED = 0
    YELLOW = 1
    GREEN = 2
    OFF = 3


class EventKind(enum.StrEnum):
    """Kinds of `Event` on the `/sim/events` channel."""

    COLLISION = "collision"
    ARRIVAL = "arrival"
    RED_LIGHT = "red_light"
    LANE_CHANGE = "lane_change"
    SPAWN = "spawn"
    DESPAWN = "despawn"


_FLOAT_FIELDS = ("x", "y", "yaw", "speed", "accel", "steer", "length", "width")
_ALL_FIELDS = ("id", "kind", *_FLOAT_FIELDS, "lane", "flags")
_DTYPES: dict[str, Any] = {
    "id": np.int64,
    "kind": np.int8,
    "lane": np.int32,
    "flags": np.uint32,
    **{f: np.float64 for f in _FLOAT_FIELDS},
}


@dataclass(frozen=True)
class ActorStates:
    """State of N actors at one instant, struct of arrays (waymax style). All arrays shape (N,).

    id: int64 stable actor id; kind: int8 `ActorKind`; x, y: box centre [m]; yaw [rad];
    speed [m/s] along the heading (>= 0 for forward driving); accel [m/s^2] longitudinal;
    steer [rad] front-wheel angle; length, width: box size [m]; lane: int32 lane index in the
    `RoadMap` (-1 unknown / off map); flags: uint32 `ActorFlag` bits.
    """

    id: np.ndarray
    kind: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    steer: np.ndarray
    length: np.ndarray
    width: np.ndarray
    lane: np.ndarray
    flags: np.ndarray

    @staticmethod
    def field_names() -> tuple[str, ...]:
        return _ALL_FIELDS

    @classmethod
    def from_arrays(cls, **arrays: Any) -> ActorStates:
        """Build from array-likes, casting each column to its canonical dtype."""
        missing = set(_ALL_FIELDS) - set(arrays)
        if missing:
            raise InvalidStateError(f"ActorStates is missing columns {sorted(missing)}.")
        cols = {f: np.ascontiguousarray(arrays[f], dtype=_DTYPES[f]) for f in _ALL_FIELDS}
        n = cols["id"].shape
        for f, a in cols.items():
            if a.shape != n or a.ndim != 1:
                raise InvalidStateError(
                    f"ActorStates column {f!r} has shape {a.shape}, expected {n} like 'id'."
                )
        return cls(**cols)

    @classmethod
    def empty(cls) -> ActorStates:
        return cls.from_arrays(**{f: np.zeros(0) for f in _ALL_FIELDS})

    def validate(self) -> ActorStates:
        """Raise `InvalidStateError` if any float column holds NaN/inf or sizes are not > 0."""
        for f in _FLOAT_FIELDS:
            a = getattr(self, f)
            if not np.all(np.isfinite(a)):
                bad = int(np.flatnonzero(~np.isfinite(a))[0])
                raise InvalidStateError(
                    f"ActorStates column {f!r} holds a non-finite value for actor id "
                    f"{int(self.id[bad])}; the state cannot be audited."
                )
        if np.any(self.length <= 0) or np.any(self.width <= 0):
            raise InvalidStateError("ActorStates has a non-positive length or width.")
        return self

    @property
    def n(self) -> int:
        return int(self.id.shape[0])

    @property
    def xy(self) -> np.ndarray:
        """(N, 2) box centres [m]."""
        return np.stack([self.x, self.y], axis=-1)

    @property
    def heading(self) -> np.ndarray:
        """(N, 2) unit heading vectors."""
        return np.stack([np.cos(self.yaw), np.sin(self.yaw)], axis=-1)

    @property
    def velocity(self) -> np.ndarray:
        """(N, 2) velocity [m/s]."""
        return self.heading * self.speed[:, None]

    @property
    def is_ego(self) -> np.ndarray:
        """(N,) bool."""
        return (self.flags & np.uint32(ActorFlag.EGO)) != 0

    @property
    def corners(self) -> np.ndarray:
        """(N, 4, 2) box corners [m], counter-clockwise from front-left... front-right."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        hl, hw = self.length / 2, self.width / 2
        # local corners: (+hl,+hw), (-hl,+hw), (-hl,-hw), (+hl,-hw) -> CCW
        lx = np.stack([hl, -hl, -hl, hl], axis=-1)
        ly = np.stack([hw, hw, -hw, -hw], axis=-1)
        wx = self.x[:, None] + c[:, None] * lx - s[:, None] * ly
        wy = self.y[:, None] + s[:, None] * lx + c[:, None] * ly
        return np.stack([wx, wy], axis=-1)

    def take(self, index: Any) -> ActorStates:
        """Rows selected by an integer index array or a boolean mask."""
        return ActorStates(**{f: getattr(self, f)[index] for f in _ALL_FIELDS})

    def replace(self, **changes: Any) -> ActorStates:
        return dataclasses.replace(self, **changes)

    def index_of(self, actor_id: int) -> int:
        """Row of `actor_id`, or -1."""
        hits = np.flatnonzero(self.id == actor_id)
        return int(hits[0]) if hits.size else -1


@dataclass(frozen=True)
class StateSeries:
    """States over time: every column shaped (T, N) plus `valid` (T, N) bool.

    Column j is always actor `ids[j]`; where `valid[k, j]` is False the actor did not exist at
    step k and the values are zero. `steps` (T,) int64 and `t_s` (T,) float64 give each row's
    step index and time [s].
    """

    steps: np.ndarray
    t_s: np.ndarray
    ids: np.ndarray
    valid: np.ndarray
    kind: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    steer: np.ndarray
    length: np.ndarray
    width: np.ndarray
    lane: np.ndarray
    flags: np.ndarray

    @property
    def n_steps(self) -> int:
        return int(self.steps.shape[0])

    @property
    def n_actors(self) -> int:
        return int(self.ids.shape[0])

    def at(self, k: int) -> ActorStates:
        """The valid actors at row k as `ActorStates`."""
        m = self.valid[k]
        cols = {f: getattr(self, f)[k, m] for f in _ALL_FIELDS if f != "id"}
        return ActorStates(id=self.ids[m], **cols)

    def column(self, actor_id: int) -> int:
        """Column of `actor_id`, or -1."""
        hits = np.flatnonzero(self.ids == actor_id)
        return int(hits[0]) if hits.size else -1


@dataclass(frozen=True)
class TrafficLights:
    """Signal-group states at one step. `ids` (G,) int32 signal ids of the `RoadMap`,
    `state` (G,) int8 `LightState`."""

    ids: np.ndarray
    state: np.ndarray


@dataclass(frozen=True)
class Decision:
    """One ego decision and the named terms that chose it.

    accel [m/s^2], steer [rad]. `binding_actor` is the id of the actor behind the binding
    constraint (-1 if none). `rho` is the safety potential with that actor (m^2 s in `spacetime`
    mode), `force` the safety force on the ego (-d rho/d x_ego for x = (px, py, yaw, v)),
    `margin` the constraint margin (>= 0 satisfied). `terms` holds any further named numbers
    (policy-specific), `rationale` a one-line human explanation built from these fields.
    """

    step: int
    policy: str
    nominal_accel_mps2: float
    nominal_steer_rad: float
    accel_mps2: float
    steer_rad: float
    binding_actor: int = -1
    rho: float = 0.0
    force: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    margin: float = 0.0
    rationale: str = ""
    terms: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Event:
    """Something that happened at one step. `actor`/`other` are actor ids (-1 if n/a);
    x, y where it happened [m]; `detail` free text (for example the light id or lane ids)."""

    step: int
    t_s: float
    kind: EventKind
    actor: int
    other: int = -1
    x: float = 0.0
    y: float = 0.0
    detail: str = ""


@dataclass(frozen=True)
class VehicleSpec:
    """Per-kind vehicle parameters that travel in the run metadata so the audit can rebuild
    dynamics and safety procedures without the simulator. Units in the names."""

    kind: int
    name: str
    length_m: float
    width_m: float
    wheelbase_m: float
    max_accel_mps2: float
    comfort_brake_mps2: float  # positive number: comfortable deceleration
    max_brake_mps2: float  # positive number: maximum deceleration
    max_steer_rad: float

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> VehicleSpec:
        """The spec of one `to_dict()` document; `LogFormatError` naming the missing fields."""
        names = [f.name for f in dataclasses.fields(cls)]
        missing = [n for n in names if n not in d]
        if missing:
            raise LogFormatError(
                f"a vehicle spec in the run metadata lacks {missing}; re-record or re-import "
                "the log."
            )
        return cls(**{n: d[n] for n in names})


@dataclass(frozen=True)
class RunMeta:
    """The `run` metadata record of a log, as one JSON document.

    `scenario` is the full scenario configuration as a plain dict; `vehicle_specs` is the JSON
    form, `VehicleSpec.to_dict()` keyed by `ActorKind` value as str (kept as it is on disk, so
    logs stay byte-identical); read it through `specs` / `spec(kind)`, the typed view. `source`
    says who made the log ("sffaudit-sim", "sumo").
    """

    schema_version: int
    source: str
    seed: int
    dt_s: float
    steps_planned: int
    policy: str
    policy_params: Mapping[str, Any]
    scenario: Mapping[str, Any]
    ego_id: int
    vehicle_specs: Mapping[str, Mapping[str, Any]]
    package_versions: Mapping[str, str]
    git_commit: str

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RunMeta:
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: d[k] for k in names if k in d})

    @property
    def specs(self) -> Mapping[int, VehicleSpec]:
        """The vehicle specs keyed by `ActorKind` value (an `ActorKind` works as a key), as a
        read-only mapping; `LogFormatError` if one lacks a field."""
        return MappingProxyType(
            {int(k): VehicleSpec.from_dict(v) for k, v in (self.vehicle_specs or {}).items()}
        )

    def spec(self, kind: ActorKind | int) -> VehicleSpec | None:
        """The spec of vehicle kind `kind`, or None when the log does not describe that kind."""
        return self.specs.get(int(kind))
