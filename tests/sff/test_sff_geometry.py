"""Exact rectangle overlap vs shapely, the lane frame's exact inverse, brake-along-lane on a
curve."""

import numpy as np
import shapely
from _sff_roads import make_states
from hypothesis import given, settings
from hypothesis import strategies as st

from sffaudit.sff import SffConfig, claimed_sets
from sffaudit.sff.lanes import frame_pose, to_frame
from sffaudit.sff.overlap import rect_corners, rect_overlap_area


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_overlap_matches_shapely(seed):
    rng = np.random.default_rng(seed)
    q = 64
    a = [rng.uniform(-3, 3, q), rng.uniform(-3, 3, q), rng.uniform(-4, 4, q),
         rng.uniform(0.3, 3, q), rng.uniform(0.3, 2, q)]
    b = [rng.uniform(-3, 3, q), rng.uniform(-3, 3, q), rng.uniform(-4, 4, q),
         rng.uniform(0.3, 3, q), rng.uniform(0.3, 2, q)]
    ours = rect_overlap_area(*a, *b)
    ref = shapely.area(shapely.intersection(
        shapely.polygons(rect_corners(*a)), shapely.polygons(rect_corners(*b))))
    np.testing.assert_allclose(ours, ref, atol=1e-10)


def test_overlap_aligned_and_touching():
    z, one = np.zeros(4), np.ones(4)
    area = rect_overlap_area(z, z, z, 2 * one, one, np.array([1.0, 3.0, 4.0, 0.0]),
                             np.array([0.0, 0.0, 0.0, 2.0]), z, 2 * one, one)
    np.testing.assert_allclose(area, [6.0, 2.0, 0.0, 0.0])


def test_lane_frame_inverse_is_exact(lanes):
    rng = np.random.default_rng(1)
    for lane in (0, 1, 6):
        s = rng.uniform(-2, lanes.length_m[lane] + 2, 2000)
        d = rng.uniform(-1.7, 1.7, 2000)
        ln = np.full(2000, lane)
        x, y, h = frame_pose(lanes, None, ln, s, d)
        s2, d2, h2 = to_frame(lanes, None, ln, x, y)
        np.testing.assert_allclose(s2, s, atol=1e-9)
        np.testing.assert_allclose(d2, d, atol=1e-9)
        np.testing.assert_allclose(h2, h, atol=1e-12)


def test_brake_along_lane_follows_curved_connector(lanes):
    # on the left-turn connector (lane 6), 2 m into it, on the centre line
    x, y, h = frame_pose(lanes, None, np.array([6]), np.array([2.0]), np.array([0.0]))
    states = make_states(x, y, h, [9.0], [0.0], [6])
    cfg = SffConfig(reaction_s=0.3)
    c = claimed_sets(states, lanes, cfg, brake_mps2=np.array([3.0]), wheelbase_m=np.array([2.8]),
                     t0_s=0.0)
    k = c.own_slices(0)
    centre = c.center[0, :k]
    radius = np.hypot(centre[:, 0] + 10.0, centre[:, 1] - 10.0)
    sigma = 9.0 * 0.3 + 81 / 6
    assert sigma + 2.0 < lanes.length_m[6]  # stops inside the curve
    np.testing.assert_allclose(radius, 11.75, atol=0.01)  # on the arc (chord error only)
    tangent = np.arctan2(centre[:, 1] - 10.0, centre[:, 0] + 10.0) + np.pi / 2
    ang = (c.yaw[0, :k] - tangent + np.pi) % (2 * np.pi) - np.pi
    assert np.abs(ang).max() < 0.03
    assert np.ptp(c.yaw[0, :k]) > 1.0  # it really turned
    # a lateral offset blends away along the lane
    xo, yo, _ = frame_pose(lanes, None, np.array([0]), np.array([30.0]), np.array([1.0]))
    st2 = make_states(xo, yo, [0.2], [12.0], [0.0], [0])
    c2 = claimed_sets(st2, lanes, cfg, brake_mps2=np.array([3.0]), wheelbase_m=np.array([2.8]),
                      t0_s=0.0)
    k2 = c2.own_slices(0)
    _, d_end, _ = to_frame(lanes, None, np.array([1]), c2.center[0, k2 - 1, :1],
                           c2.center[0, k2 - 1, 1:])
    assert abs(d_end[0]) < 0.05
