"""RSS dynamics parameters, named as in ad-rss-lib (`ad::rss::world::RssDynamics`).

Our API takes every deceleration as a POSITIVE number [m/s^2]; ad-rss stores them negative
(`brake_max <= brake_min <= brake_min_correct < 0`). Defaults are CARLA's
(`RssCheck::GetDefaultVehicleDynamics`): response time 1.0 s for the ego; the other vehicles get
2.0 s (`other_vehicle_dynamics`), and CARLA sets their acceleration to 0 when they stand still
(`standing_other_dynamics`), so a parked car is not assumed to leap forward.

The numba kernels read dynamics as float64 vectors in `DYN_FIELDS` order, one (10,) vector per
vehicle (`dynamics_vector`) or an (M, 10) matrix for M objects (`dynamics_matrix`), indexed by
the column constants `ACC` ... `MIN_LON`.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from sffaudit.errors import ConfigError

DYN_FIELDS = (
    "alpha_lon_accel_max",
    "alpha_lon_brake_max",
    "alpha_lon_brake_min",
    "alpha_lon_brake_min_correct",
    "alpha_lat_accel_max",
    "alpha_lat_brake_min",
    "lateral_fluctuation_margin",
    "response_time_s",
    "max_speed_on_acceleration_mps",
    "min_longitudinal_safety_distance_m",
)
# the column of each field in a dynamics vector / matrix
ACC, BMAX, BMIN, BCOR, LAT_ACC, LAT_BMIN, MU, T_RESP, VMAX, MIN_LON = range(len(DYN_FIELDS))
STANDING_BELOW_MPS = 0.01  # CARLA's RssCheck: a vehicle slower than this stands still


@dataclass(frozen=True)
class RssDynamics:
    """One vehicle's assumed worst-case behaviour during the RSS response.

    alpha_lon_accel_max: max longitudinal acceleration during the response time [m/s^2];
    alpha_lon_brake_max: the hardest braking anyone may do [m/s^2, positive];
    alpha_lon_brake_min: the braking a rear vehicle at least applies [m/s^2, positive];
    alpha_lon_brake_min_correct: the braking a vehicle in its correct lane applies in an
    opposite-direction constellation [m/s^2, positive];
    alpha_lat_accel_max / alpha_lat_brake_min: lateral acceleration / braking [m/s^2, positive];
    lateral_fluctuation_margin: mu [m]; response_time_s [s];
    max_speed_on_acceleration_mps: the speed cap reached while accelerating in the response
    time [m/s]; min_longitudinal_safety_distance_m: added after the clamp at 0 [m].

    Fields may be floats or numpy arrays broadcasting against the speeds (per-object dynamics).
    Ordering is enforced: brake_max >= brake_min >= brake_min_correct > 0.
    """

    alpha_lon_accel_max: Any = 3.5
    alpha_lon_brake_max: Any = 8.0
    alpha_lon_brake_min: Any = 4.0
    alpha_lon_brake_min_correct: Any = 3.0
    alpha_lat_accel_max: Any = 0.2
    alpha_lat_brake_min: Any = 0.8
    lateral_fluctuation_margin: Any = 0.1
    response_time_s: Any = 1.0
    max_speed_on_acceleration_mps: Any = 100.0
    min_longitudinal_safety_distance_m: Any = 0.0

    def __post_init__(self) -> None:
        for name in DYN_FIELDS:
            v = np.asarray(getattr(self, name), dtype=np.float64)
            if not np.all(np.isfinite(v)):
                raise ConfigError(f"RssDynamics.{name} must be finite; got {getattr(self, name)}.")
            if np.any(v < 0):
                raise ConfigError(
                    f"RssDynamics.{name} must be >= 0 (decelerations are positive numbers in "
                    f"sffaudit); got {getattr(self, name)}."
                )
        bmax = np.asarray(self.alpha_lon_brake_max)
        bmin = np.asarray(self.alpha_lon_brake_min)
        bcor = np.asarray(self.alpha_lon_brake_min_correct)
        if np.any(bcor <= 0) or np.any(bmin < bcor) or np.any(bmax < bmin):
            raise ConfigError(
                "RssDynamics needs alpha_lon_brake_max >= alpha_lon_brake_min >= "
                "alpha_lon_brake_min_correct > 0; fix the dynamics parameters."
            )
        if np.any(np.asarray(self.alpha_lat_brake_min) <= 0):
            raise ConfigError("RssDynamics.alpha_lat_brake_min must be > 0.")
        if np.any(np.asarray(self.response_time_s) <= 0):
            raise ConfigError("RssDynamics.response_time_s must be > 0 (as ad-rss requires).")

    def replace(self, **changes: Any) -> RssDynamics:
        return dataclasses.replace(self, **changes)

    def take(self, index: Any) -> RssDynamics:
        """Per-object dynamics selected by `index` (fields that are scalars stay scalars)."""
        out = {}
        for name in DYN_FIELDS:
            v = getattr(self, name)
            out[name] = np.asarray(v)[index] if np.ndim(v) else v
        return RssDynamics(**out)

    def to_dict(self) -> dict[str, float]:
        return {name: float(np.asarray(getattr(self, name)).mean()) for name in DYN_FIELDS}


def ego_vehicle_dynamics() -> RssDynamics:
    """CARLA's default ego dynamics (response time 1.0 s)."""
    return RssDynamics()


