"""Named structures and constants of the NPC driver kernels.

`DriveParams` carries every parameter by name (built from `DriverParams`, the aggression level
and the step). `Binding` is the most constraining obstacle found so far; the hazard layers pass
it along and `tighter` keeps the larger IDM interaction term. `Control` is one row's result,
`DriveOutput` the batched one. The `U_*` names are the columns of the uniforms (N, 4) the world
draws each step for the aggression decisions.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from sffaudit.log import ActorFlag, LightState
from simulator.config import AggressionLevel, DriverParams
from simulator.kernels import helper

F_COLLIDED = int(ActorFlag.COLLIDED)
F_LANE_CHANGING = int(ActorFlag.LANE_CHANGING)
F_IGNORING_LIGHTS = int(ActorFlag.IGNORING_LIGHTS)
F_IGNORING_VEHICLES = int(ActorFlag.IGNORING_VEHICLES)
RED, YELLOW = int(LightState.RED), int(LightState.YELLOW)

# Columns of the per-step uniforms u (N, 4): one draw per decision kind.
U_LIGHT, U_RANDOM_LC, U_FORCED_LC, U_BLIND_LC = 0, 1, 2, 3

MAX_PATH = 10  # lanes ahead the planner looks at
MIN_GAP_M = 0.05  # IDM gaps are clipped here (no division by zero at contact)


class DriveParams(NamedTuple):
    """The driver parameters as the kernels take them (all float64).

    IDM: idm_headway_s [s] time headway, idm_gap_m [m] standstill gap to a vehicle,
    idm_stop_gap_m [m] to a stop point (stop line, junction entry, lane end), idm_delta [-]
    exponent; lookahead_m [m] along the route; pursuit lookahead = pursuit_gain_s * v +
    pursuit_min_m [m]; lane_change_s [s] duration of a lane change; lane_change_safe_brake_mps2
    [m/s^2] the most a change may make anyone brake; junction_gap_s [s] gap acceptance at a
    junction, junction_watch_m [m] how far before a junction it watches. Per-decision
    probabilities [-]: p_random_lane_change (per step), p_ignore_light (per light approach),
    p_ignore_vehicles (per lane change), p_forced_lane_change (per step). dt_s [s] the step.
    """

    idm_headway_s: float
    idm_gap_m: float
    idm_stop_gap_m: float
    idm_delta: float
    lookahead_m: float
    pursuit_gain_s: float
    pursuit_min_m: float
    lane_change_s: float
    p_random_lane_change: float
    lane_change_safe_brake_mps2: float
    junction_gap_s: float
    junction_watch_m: float
    p_ignore_light: float
    p_ignore_vehicles: float
    p_forced_lane_change: float
    dt_s: float


def drive_params(
    p: DriverParams, aggression: AggressionLevel, dt_s: float, random_lane_changes: bool = True
) -> DriveParams:
    """`DriveParams` of a driver model, an aggression level and a step [s]; without random
    lane changes both the random and the forced ones are off (a deterministic driver)."""
    return DriveParams(
        idm_headway_s=float(p.idm_headway_s),
        idm_gap_m=float(p.idm_gap_m),
        idm_stop_gap_m=float(p.idm_stop_gap_m),
        idm_delta=float(p.idm_delta),
        lookahead_m=float(p.lookahead_m),
        pursuit_gain_s=float(p.pursuit_gain_s),
        pursuit_min_m=float(p.pursuit_min_m),
        lane_change_s=float(p.lane_change_s),
        p_random_lane_change=float(p.p_random_lane_change) if random_lane_changes else 0.0,
        lane_change_safe_brake_mps2=float(p.lane_change_safe_brake_mps2),
        junction_gap_s=float(p.junction_gap_s),
        junction_watch_m=float(p.junction_watch_m),
        p_ignore_light=float(aggression.p_ignore_light),
        p_ignore_vehicles=float(aggression.p_ignore_vehicles),
        p_forced_lane_change=float(aggression.p_forced_lane_change) if random_lane_changes else 0.0,
        dt_s=float(dt_s),
    )


class Binding(NamedTuple):
    """The most constraining obstacle of a row so far: term [-] its IDM interaction term
    (s* / gap)^2, row the actor (-1 for a stop line, a lane end or none), dist_m [m] the bumper
    gap or front-to-stop-point distance, reason a `state.REASON_*` code."""

    term: float
    row: int
    dist_m: float
    reason: int


@helper
def tighter(b, term, row, dist_m, reason):
    """`b`, or the obstacle (term, row, dist_m, reason) if its term is larger (ties keep `b`)."""
    if term > b.term:
        return Binding(term, row, dist_m, reason)
    return b


class Control(NamedTuple):
    """One row's result: accel_mps2 [m/s^2], steer_rad [rad], reason (`state.REASON_*`),
    binding_row (-1 none, a light or a lane end), binding_dist_m [m]."""

    accel_mps2: float
    steer_rad: float
    reason: int
    binding_row: int
    binding_dist_m: float


class DriveOutput(NamedTuple):
    """Per selected row (M,): accel [m/s^2], steer [rad], reason (int8 `state.REASON_*`),
    binding_row (int64, -1 none; the actor, or -1 for a light / lane end), binding_dist_m [m]
    (bumper gap to the actor or front-to-stop-point distance)."""

    accel: np.ndarray
    steer: np.ndarray
    reason: np.ndarray
    binding_row: np.ndarray
    binding_dist_m: np.ndarray
