"""SUMO vehicle types: sizes, limits and our `ActorKind` for each `vType` id.

Read from any file holding `<vType>` elements (an additional file, a routes file, inside
`<vTypeDistribution>` too). Attributes a vType leaves out take SUMO's defaults for its vClass
(SUMO documentation, "Vehicle Type Parameter Defaults"); a type id nobody defines falls back to
SUMO's default passenger car only when the user asks for it (`sized_types`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sffaudit.importers.xmlstream import SumoInputError, XmlLimits, attr_float, attr_str, iter_xml
from sffaudit.log.types import ActorKind, VehicleSpec

WHEELBASE_PER_LENGTH = 0.6  # wheelbase ~ 0.6 L when the vType says nothing about it
DEFAULT_MAX_STEER_RAD = 0.6  # SUMO has no steering; a typical car's front-wheel limit


@dataclass(frozen=True)
class VClassDefaults:
    """SUMO's defaults of one vClass: box [m], accel, decel, emergencyDecel [m/s^2]."""

    length_m: float
    width_m: float
    accel_mps2: float
    decel_mps2: float
    emergency_decel_mps2: float


_PASSENGER = VClassDefaults(5.0, 1.8, 2.6, 4.5, 9.0)
VCLASS_DEFAULTS: Mapping[str, VClassDefaults] = {
    "passenger": _PASSENGER,
    "private": _PASSENGER,
    "taxi": _PASSENGER,
    "hov": _PASSENGER,
    "evehicle": _PASSENGER,
    "custom1": _PASSENGER,
    "custom2": _PASSENGER,
    "delivery": VClassDefaults(6.5, 2.16, 2.6, 4.5, 9.0),
    "emergency": VClassDefaults(6.5, 2.16, 2.6, 4.5, 9.0),
    "truck": VClassDefaults(7.1, 2.4, 1.3, 4.0, 7.0),
    "trailer": VClassDefaults(16.5, 2.55, 1.1, 4.0, 7.0),
    "bus": VClassDefaults(12.0, 2.5, 1.2, 4.0, 7.0),
    "coach": VClassDefaults(14.0, 2.6, 2.0, 4.0, 7.0),
    "motorcycle": VClassDefaults(2.2, 0.9, 6.0, 10.0, 10.0),
    "moped": VClassDefaults(2.1, 0.8, 1.1, 7.0, 10.0),
    "bicycle": VClassDefaults(1.6, 0.65, 1.2, 3.0, 7.0),
    "pedestrian": VClassDefaults(0.215, 0.478, 1.5, 2.0, 5.0),
}

_KIND_BY_SHAPE: Mapping[str, ActorKind] = {
    "firebrigade": ActorKind.FIRE_ENGINE,
    "passenger/van": ActorKind.VAN,
    "delivery": ActorKind.VAN,
    "emergency": ActorKind.VAN,
    "passenger/wagon": ActorKind.SUV,
}
_KIND_BY_VCLASS: Mapping[str, ActorKind] = {
    "passenger": ActorKind.SEDAN,
    "private": ActorKind.SEDAN,
    "taxi": ActorKind.SEDAN,
    "hov": ActorKind.SEDAN,
    "evehicle": ActorKind.SEDAN,
    "delivery": ActorKind.VAN,
    "emergency": ActorKind.VAN,
    "truck": ActorKind.FIRE_ENGINE,  # our heaviest kind: a rigid truck of about the same size
    "trailer": ActorKind.FIRE_ENGINE,
}


def actor_kind(vclass: str, gui_shape: str = "") -> ActorKind:
    """Our kind for a SUMO vClass and guiShape (guiShape wins: "firebrigade" is an emergency
    vClass drawn as a fire engine)."""
    if gui_shape in _KIND_BY_SHAPE:
        return _KIND_BY_SHAPE[gui_shape]
    return _KIND_BY_VCLASS.get(vclass, ActorKind.OTHER)


