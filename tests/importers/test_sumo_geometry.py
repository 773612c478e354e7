"""Front bumper + navigational angle -> box centre + yaw (of a just-inserted vehicle), and the
audit's box overlap test against shapely on rebuilt boxes."""

from __future__ import annotations

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from sffaudit.audit.geometry import box_overlap_sat
from sffaudit.importers.sumo_body import PathBodies
from sffaudit.log.types import ActorStates


def front_to_centre(
    fx: np.ndarray, fy: np.ndarray, angle: np.ndarray, length: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Boxes of vehicles seen for the first time (no path yet: straight back along the angle)."""
    ids = np.arange(fx.shape[0])
    x, y, yaw, body = PathBodies(length, 0.05).place(0, ids, fx, fy, angle, 0 * fx, length)
    np.testing.assert_allclose(body, length)
    return x, y, yaw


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


box = st.tuples(
    st.floats(-6, 6), st.floats(-6, 6), st.floats(-4, 4), st.floats(0.5, 8), st.floats(0.5, 3)
)


@settings(max_examples=200, deadline=None)
@given(st.lists(box, min_size=2, max_size=2))
def test_sat_agrees_with_shapely(pair: list[tuple[float, ...]]) -> None:
    (xa, ya, ta, la, wa), (xb, yb, tb, lb, wb) = pair
    s = ActorStates.from_arrays(
        id=[0, 1],
        kind=[0, 0],
        x=[xa, xb],
        y=[ya, yb],
        yaw=[ta, tb],
        speed=[0, 0],
        accel=[0, 0],
        steer=[0, 0],
        length=[la, lb],
        width=[wa, wb],
        lane=[-1, -1],
        flags=[0, 0],
    )
    c = s.corners
    area = shapely.Polygon(c[0]).intersection(shapely.Polygon(c[1])).area
    hit, _ = box_overlap_sat(*(np.array([v]) for v in (xa, ya, ta, la, wa, xb, yb, tb, lb, wb)))
    if area > 1e-6:
        assert hit[0]
    if hit[0]:
        assert area > 0.0 or shapely.Polygon(c[0]).distance(shapely.Polygon(c[1])) < 1e-9
