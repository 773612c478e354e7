"""Rule "nominal": the command the ego would give with nobody around — route speed and lights.

No car following here: other vehicles reach the SFF policy only through the safety potential.
- `route_path` lays the lanes ahead out along the ego's route (a lane-change step cuts the
  path: the lanes beyond are what the ego drives only after it changed lanes);
- `target_speed`: the lane's speed limit, lower before a slower lane ahead (a curved connector)
  so that the ego slows at `curve_brake_frac` of its comfort brake;
- `light_stop`: at the next stop line on the path, stop on red (unless the line cannot be
  reached stopped at maximum braking), and on yellow unless the ego decided on this approach
  that it cannot stop comfortably (`yellow_update`, taken once per approach);
- `nominal_accel` tracks the target speed and takes the stricter of it, the light's stop and
  a junction hold (`hold_m`, from `junction.junction_hold`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from sffaudit.policies.sff.tables import RED, YELLOW, Actors, Ego, RoadTables, RuleParams


class RoutePath(NamedTuple):
    """The lanes ahead of the ego."""

    lanes: np.ndarray  # (P,) int64: lanes ahead along the route, the ego's own first
    start_m: np.ndarray  # (P,) [m] ego centre to each lane's start (negative for its own)
    lane_change_to: int  # neighbour lane the route wants next from the current lane, -1 none


class Nominal(NamedTuple):
    """The nominal longitudinal command."""

    accel_mps2: float  # [m/s^2]
    v_target_mps: float  # [m/s] route target speed
    stop_dist_m: float  # [m] front bumper to the stop point that decides the command (inf none)
    light: int  # LightState of the light whose stop decides the command, -1 none
    stop_lane: int  # approach lane of the next stop line on the path, -1 none
    held: bool  # the command stops at a junction hold
    hold_rule: int  # which hold (`junction.HOLD_*`), 0 none


class YellowMemory(NamedTuple):
    """The yellow-light decision, kept from step to step."""

    lane: int  # stop lane of the approach the decision belongs to, -1 none
    go: bool  # cannot stop comfortably for this yellow: drive on (and through the red after it)


@njit(cache=True, inline="always")
def is_successor(road: RoadTables, lane: int, other: int) -> bool:
    """Whether lane `other` is a successor of `lane`."""
    for q in range(road.succ_start[lane], road.succ_start[lane + 1]):  # noqa: SIM110 (numba)
        if road.succ[q] == other:
            return True
    return False


@njit(cache=True, inline="always")
def on_path(path_lanes: np.ndarray, lane: int) -> bool:
    """Whether `lane` is one of `path_lanes`."""
    for q in range(path_lanes.shape[0]):  # noqa: SIM110 (numba)
        if path_lanes[q] == lane:
            return True
    return False


@njit(cache=True, inline="always")
def can_stop(v_mps: float, d_m: float, brake_mps2: float) -> bool:
    """Whether a stop from v_mps [m/s] within d_m [m] needs at most brake_mps2 [m/s^2]
    (with 0.5 m^2/s^2 of slack)."""
    return v_mps * v_mps <= 2.0 * brake_mps2 * max(d_m, 0.0) + 0.5


@njit(cache=True, error_model="numpy")
def route_path(
    road: RoadTables,
    route: np.ndarray,
    lane: int,
    s_m: float,
    dest_lane: int,
    lookahead_m: float,
    max_lanes: int,
) -> RoutePath:
    """Lanes from `lane` (the ego at arc length s_m [m]) along `route` (R,) while its steps are
    successors, then along `road.toward[dest_lane]` (the simulator's cheapest successor; the
    first successor where there is none), until lookahead_m [m] ahead or max_lanes lanes. A
    first route step to a neighbour lane is the lane change the route wants."""
    lanes = np.empty(max(max_lanes, 1), np.int64)
    starts = np.empty(max(max_lanes, 1))
    lanes[0] = lane
    starts[0] = -s_m
    n = 1
    lc = -1
    k = 0
    follow = route.shape[0] > 1 and route[0] == lane
    cur = lane
    while n < max_lanes and starts[n - 1] + road.lane_len_m[cur] < lookahead_m:
        nxt = -1
        if follow and k + 1 < route.shape[0]:
            cand = route[k + 1]
            if is_successor(road, cur, cand):
                nxt = cand
                k += 1
            else:
                if n == 1 and (cand == road.left[cur] or cand == road.right[cur]):
                    lc = cand
                follow = False
        if nxt < 0:
            nxt = road.toward[dest_lane, cur] if dest_lane >= 0 else -1
            if nxt < 0 or not is_successor(road, cur, nxt):
                if road.succ_start[cur + 1] == road.succ_start[cur]:
                    break
                nxt = road.succ[road.succ_start[cur]]
        starts[n] = starts[n - 1] + road.lane_len_m[cur]
        lanes[n] = nxt
        n += 1
        cur = nxt
    return RoutePath(lanes[:n].copy(), starts[:n].copy(), lc)


@njit(cache=True, error_model="numpy")
def stop_accel(d_m: float, v_mps: float, comfort_mps2: float, max_mps2: float, frac: float):
    """Acceleration [m/s^2] that stops within d_m [m]: inf (no need yet) until the constant
    deceleration v^2 / 2d reaches frac * comfort, then that deceleration (at most max_mps2);
    within 0.3 m of the point at least the comfort brake (holding braked at the line)."""
    if d_m <= 0.3:
        return -max(comfort_mps2, min(max_mps2, v_mps * v_mps / (2.0 * max(d_m + 1.0, 0.1))))
    need = v_mps * v_mps / (2.0 * d_m)
    if need >= frac * comfort_mps2:
        return -min(need, max_mps2)
    return math.inf


@njit(cache=True, error_model="numpy")
def target_speed(
    path: RoutePath, road: RoadTables, length_m: float, comfort_mps2: float, params: RuleParams
) -> float:
    """The route's target speed [m/s]: the ego lane's limit, capped so that every lane ahead
    is reached at its own limit braking at curve_brake_frac * comfort_mps2 from its front."""
    v_target = road.vlim[path.lanes[0]]
    front = 0.5 * length_m
    b_curve = params.curve_brake_frac * comfort_mps2
    for q in range(1, path.lanes.shape[0]):
        dist = max(path.start_m[q] - front, 0.0)
        v_target = min(v_target, math.sqrt(road.vlim_sq[path.lanes[q]] + 2.0 * b_curve * dist))
    return v_target


class LightStop(NamedTuple):
    """What the next stop line on the path asks for."""

    accel_mps2: float  # [m/s^2] the stop's acceleration, inf when no stop is needed (yet)
    stop_dist_m: float  # [m] front bumper to the stop point (inf none)
    light: int  # LightState of its light
    stop_lane: int  # approach lane of the line, -1 no line on the path


@njit(cache=True, error_model="numpy")
def light_stop(
    path: RoutePath,
    road: RoadTables,
    light_state: np.ndarray,
    v_mps: float,
    length_m: float,
    ego: Ego,
    go_on_yellow: bool,
    params: RuleParams,
) -> LightStop:
    """The stop at the first stop line ahead on the path (a line the front has passed by more
    than 0.5 m does not count): on yellow unless go_on_yellow, on red unless go_on_yellow or the
    line cannot be reached stopped at max braking; stop_gap_m before the line (`stop_accel`)."""
    front = 0.5 * length_m
    for q in range(path.lanes.shape[0]):
        ln = path.lanes[q]
        s_stop = road.stop_s[ln]
        if s_stop < 0.0:
            continue
        d_line = path.start_m[q] + s_stop - front
        if ln == path.lanes[0] and d_line < -0.5:
            continue  # front already past this line
        st = np.int64(light_state[road.stop_signal[ln]])
        must_stop = False
        if st == YELLOW and not go_on_yellow:
            must_stop = True
        elif st == RED and not go_on_yellow:
            must_stop = v_mps * v_mps <= 2.0 * ego.max_brake_mps2 * max(d_line, 0.0) + 1.0
        a_stop = math.inf
        if must_stop:
            a_stop = stop_accel(
                d_line - params.stop_gap_m,
                v_mps,
                ego.comfort_brake_mps2,
                ego.max_brake_mps2,
                params.stop_brake_frac,
            )
        return LightStop(a_stop, d_line - params.stop_gap_m, st, ln)
    return LightStop(math.inf, math.inf, -1, -1)


@njit(cache=True, error_model="numpy")
def nominal_accel(
    path: RoutePath,
    road: RoadTables,
    light_state: np.ndarray,
    actors: Actors,
    ego: Ego,
    go_on_yellow: bool,
    params: RuleParams,
    hold_m: float,
) -> Nominal:
    """The nominal command: speed_gain_per_s * (target speed - v) within [-comfort brake, max
    accel], or the light's stop when stricter, or a stop stop_gap_m before hold_m [m] (front
    bumper to a point the ego must not pass yet; inf none) when stricter still and a stop
    before it is possible at max braking. hold_rule is left 0 (`junction.held_nominal`)."""
    v_mps = actors.speed[ego.row]
    length_m = actors.length[ego.row]
    v_target = target_speed(path, road, length_m, ego.comfort_brake_mps2, params)
    a = params.speed_gain_per_s * (v_target - v_mps)
    a = min(max(a, -ego.comfort_brake_mps2), ego.max_accel_mps2)
    stop_dist, light, held = math.inf, -1, False
    stop = light_stop(path, road, light_state, v_mps, length_m, ego, go_on_yellow, params)
    if stop.accel_mps2 < a:
        a, stop_dist, light = stop.accel_mps2, stop.stop_dist_m, stop.light
    reachable = v_mps * v_mps <= 2.0 * ego.max_brake_mps2 * max(hold_m, 0.0) + 1.0
    if math.isfinite(hold_m) and reachable:
        a_hold = stop_accel(
            hold_m - params.stop_gap_m,
            v_mps,
            ego.comfort_brake_mps2,
            ego.max_brake_mps2,
            params.stop_brake_frac,
        )
        if a_hold < a:
            a, stop_dist, light, held = a_hold, hold_m - params.stop_gap_m, -1, True
    return Nominal(a, v_target, stop_dist, light, stop.stop_lane, held, 0)


@njit(cache=True, error_model="numpy")
def yellow_update(
    path: RoutePath,
    road: RoadTables,
    light_state: np.ndarray,
    memory: YellowMemory,
    actors: Actors,
    ego: Ego,
    params: RuleParams,
) -> YellowMemory:
    """The yellow-light decision after this step: taken once per approach (the first stop line
    on the path); on yellow, go when a comfortable stop stop_gap_m before the line is no longer
    possible. A new approach forgets the old decision."""
    stop_lane = -1
    for q in range(path.lanes.shape[0]):
        if road.stop_s[path.lanes[q]] >= 0:
            stop_lane = path.lanes[q]
            break
    lane, go = memory.lane, memory.go
    if stop_lane != lane:
        lane, go = stop_lane, False
    if stop_lane >= 0 and not go:
        light = np.int64(light_state[road.stop_signal[stop_lane]])
        k = 0
        while path.lanes[k] != stop_lane:
            k += 1
        d_line = path.start_m[k] + road.stop_s[stop_lane] - 0.5 * actors.length[ego.row]
        if light == YELLOW and d_line > -0.5:
            v = actors.speed[ego.row]
            go = not can_stop(v, d_line - params.stop_gap_m, ego.comfort_brake_mps2)
    return YellowMemory(lane, go)
