"""Sim-only per-actor arrays: the scene a driver sees and the driver's own memory.

`Scene` holds what every actor exposes (pose, size, lane localisation, next connector, vehicle
limits) plus the lane geometry and the light states; `DriverState` what a driver remembers
(destination, lane change in progress, decisions taken per light approach). Both are struct of
arrays, one row per actor, shapes (N,).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simulator.town import LaneGeometry

# Reason codes a driver returns for each row.
REASON_CRUISE, REASON_FOLLOW, REASON_RED, REASON_YELLOW, REASON_YIELD = 0, 1, 2, 3, 4
REASON_LANE_END, REASON_CURVE, REASON_COLLIDED = 5, 6, 7
REASON_TEXT = ("cruise", "follow", "red", "yellow", "yield", "lane end", "curve", "collided")


@dataclass(frozen=True, eq=False)
class Scene:
    """Everything a driver may look at, rows = actors (N,).

    x, y [m] box centre, yaw [rad], speed [m/s], length, width, wheelbase [m]; max_accel,
    comfort_brake, max_brake [m/s^2] (brakes positive), max_steer [rad], speed_factor [-];
    lane (int32), s [m] arc length on it, d [m] lateral offset (left positive); next_conn (int32)
    the junction connector the actor takes next (-1 if inside a junction or unknown); prev_lane
    (int32) the lane it drove before its current one (-1 unknown); flags
    (uint32 ActorFlag bits); light_state (G,) int8 LightState per signal group.
    """

    geometry: LaneGeometry
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    speed: np.ndarray
    length: np.ndarray
    width: np.ndarray
    wheelbase: np.ndarray
    max_accel: np.ndarray
    comfort_brake: np.ndarray
    max_brake: np.ndarray
    max_steer: np.ndarray
    speed_factor: np.ndarray
    lane: np.ndarray
    s: np.ndarray
    d: np.ndarray
    next_conn: np.ndarray
    prev_lane: np.ndarray
    flags: np.ndarray
    light_state: np.ndarray


@dataclass(eq=False)
class DriverState:
    """A driver's memory, rows = actors (N,); the driver kernel updates it in place.

    dest_lane (int32) / dest_s [m]: destination; lc_target (int32, -1 none) lane being changed
    to, lc_t [s] time into the change, lc_d0 [m] lateral offset from the target lane at its start;
    light_lane (int32) approach lane of the last light decision, ignore_light / committed (bool)
    that decision (run it / go on yellow); ignore_vehicles (bool) this lane change is blind.
    """

    dest_lane: np.ndarray
    dest_s: np.ndarray
    lc_target: np.ndarray
    lc_t: np.ndarray
    lc_d0: np.ndarray
    light_lane: np.ndarray
    ignore_light: np.ndarray
    committed: np.ndarray
    ignore_vehicles: np.ndarray

    @classmethod
    def empty(cls, n: int) -> DriverState:
        return cls(
            dest_lane=np.zeros(n, np.int32),
            dest_s=np.zeros(n),
            lc_target=np.full(n, -1, np.int32),
            lc_t=np.zeros(n),
            lc_d0=np.zeros(n),
            light_lane=np.full(n, -1, np.int32),
            ignore_light=np.zeros(n, bool),
            committed=np.zeros(n, bool),
            ignore_vehicles=np.zeros(n, bool),
        )

    def reset_rows(self, rows: np.ndarray) -> None:
        """Forget lane change and light decisions of `rows` (after a respawn)."""
        self.lc_target[rows] = -1
        self.lc_t[rows] = 0.0
        self.lc_d0[rows] = 0.0
        self.light_lane[rows] = -1
        self.ignore_light[rows] = False
        self.committed[rows] = False
        self.ignore_vehicles[rows] = False
