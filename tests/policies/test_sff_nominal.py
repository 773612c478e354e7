"""Rule "nominal" of the SFF policy: the route path, the target speed and the traffic lights."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_sff import EGO, _drive, _place

from sffaudit.log import ActorFlag, LightState
from sffaudit.policies.sff import SffPolicy
from sffaudit.policies.sff.nominal import (
    RoutePath,
    YellowMemory,
    nominal_accel,
    route_path,
    yellow_update,
)
from sffaudit.policies.sff.tables import Actors, Ego, RoadTables
from sffaudit.policies.sff.tuning import SffTuning
from sffaudit.sff import SffConfig
from simulator.config import ScenarioConfig
from simulator.lanes import LaneGeometry
from simulator.world import World

PARAMS = SffTuning().rule_params(SffConfig(), 1.0, 0.5)
EGO_CAR = Ego(0, 3.0, 3.5, 8.0)  # max accel, comfort brake, max brake [m/s^2]


@pytest.fixture(scope="module")
def town():
    w = World(ScenarioConfig(n_npcs=1, aggression="no"))
    w.reset(0)
    return w.road_map, RoadTables.build(w.road_map, LaneGeometry.of(w.road_map))


def _actors(v_mps: float, length_m: float = 4.5) -> Actors:
    one, zero = np.ones(1), np.zeros(1)
    lane, conn, flags = np.zeros(1, np.int32), -np.ones(1, np.int64), np.zeros(1, np.uint32)
    return Actors(v_mps * one, zero, zero, length_m * one, lane, zero, conn, flags)


def _with_stop_line(road: RoadTables, lane: int, s_m: float) -> RoadTables:
    """`road` with one stop line only: at s_m [m] on `lane`, signal 0."""
    stop_s, signal = np.full_like(road.stop_s, -1.0), np.zeros_like(road.stop_signal)
    stop_s[lane], signal[lane] = s_m, 0
    return road._replace(stop_s=stop_s, stop_signal=signal)


def test_route_path_follows_the_route_then_the_way_to_the_destination(town):
    rm, road = town
    lane = int(np.flatnonzero((rm.junction < 0) & (rm.lane_length_m > 70))[0])
    nxt = rm.successors(lane)
    route = np.array([lane, int(nxt[-1])])
    path = route_path(road, route, lane, 5.0, -1, 200.0, 8)
    assert path.lanes[:2].tolist() == route.tolist() and path.lane_change_to == -1
    assert path.start_m[0] == -5.0 and path.start_m[1] == rm.lane_length_m[lane] - 5.0
    for a, b in zip(path.lanes[:-1], path.lanes[1:], strict=True):
        assert b in rm.successors(int(a))  # a connected chain
    assert path.start_m[-1] < 200.0 or path.lanes.size == 8
    nb = int(rm.left[lane]) if rm.left[lane] >= 0 else int(rm.right[lane])
    if nb >= 0:  # a first step to a neighbour lane is the lane change the route wants
        assert route_path(road, np.array([lane, nb]), lane, 5.0, -1, 80.0, 8).lane_change_to == nb


def test_stops_at_a_red_light_before_the_line(town):
    rm, road = town
    lane = int(np.flatnonzero((rm.junction < 0) & (rm.lane_length_m > 70))[0])
    line_s = 60.0
    road = _with_stop_line(road, lane, line_s)
    red, green = np.array([int(LightState.RED)], np.int8), np.array([0], np.int8)
    green[0] = int(LightState.GREEN)
    s, v, dt = 5.0, 11.0, 0.05
    for _ in range(400):  # integrate the nominal command alone
        path = RoutePath(np.array([lane]), np.array([-s]), -1)
        nom = nominal_accel(path, road, red, _actors(v), EGO_CAR, False, PARAMS, math.inf)
        v = max(v + nom.accel_mps2 * dt, 0.0)
        s += v * dt
    front = s + 2.25
    assert v == 0.0 and line_s - PARAMS.stop_gap_m - 0.5 <= front <= line_s
    assert nom.light == int(LightState.RED) and nom.stop_lane == lane
    path = RoutePath(np.array([lane]), np.array([-5.0]), -1)
    go = nominal_accel(path, road, green, _actors(11.0), EGO_CAR, False, PARAMS, math.inf)
    want = min(max(0.8 * (road.vlim[lane] - 11.0), -3.5), 3.0)
    assert go.light == -1 and go.accel_mps2 == pytest.approx(want)  # on green: its speed
    # a red light it cannot stop for any more (v^2 > 2 * max brake * distance) is passed
    late = RoutePath(np.array([lane]), np.array([-(line_s - 2.25 - 3.0)]), -1)
    run = nominal_accel(late, road, red, _actors(11.0), EGO_CAR, False, PARAMS, math.inf)
    assert run.light == -1


def test_yellow_is_run_only_when_a_comfortable_stop_is_impossible(town):
    rm, road = town
    lane = int(np.flatnonzero((rm.junction < 0) & (rm.lane_length_m > 70))[0])
    road = _with_stop_line(road, lane, 60.0)
    yellow = np.array([int(LightState.YELLOW)], np.int8)

    def decide(d_line_m: float, v_mps: float) -> bool:
        path = RoutePath(np.array([lane]), np.array([-(60.0 - 2.25 - d_line_m)]), -1)
        fresh = YellowMemory(-1, False)
        mem = yellow_update(path, road, yellow, fresh, _actors(v_mps), EGO_CAR, PARAMS)
        assert mem.lane == lane
        return mem.go

    assert not decide(40.0, 11.0)  # 121 <= 2 * 3.5 * 39 + 0.5: stop
    assert decide(8.0, 11.0)  # too close: go, and keep going on this approach
    committed = YellowMemory(lane, True)
    path = RoutePath(np.array([lane]), np.array([-10.0]), -1)
    assert yellow_update(path, road, yellow, committed, _actors(0.0), EGO_CAR, PARAMS).go


def test_slows_before_a_slower_lane_ahead(town):
    rm, road = town
    lane = int(np.flatnonzero((rm.junction < 0) & (rm.lane_length_m > 70))[0])
    vlim = road.vlim.copy()
    vlim[:] = 14.0
    slow = int(rm.successors(lane)[0])
    vlim[slow] = 6.0
    road = road._replace(vlim=vlim, vlim_sq=vlim**2, stop_s=np.full_like(road.stop_s, -1.0))
    none = np.zeros(1, np.int8)
    for d_m, want in ((200.0, 14.0), (30.0, math.sqrt(36.0 + 2 * 0.6 * 3.5 * (30.0 - 2.25)))):
        path = RoutePath(np.array([lane, slow]), np.array([-5.0, d_m]), -1)
        nom = nominal_accel(path, road, none, _actors(10.0), EGO_CAR, False, PARAMS, math.inf)
        assert nom.v_target_mps == pytest.approx(want)


def test_a_hold_stops_before_the_point_when_still_possible(town):
    rm, road = town
    lane = int(np.flatnonzero((rm.junction < 0) & (rm.lane_length_m > 70))[0])
    path = RoutePath(np.array([lane]), np.array([0.0]), -1)
    road = road._replace(stop_s=np.full_like(road.stop_s, -1.0))  # no light on the way
    none = np.zeros(1, np.int8)
    free = nominal_accel(path, road, none, _actors(10.0), EGO_CAR, False, PARAMS, math.inf)
    held = nominal_accel(path, road, none, _actors(10.0), EGO_CAR, False, PARAMS, 15.0)
    assert not free.held and held.held and held.stop_dist_m == 14.0
    assert np.isclose(held.accel_mps2, -100.0 / (2.0 * 14.0))  # v^2 / 2(d - stop gap)
    late = nominal_accel(path, road, none, _actors(10.0), EGO_CAR, False, PARAMS, 2.0)
    assert not late.held  # too late to stop before it: no hold


def test_the_policy_stops_for_a_red_light_in_the_world():
    """The ego approaching a red light at 11 m/s stops with its front before the line."""
    w = World(ScenarioConfig(n_npcs=1, aggression="no"))
    w.reset(0)
    rm = w.road_map
    red = int(LightState.RED)
    for t in np.arange(0.0, 200.0, 0.5):
        now, later = w._timing.states(t), w._timing.states(t + 12.0)
        ok = [i for i, sig in enumerate(rm.stop_signal) if now[sig] == red and later[sig] == red]
        ok = [i for i in ok if rm.stop_s[i] > 50.0]
        if ok:
            break
    lane, stop_s = int(rm.stop_lane[ok[0]]), float(rm.stop_s[ok[0]])
    w._step = int(round(t / w.config.dt_s))
    w._light_state[:] = w._timing.states(t)
    w.driver.dest_lane[EGO] = int(rm.successors(lane)[0])
    w.driver.dest_s[EGO] = 40.0
    _place(w, EGO, lane, stop_s - 45.0, 11.0)
    far = int(np.flatnonzero((rm.junction < 0) & (np.arange(rm.n_lanes) != lane))[-1])
    _place(w, 1, far, 5.0, 0.0)
    w.flags[1] = np.uint32(ActorFlag.COLLIDED)  # parked out of the way
    obs = w._observe()
    half = 0.5 * float(w.length[EGO])
    fronts = []

    def log(k, o):
        if int(o.states.lane[EGO]) == lane:
            fronts.append(float(o.lane_s_m[EGO]) + half)
        return o

    obs, decisions, hit = _drive(w, SffPolicy(), obs, 200, log)
    assert hit is None and obs.states.speed[EGO] < 0.05
    assert stop_s - 3.0 < max(fronts) <= stop_s
    assert any(d.rationale.startswith("stopping for red") for d in decisions)


def test_the_kernels_codes_are_the_logs():
    """numba freezes module constants: the kernels' light and flag codes must be the enums'."""
    from sffaudit.policies.sff import tables

    assert (int(LightState.RED), int(LightState.YELLOW)) == (tables.RED, tables.YELLOW)
    flags = (tables.FLAG_COLLIDED, tables.FLAG_LANE_CHANGING)
    assert flags == (int(ActorFlag.COLLIDED), int(ActorFlag.LANE_CHANGING))
