import numpy as np

from sffaudit.log import RoadMap
from sffaudit.log.roadmap import TURN_LEFT, TURN_RIGHT, TURN_STRAIGHT
from simulator.lanes import LaneGeometry, strongly_connected
from simulator.town import build_town, min_radius_m


def test_lane_graph_strongly_connected():
    rm = build_town()
    assert strongly_connected(rm, with_lane_changes=True)
    g = LaneGeometry.from_road_map(rm)
    assert np.all(np.isfinite(g.route_cost_m))


def test_town_layout():
    rm = build_town()
    assert rm.junction_center.shape == (9, 2)
    conn = rm.junction >= 0
    assert conn.sum() == 9 * 16  # 4 approaches x (2 straight + 1 left + 1 right)
    assert set(np.unique(rm.turn[conn])) == {TURN_STRAIGHT, TURN_LEFT, TURN_RIGHT}
    # lanes join without gaps
    for a in range(rm.n_lanes):
        for b in rm.successors(a):
            assert np.linalg.norm(rm.lane_points(a)[-1] - rm.lane_points(b)[0]) < 1e-6
    # every road lane has a neighbour, connectors none; stop lines at approach lane ends
    road = ~conn
    assert np.all((rm.left[road] >= 0) ^ (rm.right[road] >= 0))
    assert np.all(rm.left[conn] == -1) and np.all(rm.right[conn] == -1)
    assert rm.stop_lane.size == 9 * 4 * 2
    np.testing.assert_allclose(rm.stop_s, rm.lane_length_m[rm.stop_lane], atol=1e-6)
    straight = rm.speed_limit_mps[road].max() * 3.6
    assert 30.0 <= straight <= 50.0
    # left turns only from left lanes (which have a right neighbour), rights from right lanes
    pred = {int(b): a for a in range(rm.n_lanes) for b in rm.successors(a) if rm.junction[b] >= 0}
    for c in np.flatnonzero(rm.turn == TURN_LEFT):
        assert rm.right[pred[c]] >= 0
    for c in np.flatnonzero(rm.turn == TURN_RIGHT):
        assert rm.left[pred[c]] >= 0
    # curves are drivable by the fire engine (radius > 7.3 m)
    assert min(min_radius_m(rm.lane_points(ln)) for ln in range(rm.n_lanes)) > 7.5


def test_json_round_trip():
    rm = build_town()
    back = RoadMap.from_json_dict(rm.to_json_dict())
    assert back.n_lanes == rm.n_lanes
    np.testing.assert_allclose(back.points, rm.points, atol=1e-4)


def test_route_and_pose():
    rm = build_town()
    g = LaneGeometry.from_road_map(rm)
    r = g.route(0, 150)
    assert r[0] == 0 and r[-1] == 150
    for a, b in zip(r[:-1], r[1:], strict=True):
        assert b in rm.successors(a) or b in (rm.left[a], rm.right[a])
    lanes = np.arange(rm.n_lanes)
    s = rm.lane_length_m * 0.37
    x1, y1, h1 = g.pose(lanes, s)
    x2, y2, h2 = rm.pose_at(lanes, s)
    np.testing.assert_allclose(x1, x2, atol=1e-6)
    np.testing.assert_allclose(y1, y2, atol=1e-6)
