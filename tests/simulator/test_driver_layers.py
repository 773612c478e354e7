"""Each layer of the NPC driver on its own (the numba functions called from Python)."""

import numpy as np
import pytest

from simulator.driver.junction import has_way
from simulator.driver.lateral import lane_change_offset
from simulator.driver.longitudinal import idm_accel, idm_term
from simulator.driver.params import MAX_PATH, Binding, tighter
from simulator.driver.route import along_route, route_ahead, route_hop

AMAX, B, BMAX, T, S0, DELTA = 3.0, 3.0, 8.0, 1.3, 2.5, 4.0


def _accel(v, v0, gap=None, v_leader=0.0):
    term = 0.0 if gap is None else idm_term(v, v - v_leader, gap, AMAX, B, T, S0)
    return idm_accel(v, v0, term, AMAX, BMAX, DELTA)


def test_idm_free_road():
    assert _accel(0.0, 10.0) == AMAX  # full throttle from standstill
    assert _accel(10.0, 10.0) == pytest.approx(0.0, abs=1e-12)  # cruising at v0
    assert _accel(12.0, 10.0) < 0.0  # too fast: slows down
    assert 0.0 < _accel(9.0, 10.0) < AMAX


def test_idm_standstill_gap_is_the_equilibrium():
    assert _accel(0.0, 10.0, gap=S0) == pytest.approx(0.0, abs=1e-12)
    assert _accel(0.0, 10.0, gap=S0 + 1.0) > 0.0  # creeps up
    assert _accel(0.0, 10.0, gap=S0 - 1.0) < 0.0  # backs off (the bicycle holds it at 0)
    assert _accel(15.0, 15.0, gap=1.0) == -BMAX  # clipped at the brake limit
    # a faster closing speed asks for more braking at the same gap
    assert _accel(10.0, 10.0, gap=20.0, v_leader=0.0) < _accel(10.0, 10.0, gap=20.0, v_leader=10.0)


def test_tighter_keeps_the_largest_term():
    b = Binding(0.0, -1, 0.0, 0)
    b = tighter(b, 0.5, 3, 12.0, 1)
    assert b == (0.5, 3, 12.0, 1)
    assert tighter(b, 0.4, 4, 2.0, 2) == b
    assert tighter(b, 0.5, 4, 2.0, 2) == b  # ties keep the first
    assert tighter(b, 0.9, -1, 2.0, 2) == (0.9, -1, 2.0, 2)


def test_lane_change_offset_smoothstep():
    assert lane_change_offset(-3.5, 0.0, 0.0, 2.5) == -3.5
    assert lane_change_offset(-3.5, 2.5, 0.0, 2.5) == 0.0
    assert lane_change_offset(-3.5, 1.25, 0.0, 2.5) == pytest.approx(-1.75)
    offs = [abs(lane_change_offset(-3.5, t, 0.2, 2.5)) for t in np.linspace(0.0, 3.0, 31)]
    assert all(a >= b for a, b in zip(offs, offs[1:], strict=False))


@pytest.mark.parametrize(
    ("inside_i", "inside_j", "ti", "tj", "rank_i", "rank_j", "expect"),
    [
        (False, True, 0.1, 9.0, 2, 0, True),  # inside the junction beats outside
        (True, False, 9.0, 0.1, 0, 2, False),
        (True, True, 2.0, 1.0, 0, 0, True),  # both inside: first to the zone
        (False, False, 2.0, 1.0, 1, 1, True),  # both outside, same rank: first to the zone
        (False, False, 1.0, 2.0, 0, 2, True),  # higher rank (straight over left)
        (False, False, 1.0, 2.0, 2, 0, False),
        (False, False, 1.0, 5.0, 0, 2, False),  # beyond the gap acceptance time: ignored
    ],
)
def test_junction_right_of_way(inside_i, inside_j, ti, tj, rank_i, rank_j, expect):
    assert has_way(3, 5, inside_i, inside_j, ti, tj, rank_i, rank_j, 4.0) is expect


def test_equal_arrival_goes_to_the_lower_row():
    assert has_way(5, 3, True, True, 1.0, 1.0, 0, 0, 4.0)
    assert not has_way(3, 5, True, True, 1.0, 1.0, 0, 0, 4.0)


def test_route_ahead_follows_successors(world_no):
    g = world_no.geometry
    geo = g.kernel
    rm = world_no.road_map
    lane, dest = 0, int(np.flatnonzero(g.junction < 0)[-1])
    lanes, dist = np.empty(MAX_PATH, np.int64), np.empty(MAX_PATH)
    n = route_ahead(geo, lane, 10.0, dest, 60.0, lanes, dist)
    assert lanes[0] == lane and dist[0] == -10.0
    for k in range(1, n):
        assert lanes[k] in rm.successors(int(lanes[k - 1]))
        assert dist[k] == pytest.approx(dist[k - 1] + g.length[lanes[k - 1]])
    assert dist[n - 1] + g.length[lanes[n - 1]] >= 60.0 or n == MAX_PATH
    # a point past the lane end is carried onto the successor toward the destination
    nxt, s = along_route(geo, lane, g.length[lane] + 3.0, dest)
    assert nxt == g.toward[dest, lane] and s == pytest.approx(3.0)
    assert route_hop(geo, lane, lane) == -1
    assert route_hop(geo, lane, dest) == g.next_hop[lane, dest]