def other_vehicle_dynamics() -> RssDynamics:
    """CARLA's default dynamics for other vehicles: as the ego but response time 2.0 s."""
    return RssDynamics(response_time_s=2.0)


def standing_other_dynamics(
    dyn: RssDynamics, speed_mps: np.ndarray, standing_below_mps: float = STANDING_BELOW_MPS
) -> RssDynamics:
    """Per-object copy of `dyn` with alpha_lon_accel_max = 0 where the object stands still
    (CARLA's RssCheck does this for standing vehicles). speed_mps: (M,) [m/s]."""
    speed_mps = np.asarray(speed_mps, dtype=np.float64)
    accel = np.where(np.abs(speed_mps) < standing_below_mps, 0.0, dyn.alpha_lon_accel_max)
    return dyn.replace(alpha_lon_accel_max=accel)


def dynamics_vector(dyn: RssDynamics) -> np.ndarray:
    """(10,) float64 of scalar dynamics `dyn` in `DYN_FIELDS` order."""
    return np.array([float(getattr(dyn, f)) for f in DYN_FIELDS])


def dynamics_matrix(dyn: RssDynamics, m: int) -> np.ndarray:
    """(m, 10) float64 rows of `dyn` in `DYN_FIELDS` order (fields may be (m,))."""
    cols = [np.asarray(getattr(dyn, f), dtype=np.float64) for f in DYN_FIELDS]
    if all(c.ndim == 0 for c in cols):
        return np.tile(np.array([float(c) for c in cols]), (m, 1))
    return np.stack([np.broadcast_to(c, (m,)) for c in cols], axis=1)


def standing_dynamics_matrix(
    dyn: RssDynamics, speed_mps: np.ndarray, standing_below_mps: float = STANDING_BELOW_MPS
) -> np.ndarray:
    """(M, 10) dynamics of M objects: `dyn` with accel max 0 for those standing still (the
    matrix form of `standing_other_dynamics`, without building an RssDynamics)."""
    m = int(np.shape(speed_mps)[0])
    try:
        mat = np.repeat(_dynamics_row(dyn)[None, :], m, axis=0)  # scalar dynamics: cached row
    except TypeError:  # array fields are unhashable
        mat = dynamics_matrix(dyn, m)
    mat[np.abs(speed_mps) < standing_below_mps, ACC] = 0.0
    return mat


@functools.lru_cache(maxsize=8)
def _dynamics_row(dyn: RssDynamics) -> np.ndarray:
    """`dynamics_vector(dyn)` of hashable (scalar) dynamics, cached: the RSS policy needs it
    every step. Callers copy it."""
    return dynamics_vector(dyn)
