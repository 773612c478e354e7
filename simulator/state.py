"""Sim-only per-actor arrays: what a driver sees and what it remembers.

`Actors` holds what every actor exposes (pose, motion, size, vehicle limits, lane localisation,
next connector, flags), `DriverMemory` what a driver remembers (destination, lane change in
progress, decisions taken per light approach). Both are named tuples of (N,) arrays, one row
per actor, so a kernel takes each as one named argument. `DriverState` keeps the memory in
three blocks (one copy snapshots it); `Scene` bundles actors, lane geometry and light states
for the Python entry `drivers.drive`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from simulator.lanes import LaneGeometry

# Reason codes a driver returns for each row (index into REASON_TEXT).
REASON_CRUISE, REASON_FOLLOW, REASON_RED, REASON_YELLOW, REASON_YIELD = 0, 1, 2, 3, 4
REASON_LANE_END, REASON_CURVE, REASON_COLLIDED = 5, 6, 7
REASON_TEXT = ("cruise", "follow", "red", "yellow", "yield", "lane end", "curve", "collided")


class Actors(NamedTuple):
    """Every actor's state, rows = actors, each (N,).

    x, y [m] box centre, yaw [rad], speed [m/s], accel [m/s^2] realised last step, steer [rad]
    front-wheel angle; length, width, wheelbase [m]; max_accel, comfort_brake, max_brake
    [m/s^2] (brakes positive), max_steer [rad], speed_factor [-] (share of the speed limit it
    drives) float64; lane (int32), s [m] arc length on it, d [m] lateral offset (left
    positive); next_conn (int32) the junction connector the actor takes next (-1 if inside a
    junction or unknown); prev_lane (int32) the lane before its current one (-1 unknown);
    flags (uint32 ActorFlag bits).
    """

    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    steer: np.ndarray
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


class DriverMemory(NamedTuple):
    """A driver's memory, rows = actors (N,), the views of `DriverState` a kernel updates.

    dest_lane (int32) / dest_s [m]: destination; lc_target (int32, -1 none) lane being changed
    to, lc_t [s] time into the change, lc_d0 [m] lateral offset from the target lane at its
    start; light_lane (int32) approach lane of the last light decision, ignore_light /
    committed (bool) that decision (run the light / go on yellow); ignore_vehicles (bool) this
    lane change is blind.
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


@dataclass(frozen=True, eq=False)
class Scene:
    """Everything a driver may look at: the lane geometry, the actors, and light_state (G,)
    int8 LightState per signal group."""

    geometry: LaneGeometry
    actors: Actors
    light_state: np.ndarray


class DriverState:
    """A driver's memory, rows = actors (N,); the driver kernels update it in place.

    Stored as three blocks (one copy snapshots it): `f` (3, N) float64 rows dest_s [m], lc_t
    [s], lc_d0 [m]; `i` (3, N) int32 rows dest_lane, lc_target, light_lane; `b` (3, N) bool
    rows ignore_light, committed, ignore_vehicles. The named attributes are views of these rows
    (meanings in `DriverMemory`); `memory` bundles them for the kernels.
    """

    __slots__ = (
        "f",
        "i",
        "b",
        "dest_s",
        "lc_t",
        "lc_d0",
        "dest_lane",
        "lc_target",
        "light_lane",
        "ignore_light",
        "committed",
        "ignore_vehicles",
        "memory",
    )

    def __init__(self, f: np.ndarray, i: np.ndarray, b: np.ndarray) -> None:
        if f.shape[0] != 3 or i.shape != f.shape or b.shape != f.shape:
            raise ValueError("DriverState blocks must be (3, N) each")
        self.f = np.ascontiguousarray(f, dtype=np.float64)
        self.i = np.ascontiguousarray(i, dtype=np.int32)
        self.b = np.ascontiguousarray(b, dtype=np.bool_)
        self.dest_s, self.lc_t, self.lc_d0 = self.f
        self.dest_lane, self.lc_target, self.light_lane = self.i
        self.ignore_light, self.committed, self.ignore_vehicles = self.b
        self.memory = DriverMemory(
            self.dest_lane,
            self.dest_s,
            self.lc_target,
            self.lc_t,
            self.lc_d0,
            self.light_lane,
            self.ignore_light,
            self.committed,
            self.ignore_vehicles,
        )

    def __getstate__(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.f, self.i, self.b  # copy / pickle: the blocks; the views are rebuilt

    def __setstate__(self, state: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
        self.__init__(*state)

    @classmethod
    def empty(cls, n: int) -> DriverState:
        """Memory of n drivers: destination lane 0, no lane change, no light decision."""
        i = np.full((3, n), -1, np.int32)
        i[0] = 0
        return cls(np.zeros((3, n)), i, np.zeros((3, n), bool))

    def reset_rows(self, rows: np.ndarray) -> None:
        """Forget lane change and light decisions of `rows` (after a respawn)."""
        self.lc_target[rows] = -1
        self.lc_t[rows] = 0.0
        self.lc_d0[rows] = 0.0
        self.light_lane[rows] = -1
        self.ignore_light[rows] = False
        self.committed[rows] = False
        self.ignore_vehicles[rows] = False
