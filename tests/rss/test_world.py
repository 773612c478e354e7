"""build_constellations on a hand-rolled road: types, distances, lateral frame, speeds."""

from __future__ import annotations

import numpy as np
import pytest
from roads import states, straight_road

from sffaudit.errors import InvalidStateError
from sffaudit.rss import constellation as cs
from sffaudit.rss.world import build_constellations


def _scene():
    return states(
        [
            {"id": 0, "x": 100.0, "y": 0.0, "yaw": 0.0, "speed": 10.0, "lane": 0, "flags": 1},
            {"id": 1, "x": 130.0, "y": 0.0, "yaw": 0.0, "speed": 8.0, "lane": 0},  # leader
            {"id": 2, "x": 80.0, "y": 3.5, "yaw": 0.05, "speed": 12.0, "lane": 1},  # left, behind
            {"id": 3, "x": 200.0, "y": 7.0, "yaw": np.pi, "speed": 9.0, "lane": 2},  # oncoming
            {
                "id": 4,
                "x": 300.0,
                "y": -40.0,
                "yaw": np.pi / 2,
                "speed": 10.0,
                "lane": 3,
            },  # crossing
            {"id": 5, "x": 900.0, "y": 0.0, "yaw": 0.0, "speed": 8.0, "lane": 0},  # far away
        ]
    )


def test_types_and_distances() -> None:
    c = build_constellations(_scene(), 0, straight_road(), range_m=250.0)
    assert c.object_id.tolist() == [1, 2, 3, 4, 5]
    assert c.type.tolist() == [
        cs.SAME_DIRECTION,
        cs.SAME_DIRECTION,
        cs.OPPOSITE_DIRECTION,
        cs.INTERSECTION_SAME_PRIORITY,
        cs.NOT_RELEVANT,
    ]
    # leader: bumper to bumper 30 - 4.6, ego behind
    assert c.lon_position[0] == cs.LON_AT_BACK
    assert c.lon_distance_m[0] == pytest.approx(30.0 - 4.6)
    assert c.lat_position[0] == cs.LAT_OVERLAP
    # left lane car: the ego is to its right; lateral gap 3.5 - widths (car slightly yawed)
    assert c.lat_position[1] == cs.LAT_AT_RIGHT
    ext = 2.3 * np.sin(0.05) + 0.95 * np.cos(0.05)
    assert c.lat_distance_m[1] == pytest.approx(3.5 - 0.95 - ext)
    assert c.other_lat_speed_min_mps[1] == pytest.approx(-12.0 * np.sin(0.05))  # moving left
    # oncoming: speed along its own direction, it is in its correct lane, the ego too
    assert c.other_lon_speed_max_mps[2] == pytest.approx(9.0)
    assert c.other_in_correct_lane[2] and c.ego_in_correct_lane[2]
    # crossing: conflict area x in [298.25, 301.75] on the ego route, y in [-1.75, 1.75]
    assert c.ego_enter_m[3] == pytest.approx(298.25 - 102.3)  # 196 m: range_m=250 below
    assert c.ego_leave_m[3] == pytest.approx(301.75 - 97.7)
    assert c.other_enter_m[3] == pytest.approx(40.0 - 1.75 - 2.3)


def test_ego_in_oncoming_lane_is_not_in_correct_lane() -> None:
    s = states(
        [
            {"id": 0, "x": 100.0, "y": 7.0, "yaw": 0.0, "speed": 10.0, "lane": 0},
            {"id": 3, "x": 200.0, "y": 7.0, "yaw": np.pi, "speed": 9.0, "lane": 2},
        ]
    )
    c = build_constellations(s, 0, straight_road())
    assert c.type[0] == cs.OPPOSITE_DIRECTION
    assert not c.ego_in_correct_lane[0]
    assert c.other_in_correct_lane[0]


def test_bad_ego_index_raises() -> None:
    with pytest.raises(InvalidStateError):
        build_constellations(_scene(), 9, straight_road())
