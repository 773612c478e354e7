"""The lane frame's exact inverse, brake-along-lane on a curve and the route as a claim path
(the box overlap is tested against shapely in test_kernels.py)."""

import numpy as np
from _sff_roads import make_states

from sffaudit.sff import SffConfig, claimed_sets
from sffaudit.sff.kernels.claims import route_lanes
from sffaudit.sff.lanes import frame_pose, to_frame


def test_lane_frame_inverse_is_exact(lanes):
    rng = np.random.default_rng(1)
    for lane in (0, 1, 6):
        s = rng.uniform(-2, lanes.length_m[lane] + 2, 2000)
        d = rng.uniform(-1.7, 1.7, 2000)
        ln = np.full(2000, lane)
        x, y, h = frame_pose(lanes, ln, s, d)
        s2, d2, h2 = to_frame(lanes, ln, x, y)
        np.testing.assert_allclose(s2, s, atol=1e-9)
        np.testing.assert_allclose(d2, d, atol=1e-9)
        np.testing.assert_allclose(h2, h, atol=1e-12)


def test_brake_along_lane_follows_curved_connector(lanes):
    # on the left-turn connector (lane 6), 2 m into it, on the centre line
    x, y, h = frame_pose(lanes, np.array([6]), np.array([2.0]), np.array([0.0]))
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
    xo, yo, _ = frame_pose(lanes, np.array([0]), np.array([30.0]), np.array([1.0]))
    st2 = make_states(xo, yo, [0.2], [12.0], [0.0], [0])
    c2 = claimed_sets(st2, lanes, cfg, brake_mps2=np.array([3.0]), wheelbase_m=np.array([2.8]),
                      t0_s=0.0)
    k2 = c2.own_slices(0)
    _, d_end, _ = to_frame(lanes, np.array([1]), c2.center[0, k2 - 1, :1],
                           c2.center[0, k2 - 1, 1:])
    assert abs(d_end[0]) < 0.05


def test_route_lanes_from_the_lane_on_then_the_default_chain(lanes):
    """`route_lanes`: the route from the row's lane on; the lane first when the route misses
    it; cut to the chain's width; continued by the default chain of the last route lane."""
    chain = lanes.chain
    p = chain.shape[1]
    first = int(np.flatnonzero(chain[:, 2] >= 0)[0])  # a lane with two successors
    route = chain[first, :3].astype(np.int64)
    got = route_lanes(route, int(route[1]), chain)
    assert got[:2].tolist() == route[1:].tolist()
    assert got[2:].tolist() == chain[int(route[2]), 1 : p - 1].tolist()
    other = int(next(q for q in range(lanes.n_lanes) if q not in route))
    got = route_lanes(route, other, chain)
    assert got[:4].tolist() == [other, *route.tolist()][: min(4, p)]
    long = np.tile(route, p)
    assert route_lanes(long, int(route[0]), chain).tolist() == long[:p].tolist()