@dataclass(frozen=True)
class VType:
    """One SUMO vType with every attribute we use resolved (explicit or vClass default)."""

    type_id: str
    vclass: str
    gui_shape: str
    length_m: float
    width_m: float
    accel_mps2: float
    decel_mps2: float
    emergency_decel_mps2: float

    @property
    def kind(self) -> ActorKind:
        return actor_kind(self.vclass, self.gui_shape)

    def spec(self) -> VehicleSpec:
        """A `VehicleSpec` for the run metadata (wheelbase 0.6 L, SUMO has no steering limit)."""
        return VehicleSpec(
            kind=int(self.kind),
            name=self.type_id,
            length_m=self.length_m,
            width_m=self.width_m,
            wheelbase_m=WHEELBASE_PER_LENGTH * self.length_m,
            max_accel_mps2=self.accel_mps2,
            comfort_brake_mps2=self.decel_mps2,
            max_brake_mps2=max(self.emergency_decel_mps2, self.decel_mps2),
            max_steer_rad=DEFAULT_MAX_STEER_RAD,
        )


def default_vtype(type_id: str, vclass: str = "passenger") -> VType:
    """SUMO's defaults for `vclass` under the name `type_id`."""
    d = VCLASS_DEFAULTS.get(vclass, _PASSENGER)
    return VType(
        type_id,
        vclass,
        "",
        d.length_m,
        d.width_m,
        d.accel_mps2,
        d.decel_mps2,
        d.emergency_decel_mps2,
    )


def _vtype_from_attrs(attrs: dict[str, str], path: Path, what: str) -> VType:
    type_id = attr_str(attrs, "id", path, what)
    vclass = attrs.get("vClass", "passenger")
    base = default_vtype(type_id, vclass)
    vt = VType(
        type_id=type_id,
        vclass=vclass,
        gui_shape=attrs.get("guiShape", ""),
        length_m=attr_float(attrs, "length", path, what, base.length_m),
        width_m=attr_float(attrs, "width", path, what, base.width_m),
        accel_mps2=attr_float(attrs, "accel", path, what, base.accel_mps2),
        decel_mps2=attr_float(attrs, "decel", path, what, base.decel_mps2),
        emergency_decel_mps2=attr_float(
            attrs, "emergencyDecel", path, what, base.emergency_decel_mps2
        ),
    )
    if vt.length_m <= 0 or vt.width_m <= 0:
        raise SumoInputError(
            f"{what} file {path} gives vType {type_id!r} a non-positive length or width."
        )
    if vt.decel_mps2 <= 0:
        raise SumoInputError(f"{what} file {path} gives vType {type_id!r} a non-positive decel.")
    return vt


def read_vtypes(path: str | Path, limits: XmlLimits | None = None) -> dict[str, VType]:
    """All `<vType>` elements of `path` by id (streamed). Raises `SumoInputError`."""
    path = Path(path)
    out: dict[str, VType] = {}
    for _event, _tag, attrs in iter_xml(path, frozenset({"vType"}), "vType", limits):
        if attrs is not None:
            vt = _vtype_from_attrs(attrs, path, "vType")
            out[vt.type_id] = vt
    return out


def sized_types(
    types: tuple[str, ...],
    resolved: list[VType | None],
    unknown: tuple[str, ...],
    default_size_m: tuple[float, float] | None,
    fcd_path: Path,
    types_path: str | Path | None,
) -> list[VType]:
    """One VType per actor (`types` (N,) type ids, `resolved` the vType found for each or
    None; `unknown` the sorted ids found nowhere). Unknown types get `default_size_m`
    (length, width) [m] on SUMO's passenger defaults, or, without it, raise `SumoInputError`
    naming them."""
    if unknown and default_size_m is None:
        shown = ", ".join(repr(t) for t in unknown[:10]) + (" ..." if len(unknown) > 10 else "")
        src = f"not in types file {types_path}" if types_path is not None else "no --types"
        raise SumoInputError(
            f"FCD file {fcd_path} uses vehicle types without sizes: {shown} ({src}); pass "
            "--types with their vTypes or --default-size LENGTH WIDTH."
        )
    if default_size_m is not None:
        length, width = default_size_m
        if not (np.isfinite(length) and np.isfinite(width) and length > 0 and width > 0):
            raise SumoInputError(f"--default-size {length} {width}: both must be positive.")
    out = []
    for t, v in zip(types, resolved, strict=True):
        if v is None:
            assert default_size_m is not None
            v = dataclasses.replace(
                default_vtype(t), length_m=default_size_m[0], width_m=default_size_m[1]
            )
        out.append(v)
    return out
