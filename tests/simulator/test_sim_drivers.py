import numpy as np
from sim_helpers import always_red, park_far, place, quiet_world

from sffaudit.log import EventKind


def _straight_road_lane(world, min_len=80.0):
    g = world.geometry
    road = np.flatnonzero((g.junction < 0) & (g.stop_s >= 0))
    straight = [ln for ln in road if np.ptp(world.road_map.lane_points(ln), axis=0).min() < 1e-6]
    return int(next(ln for ln in straight if g.length[ln] >= min_len))


def test_idm_follower_stops_at_wanted_gap():
    w = quiet_world(1)
    w.reset(0)
    lane = _straight_road_lane(w)
    place(w, 0, lane, 70.0)  # the ego: stopped leader, it gets zero control
    place(w, 1, lane, 5.0, speed_mps=9.0, dest_s=w.geometry.length[lane] - 1.0)
    for _ in range(900):
        r = w.step(-5.0, 0.0)
        assert not any(e.kind == EventKind.COLLISION for e in r.events)
    gap = (w.s[0] - w.s[1]) - 0.5 * (w.length[0] + w.length[1])
    assert w.speed[1] < 0.05
    assert abs(gap - w.config.driver.idm_gap_m) < 0.5, gap


def test_stops_at_red_before_stop_line():
    w = quiet_world(1)
    w.reset(0)
    lane = _straight_road_lane(w)
    park_far(w, [0])
    nxt = int(w.road_map.successors(lane)[0])
    place(w, 1, lane, 10.0, speed_mps=10.0, dest_lane=int(w.road_map.successors(nxt)[0]))
    always_red(w)
    reds = 0
    for _ in range(600):
        r = w.step(0.0, 0.0)
        reds += sum(e.kind == EventKind.RED_LIGHT for e in r.events)
    front = w.s[1] + 0.5 * w.length[1]
    assert w.lane[1] == lane
    assert front <= w.geometry.stop_s[lane]
    assert w.geometry.stop_s[lane] - front < 2.0
    assert w.speed[1] < 0.05 and reds == 0
