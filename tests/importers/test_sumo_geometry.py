"""Front bumper + navigational angle -> box centre + yaw, and the SAT overlap helper."""

from __future__ import annotations

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from sffaudit.importers.box_overlap import all_pairs_overlap, boxes_overlap

from sffaudit.importers.sumo_fcd import front_to_centre
from sffaudit.log.types import ActorStates


def test_front_to_centre_cardinal_directions() -> None:
    # north, east, south, west in SUMO's navigational degrees
    angle = np.array([0.0, 90.0, 180.0, 270.0])
    length = np.full(4, 4.0)
    x, y, yaw = front_to_centre(np.zeros(4), np.zeros(4), angle, length)
    np.testing.assert_allclose(x, [0.0, -2.0, 0.0, 2.0], atol=1e-12)
    np.testing.assert_allclose(y, [-2.0, 0.0, 2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(np.cos(yaw), [0.0, 1.0, 0.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(np.sin(yaw), [1.0, 0.0, -1.0, 0.0], atol=1e-12)
    assert np.all((yaw > -np.pi - 1e-12) & (yaw <= np.pi + 1e-12))


def test_front_bumper_is_front_of_rebuilt_box() -> None:
    rng = np.random.default_rng(3)
    angle = rng.uniform(0, 360, 50)
    length = rng.uniform(2, 15, 50)
    fx, fy = rng.uniform(-100, 100, (2, 50))
    x, y, yaw = front_to_centre(fx, fy, angle, length)
    front = np.stack([x + 0.5 * length * np.cos(yaw), y + 0.5 * length * np.sin(yaw)], axis=1)
    np.testing.assert_allclose(front, np.stack([fx, fy], axis=1), atol=1e-9)


def _boxes(values: list[float]) -> ActorStates:
    v = np.array(values).reshape(-1, 5)
    n = v.shape[0]
    z = np.zeros(n)
    return ActorStates.from_arrays(
        id=np.arange(n),
        kind=z,
        x=v[:, 0],
        y=v[:, 1],
        yaw=v[:, 2],
        speed=z,
        accel=z,
        steer=z,
        length=v[:, 3],
        width=v[:, 4],
        lane=z - 1,
        flags=z,
    )


box = st.tuples(
    st.floats(-6, 6), st.floats(-6, 6), st.floats(-4, 4), st.floats(0.5, 8), st.floats(0.5, 3)
)


@settings(max_examples=200, deadline=None)
@given(st.lists(box, min_size=2, max_size=2))
def test_sat_agrees_with_shapely(pair: list[tuple[float, ...]]) -> None:
    s = _boxes([v for b in pair for v in b])
    c = s.corners
    area = shapely.Polygon(c[0]).intersection(shapely.Polygon(c[1])).area
    hit = bool(boxes_overlap(c[:1], c[1:])[0])
    if area > 1e-6:
        assert hit
    if hit:
        assert area > 0.0 or shapely.Polygon(c[0]).distance(shapely.Polygon(c[1])) < 1e-9


def test_all_pairs_finds_exactly_the_overlapping_pairs() -> None:
    rng = np.random.default_rng(0)
    n = 60
    vals = np.column_stack(
        [
            rng.uniform(0, 40, n),
            rng.uniform(0, 40, n),
            rng.uniform(-np.pi, np.pi, n),
            rng.uniform(3, 8, n),
            rng.uniform(1.5, 2.5, n),
        ]
    )
    s = _boxes(vals.ravel().tolist())
    i, j = all_pairs_overlap(s.corners)
    polys = [shapely.Polygon(c) for c in s.corners]
    expected = {
        (a, b)
        for a in range(n)
        for b in range(a + 1, n)
        if polys[a].intersection(polys[b]).area > 1e-9
    }
    assert set(zip(i.tolist(), j.tolist(), strict=True)) == expected
    assert len(expected) > 5
