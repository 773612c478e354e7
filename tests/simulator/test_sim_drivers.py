"""What the NPC driver does, physically, in scripted scenes of the real town."""

import numpy as np
from sim_helpers import (
    always_red,
    fixed_lights,
    left_turn_against_straight,
    park_far,
    place,
    predecessor,
    quiet_world,
    scene_of,
    straight_road_lane,
    straight_route,
)

from sffaudit.log import ActorFlag, EventKind, LightState
from simulator.config import AggressionLevel
from simulator.drivers import drive, drive_params
from simulator.state import REASON_CRUISE, REASON_LANE_END, REASON_YELLOW, REASON_YIELD


def _run(w, steps, ego_accel=0.0):
    events = []
    for _ in range(steps):
        r = w.step(ego_accel, 0.0)
        events += r.events
        assert not any(e.kind == EventKind.COLLISION for e in r.events)
    return events


def _front_to_line(w, row, lane):
    return w.geometry.stop_s[lane] - (w.s[row] + 0.5 * w.length[row])


def _drive_now(w, rows, u=None):
    """One call of the driver on the world's scene (no step)."""
    params = drive_params(w.config.driver, w.config.aggression, w.config.dt_s)
    u = np.ones((w._n, 4)) if u is None else u
    return drive(scene_of(w), np.asarray(rows), w.driver, params, u)


def test_idm_follower_stops_at_wanted_gap():
    w = quiet_world(1)
    w.reset(0)
    lane = straight_road_lane(w)
    place(w, 0, lane, 70.0)  # the ego: stopped leader, it brakes
    place(w, 1, lane, 5.0, speed_mps=9.0, dest_s=w.geometry.length[lane] - 1.0)
    _run(w, 900, ego_accel=-5.0)
    gap = (w.s[0] - w.s[1]) - 0.5 * (w.length[0] + w.length[1])
    assert w.speed[1] < 0.05
    assert abs(gap - w.config.driver.idm_gap_m) < 0.5, gap


def test_stops_at_red_before_stop_line():
    w = quiet_world(1)
    w.reset(0)
    lane = straight_road_lane(w)
    park_far(w, [0])
    nxt = int(w.road_map.successors(lane)[0])
    place(w, 1, lane, 10.0, speed_mps=10.0, dest_lane=int(w.road_map.successors(nxt)[0]))
    always_red(w)
    events = _run(w, 600)
    assert w.lane[1] == lane
    assert 0.0 <= _front_to_line(w, 1, lane) < 2.0
    assert w.speed[1] < 0.05
    assert not any(e.kind == EventKind.RED_LIGHT for e in events)


def test_goes_at_green_through_the_junction():
    w = quiet_world(1)
    w.reset(0)
    before, conn, after = straight_route(w)
    park_far(w, [0])
    place(w, 1, before, 10.0, speed_mps=10.0, dest_lane=after)
    fixed_lights(w, LightState.GREEN)
    speeds = []
    for _ in range(200):
        w.step(0.0, 0.0)
        speeds.append(w.speed[1])
    assert w.lane[1] == after  # crossed without stopping
    assert min(speeds) > 9.0


def test_yellow_stops_when_it_can_and_goes_when_it_cannot():
    w = quiet_world(2)
    w.reset(0)
    lane = straight_road_lane(w)
    nxt = int(w.road_map.successors(lane)[0])
    line = w.geometry.stop_s[lane]
    park_far(w, [0, 2])
    fixed_lights(w, LightState.YELLOW)
    # 40 m before the line at 10 m/s: a comfortable stop is possible, it stops
    place(w, 1, lane, line - 40.0, speed_mps=10.0, dest_lane=nxt)
    out = _drive_now(w, [1])
    assert out.reason[0] == REASON_YELLOW and out.accel[0] < 0.0
    _run(w, 500)
    assert w.lane[1] == lane and w.speed[1] < 0.05
    assert 0.0 <= _front_to_line(w, 1, lane) < 2.0
    # 6 m before the line at 11 m/s: v^2 > 2 b d, it commits and goes on
    place(w, 1, lane, line - 6.0 - 0.5 * w.length[1], speed_mps=11.0, dest_lane=nxt)
    out = _drive_now(w, [1])
    assert w.driver.committed[1] and out.reason[0] != REASON_YELLOW
    _run(w, 60)
    assert w.lane[1] == nxt


def test_keeps_its_lanes_speed_limit_times_its_speed_factor():
    w = quiet_world(1)
    w.reset(0)
    before, _, after = straight_route(w)
    park_far(w, [0])
    place(w, 1, before, 5.0, dest_lane=after)
    w.speed_factor[1] = 0.8
    fixed_lights(w, LightState.GREEN)
    v0 = 0.8 * w.geometry.speed_limit[before]
    speeds = []
    for _ in range(400):
        w.step(0.0, 0.0)
        speeds.append(w.speed[1])
    assert max(speeds) <= v0 + 1e-9
    assert speeds[-1] > 0.97 * v0
    w.speed[1] = v0 + 2.0  # faster than it wants: it slows down
    assert _drive_now(w, [1]).accel[0] < 0.0


