"""Rule "lateral" of the SFF policy: the pursuit point lies on the lane centre line along the
path, and pure pursuit steers toward it within the steering limit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sffaudit.policies.sff.lateral import lane_pose, pure_pursuit, pursuit_point
from sffaudit.policies.sff.tables import RoadTables
from simulator.config import ScenarioConfig
from simulator.lanes import LaneGeometry
from simulator.world import World


@pytest.fixture(scope="module")
def town():
    w = World(ScenarioConfig(n_npcs=1, aggression="no"))
    w.reset(0)
    return w.road_map, RoadTables.build(w.road_map, LaneGeometry.of(w.road_map))


def test_lane_pose_is_the_road_maps_centre_line(town):
    rm, road = town
    rng = np.random.default_rng(0)
    lanes = rng.integers(0, rm.n_lanes, 200)
    s = rng.uniform(-2.0, 1.1, 200) * rm.lane_length_m[lanes]
    x, y, h = rm.pose_at(lanes, s)
    for k in range(200):
        px, py, ph = lane_pose(road, int(lanes[k]), float(s[k]))
        assert (px, py) == (x[k], y[k])  # clipped to the lane like pose_at
        assert ph == pytest.approx(h[k], abs=1e-12)


def test_the_pursuit_point_is_on_the_lane_and_continues_along_the_path(town):
    rm, road = town
    lane = int(np.flatnonzero((rm.junction < 0) & (rm.lane_length_m > 70))[0])
    nxt = int(rm.successors(lane)[-1])
    path = np.array([lane, nxt], np.int64)
    length = float(rm.lane_length_m[lane])
    for s in (0.0, 10.0, length - 1.0):
        assert pursuit_point(road, path, lane, s) == lane_pose(road, lane, s)[:2]
    ahead = 5.0
    x, y = pursuit_point(road, path, lane, length + ahead)  # past the end: on the next lane
    assert (x, y) == lane_pose(road, nxt, ahead)[:2]
    default = int(rm.successors(lane)[0])  # the path ends: the first successor
    assert (
        pursuit_point(road, path[:1], lane, length + ahead) == lane_pose(road, default, ahead)[:2]
    )
    on, _, d, _ = rm.project(np.array([[x, y]]), lanes=np.array([nxt]))
    assert on[0] == nxt and abs(d[0]) < 1e-6


def test_pure_pursuit_steers_toward_the_point_within_the_limit():
    wb, limit = 2.8, 0.6
    assert pure_pursuit(0.0, 0.0, 0.0, wb, limit, (20.0, 0.0)) == pytest.approx(0.0)
    left = pure_pursuit(0.0, 0.0, 0.0, wb, limit, (20.0, 2.0))
    right = pure_pursuit(0.0, 0.0, 0.0, wb, limit, (20.0, -2.0))
    assert 0.0 < left < limit and right == pytest.approx(-left)
    assert pure_pursuit(0.0, 0.0, 0.0, wb, limit, (0.0, 5.0)) == limit  # sharp: clipped
    # the arc through the rear axle and the point: curvature 2 sin(alpha) / distance
    rx = -0.5 * wb
    alpha = math.atan2(2.0, 20.0 - rx)
    assert left == pytest.approx(math.atan(2.0 * wb * math.sin(alpha) / math.hypot(20.0 - rx, 2.0)))
