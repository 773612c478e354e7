"""The observation an ego policy sees each step: part of the data contract, so the simulator
(which builds it) and the policies (which read it) share it without importing each other."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from sffaudit.log.roadmap import RoadMap
from sffaudit.log.types import ActorStates, TrafficLights, VehicleSpec


@dataclass(frozen=True, eq=False)
class Observation:
    """One step's view for the ego policy.

    step, t_s [s], dt_s [s]; states: all N actors incl. the ego (row `ego_index`, id 0);
    lights: signal-group states; road_map: the town; route_lanes (R,) int32: the ego's planned
    lane sequence from its current lane to the destination (a left/right neighbour step is a
    lane change); destination: (lane, s_m); vehicle_specs: {str(kind): VehicleSpec dict} (the
    JSON form of the run metadata; `spec(kind)` is the typed view).
    Lane localisation of every actor, (N,) each: lane_s_m arc length on `states.lane` [m],
    lane_offset_m lateral offset from its centre line (left positive) [m], next_connector the
    junction connector the actor takes next (-1 inside a junction / unknown), previous_lane the
    lane it drove before its current one (-1 unknown).
    """

    step: int
    t_s: float
    dt_s: float
    states: ActorStates
    ego_index: int
    lights: TrafficLights
    road_map: RoadMap
    route_lanes: np.ndarray
    destination: tuple[int, float]
    vehicle_specs: Mapping[str, Mapping[str, Any]]
    lane_s_m: np.ndarray
    lane_offset_m: np.ndarray
    next_connector: np.ndarray
    previous_lane: np.ndarray

    def spec(self, kind: int) -> VehicleSpec | None:
        """The `VehicleSpec` of vehicle kind `kind` (an `ActorKind` or its value), or None."""
        d = self.vehicle_specs.get(str(int(kind)))
        return None if d is None else VehicleSpec.from_dict(d)