def test_yields_at_a_junction_to_a_conflicting_car_with_the_way():
    w = quiet_world(2)
    w.reset(0)
    left, straight = left_turn_against_straight(w)
    rm = w.road_map
    a_lane, b_lane = predecessor(w, left), predecessor(w, straight)
    park_far(w, [0])
    fixed_lights(w, LightState.GREEN)
    line = w.geometry.stop_s
    a_dest, b_dest = int(rm.successors(left)[0]), int(rm.successors(straight)[0])
    place(w, 1, a_lane, line[a_lane] - 4.0, speed_mps=3.0, dest_lane=a_dest)
    # oncoming straight car arriving in about 3 s < junction_gap_s: it has the way
    place(w, 2, b_lane, line[b_lane] - 15.0, speed_mps=9.0, dest_lane=b_dest)
    out = _drive_now(w, [1])
    assert out.reason[0] == REASON_YIELD and out.binding_row[0] == 2
    # the same car 80 m away (beyond the gap acceptance time): no yielding
    place(w, 2, b_lane, 5.0, speed_mps=5.0, dest_lane=b_dest)
    place(w, 1, a_lane, line[a_lane] - 4.0, speed_mps=3.0, dest_lane=a_dest)
    assert _drive_now(w, [1]).reason[0] != REASON_YIELD
    # yielding in the run: the turning car enters only after the straight one passed
    place(w, 2, b_lane, line[b_lane] - 15.0, speed_mps=9.0, dest_lane=b_dest)
    place(w, 1, a_lane, line[a_lane] - 4.0, speed_mps=3.0, dest_lane=a_dest)
    entered = {}
    for k in range(300):
        w.step(0.0, 0.0)
        for row in (1, 2):
            if w.geometry.junction[w.lane[row]] >= 0:
                entered.setdefault(row, k)
    assert entered[2] < entered[1]


def _lane_with_left_neighbour(w):
    g = w.geometry
    for ln in np.flatnonzero((g.junction < 0) & (g.left >= 0)):
        if g.next_hop[ln, g.left[ln]] == g.left[ln] and g.length[ln] >= 80.0:
            return int(ln), int(g.left[ln])
    raise AssertionError("no lane with a left neighbour")


def test_lane_change_only_when_the_target_gap_is_free():
    w = quiet_world(2)
    w.reset(0)
    lane, target = _lane_with_left_neighbour(w)
    park_far(w, [0, 2])
    place(w, 1, lane, 30.0, speed_mps=8.0, dest_lane=target, dest_s=70.0)
    # a car right beside it on the target lane: no change, it waits before the lane end
    place(w, 2, target, 30.0, speed_mps=8.0, dest_lane=target)
    out = _drive_now(w, [1])
    assert w.driver.lc_target[1] == -1 and not w.flags[1] & ActorFlag.LANE_CHANGING
    assert out.reason[0] in (REASON_LANE_END, REASON_CRUISE)
    # the same car 40 m ahead: the gap is free, the change starts
    place(w, 2, target, 70.0, speed_mps=8.0, dest_lane=target)
    _drive_now(w, [1])
    assert w.driver.lc_target[1] == target and w.flags[1] & ActorFlag.LANE_CHANGING
    _run(w, 80)
    assert w.lane[1] == target and abs(w.d[1]) < 0.3


def test_blind_lane_change_ignores_the_occupied_gap():
    w = quiet_world(2)
    w.reset(0)
    lane, target = _lane_with_left_neighbour(w)
    park_far(w, [0])
    place(w, 1, lane, 30.0, speed_mps=8.0, dest_lane=target, dest_s=70.0)
    place(w, 2, target, 30.0, speed_mps=8.0, dest_lane=target)
    u = np.ones((w._n, 4))
    u[1, 3] = 0.0  # the blind-change draw says "ignore"
    params = drive_params(w.config.driver, AggressionLevel.named("high"), 0.05)
    drive(scene_of(w), np.array([1]), w.driver, params, u)
    assert w.driver.lc_target[1] == target and w.driver.ignore_vehicles[1]
    assert w.flags[1] & ActorFlag.IGNORING_VEHICLES


def test_collided_npc_brakes_hard():
    w = quiet_world(1)
    w.reset(0)
    w.flags[1] |= np.uint32(ActorFlag.COLLIDED)
    w.speed[1] = 5.0
    out = _drive_now(w, [1])
    assert out.accel[0] == -w.max_brake[1] and out.steer[0] == 0.0
