"""The SFF policy's nominal longitudinal command: route speed tracking and traffic lights.

No car following here: other vehicles reach the SFF policy only through the safety potential.
`route_path` lays the lanes ahead out along the ego's route (lane-change steps cut the path: the
lanes beyond are what the ego drives only after it changed lanes); `nominal_accel` tracks the
route's target speed (lane speed limit, slower before curved connectors) and stops at a stop line
on red, and on yellow where a comfortable stop is possible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sffaudit.log import LightState, RoadMap

_RED, _YELLOW = int(LightState.RED), int(LightState.YELLOW)


@dataclass(frozen=True)
class NominalParams:
    """speed_gain_per_s [1/s]: speed-tracking gain; curve_brake_frac: share of the comfort brake
    used to slow before a slower lane ahead; stop_brake_frac: share of the comfort brake at which
    a stop for a light starts (the stop then runs at constant deceleration); stop_gap_m [m]: front
    bumper to stop line when stopped; lookahead_m [m]: how far lanes are laid out ahead."""

    speed_gain_per_s: float = 0.8
    curve_brake_frac: float = 0.6
    stop_brake_frac: float = 0.6
    stop_gap_m: float = 1.0
    lookahead_m: float = 80.0


@dataclass(frozen=True)
class RoutePath:
    """Lanes ahead of the ego. lanes (P,) int; start_m (P,) arc distance from the ego's centre
    to each lane's start [m] (negative for its own lane); lane_change_to: the neighbour lane the
    route wants next from the current lane (-1 none)."""

    lanes: np.ndarray
    start_m: np.ndarray
    lane_change_to: int


def route_path(road_map: RoadMap, toward: np.ndarray, route: np.ndarray, lane: int, s_m: float,
               dest_lane: int, lookahead_m: float, max_lanes: int = 8) -> RoutePath:
    """Lanes from `lane` (ego at arc length s_m [m]) along `route` (R,) while its steps are
    successors, then along `toward[dest_lane, .]` (the simulator's cheapest successor), until
    `lookahead_m` [m] ahead or `max_lanes` lanes."""
    lanes, starts = [int(lane)], [-float(s_m)]
    lc = -1
    k = 0
    length = road_map.lane_length_m
    follow_route = route.size > 1 and int(route[0]) == lane
    cur = int(lane)
    while len(lanes) < max_lanes and starts[-1] + length[cur] < lookahead_m:
        nxt = -1
        if follow_route and k + 1 < route.size:
            cand = int(route[k + 1])
            if cand in road_map.successors(cur):
                nxt = cand
                k += 1
            else:
                if len(lanes) == 1 and cand in (int(road_map.left[cur]), int(road_map.right[cur])):
                    lc = cand
                follow_route = False
        if nxt < 0:
            nxt = int(toward[dest_lane, cur]) if dest_lane >= 0 else -1
            if nxt < 0 or nxt not in road_map.successors(cur):
                succ = road_map.successors(cur)
                if succ.size == 0:
                    break
                nxt = int(succ[0])
        starts.append(starts[-1] + float(length[cur]))
        lanes.append(nxt)
        cur = nxt
    return RoutePath(np.asarray(lanes, dtype=np.int64), np.asarray(starts), lc)


@dataclass(frozen=True)
class Nominal:
    """accel_mps2 [m/s^2]; v_target_mps [m/s]; stop_dist_m [m] front to the stop point of a
    light whose stop decides the command (inf none); light: LightState of it (-1 none);
    stop_lane: approach lane of the next stop line on the path (-1 none); held: the command
    stops at a junction hold (`hold_m`); hold_reason: why, for the rationale."""

    accel_mps2: float
    v_target_mps: float
    stop_dist_m: float
    light: int
    stop_lane: int
    held: bool = False
    hold_reason: str = ""


def nominal_accel(road_map: RoadMap, path: RoutePath, stop_s_by_lane: np.ndarray,
                  stop_signal_by_lane: np.ndarray, light_state: np.ndarray, *, v_mps: float,
                  length_m: float, max_accel_mps2: float, comfort_brake_mps2: float,
                  max_brake_mps2: float, go_on_yellow: bool, params: NominalParams,
                  hold_m: float = math.inf) -> Nominal:
    """Nominal acceleration [m/s^2] from the route's target speed and the next stop line.

    go_on_yellow: the ego decided earlier on this approach that it cannot stop comfortably for
    yellow (and then also runs through the following red: it is committed). hold_m [m]: front
    bumper to a point the ego must not pass yet (a junction entry whose exit is blocked: don't
    block the box); obeyed like a red light where a stop before it is still possible."""
    lanes, starts = path.lanes, path.start_m
    vlim = road_map.speed_limit_mps
    v_target = float(vlim[lanes[0]])
    front = 0.5 * length_m
    b_curve = params.curve_brake_frac * comfort_brake_mps2
    for lane, start in zip(lanes[1:], starts[1:], strict=True):
        dist = max(float(start) - front, 0.0)
        v_target = min(v_target, math.sqrt(float(vlim[lane]) ** 2 + 2.0 * b_curve * dist))
    a = params.speed_gain_per_s * (v_target - v_mps)
    a = min(max(a, -comfort_brake_mps2), max_accel_mps2)
    stop_dist, light, stop_lane, held = math.inf, -1, -1, False
    for lane, start in zip(lanes, starts, strict=True):
        s_stop = float(stop_s_by_lane[lane])
        if s_stop < 0.0:
            continue
        d_line = float(start) + s_stop - front
        if lane == lanes[0] and d_line < -0.5:
            continue  # front already past this line
        stop_lane = int(lane)
        st = int(light_state[stop_signal_by_lane[lane]])
        must_stop = False
        if st == _YELLOW and not go_on_yellow:
            must_stop = True
        elif st == _RED and not go_on_yellow:
            # a red light is obeyed unless the line cannot be reached stopped at max brake
            must_stop = v_mps * v_mps <= 2.0 * max_brake_mps2 * max(d_line, 0.0) + 1.0
        if must_stop:
            a_stop = _stop_accel(d_line - params.stop_gap_m, v_mps, comfort_brake_mps2,
                                 max_brake_mps2, params.stop_brake_frac)
            if a_stop < a:
                a, stop_dist, light = a_stop, d_line - params.stop_gap_m, st
        break
    if math.isfinite(hold_m) and v_mps * v_mps <= 2.0 * max_brake_mps2 * max(hold_m, 0.0) + 1.0:
        a_hold = _stop_accel(hold_m - params.stop_gap_m, v_mps, comfort_brake_mps2,
                             max_brake_mps2, params.stop_brake_frac)
        if a_hold < a:
            a, stop_dist, light, held = a_hold, hold_m - params.stop_gap_m, -1, True
    return Nominal(float(a), v_target, stop_dist, light, stop_lane, held)


def _stop_accel(d_m: float, v_mps: float, comfort_mps2: float, max_mps2: float, frac: float
                ) -> float:
    """Acceleration that stops at distance d_m [m]: free until the constant deceleration
    v^2 / 2d reaches frac * comfort, then that deceleration (hold braked at the line)."""
    if d_m <= 0.3:
        return -max(comfort_mps2, min(max_mps2, v_mps * v_mps / (2.0 * max(d_m + 1.0, 0.1))))
    need = v_mps * v_mps / (2.0 * d_m)
    if need >= frac * comfort_mps2:
        return -min(need, max_mps2)
    return math.inf


def can_stop_comfortably(v_mps: float, d_m: float, comfort_brake_mps2: float) -> bool:
    """Whether a stop within d_m [m] needs at most the comfort deceleration."""
    return v_mps * v_mps <= 2.0 * comfort_brake_mps2 * max(d_m, 0.0) + 0.5
