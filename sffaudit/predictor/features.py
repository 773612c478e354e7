"""The predictor's state vector and the per-kind vehicle parameters it reads from run metadata.

The state vector is built from one instant only (no history), so the SFF policy can call the
predictor on a live observation: speed, longitudinal accel, steer, a kinematic yaw-rate estimate,
box size, kind one-hot, the lane's speed limit, whether the lane is a junction connector, and
the lane-changing and collided flags. Each entry is divided by a fixed scale (`FEATURE_SCALES`)
so inputs are of order one without learned normalisation.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from sffaudit.log.roadmap import RoadMap
from sffaudit.log.types import ActorFlag, ActorKind

N_KINDS = len(ActorKind)
FEATURE_NAMES = (
    "speed",
    "accel",
    "steer",
    "yaw_rate",
    "length",
    "width",
    *(f"kind_{k.name.lower()}" for k in ActorKind),
    "lane_speed_limit",
    "in_junction",
    "lane_changing",
    "collided",
)
FEATURE_SCALES = np.array(
    [10.0, 3.0, 0.5, 0.5, 5.0, 2.0, *([1.0] * N_KINDS), 10.0, 1.0, 1.0, 1.0], dtype=np.float32
)
N_FEATURES = len(FEATURE_NAMES)

# Fallbacks when a log carries no vehicle_specs for a kind.
DEFAULT_WHEELBASE_FRACTION = 0.6
DEFAULT_MAX_BRAKE_MPS2 = 6.0


@dataclass(frozen=True)
class KindTable:
    """Per-`ActorKind` parameters: wheelbase_m (K,) [m] (NaN = use 0.6 * length) and
    max_brake_mps2 (K,) [m/s^2, positive]."""

    wheelbase_m: np.ndarray
    max_brake_mps2: np.ndarray

    @classmethod
    def from_specs(cls, vehicle_specs: Mapping[str, Mapping[str, Any]] | None) -> KindTable:
        wheelbase = np.full(N_KINDS, np.nan)
        brake = np.full(N_KINDS, DEFAULT_MAX_BRAKE_MPS2)
        for key, spec in (vehicle_specs or {}).items():
            try:
                k = int(key)
                if 0 <= k < N_KINDS:
                    wheelbase[k] = float(spec.get("wheelbase_m", np.nan))
                    brake[k] = float(spec.get("max_brake_mps2", DEFAULT_MAX_BRAKE_MPS2))
            except (TypeError, ValueError, AttributeError):
                continue
        return cls(wheelbase_m=wheelbase, max_brake_mps2=brake)

    def wheelbase_for(self, kind: np.ndarray, length_m: np.ndarray) -> np.ndarray:
        k = np.clip(np.asarray(kind, dtype=np.int64), 0, N_KINDS - 1)
        wb = self.wheelbase_m[k]
        return np.where(np.isfinite(wb) & (wb > 0), wb, DEFAULT_WHEELBASE_FRACTION * length_m)

    def brake_for(self, kind: np.ndarray) -> np.ndarray:
        k = np.clip(np.asarray(kind, dtype=np.int64), 0, N_KINDS - 1)
        return self.max_brake_mps2[k]


def state_features(
    kind: np.ndarray,
    speed_mps: np.ndarray,
    accel_mps2: np.ndarray,
    steer_rad: np.ndarray,
    length_m: np.ndarray,
    width_m: np.ndarray,
    lane: np.ndarray,
    flags: np.ndarray,
    road_map: RoadMap,
    kinds: KindTable,
) -> np.ndarray:
    """(B, N_FEATURES) float32 scaled state vectors; every input is (B,)."""
    kind = np.clip(np.asarray(kind, dtype=np.int64), 0, N_KINDS - 1)
    lane = np.asarray(lane, dtype=np.int64)
    flags = np.asarray(flags).astype(np.uint32)
    wb = kinds.wheelbase_for(kind, length_m)
    yaw_rate = speed_mps * np.tan(steer_rad) / np.maximum(wb, 0.5)
    on_map = (lane >= 0) & (lane < road_map.n_lanes)
    lane_c = np.where(on_map, lane, 0)
    limit = np.where(on_map, road_map.speed_limit_mps[lane_c], 0.0)
    junction = on_map & (road_map.junction[lane_c] >= 0)
    one_hot = np.eye(N_KINDS, dtype=np.float32)[kind]
    cols = [
        speed_mps,
        accel_mps2,
        steer_rad,
        yaw_rate,
        length_m,
        width_m,
        *one_hot.T,
        limit,
        junction,
        (flags & np.uint32(ActorFlag.LANE_CHANGING)) != 0,
        (flags & np.uint32(ActorFlag.COLLIDED)) != 0,
    ]
    feats = np.stack([np.asarray(c, dtype=np.float32) for c in cols], axis=-1)
    return feats / FEATURE_SCALES
