"""Bodies along the driven path (`sumo_body.PathBodies`) against analytic paths."""

from __future__ import annotations

import numpy as np
import pytest

from sffaudit.importers.sumo_body import PathBodies

DT_S = 0.05


def _drive(bodies: PathBodies, fronts: np.ndarray, angles_deg: np.ndarray, speed: float):
    out = None
    for k in range(fronts.shape[0]):
        out = bodies.place(
            k,
            np.array([0]),
            fronts[k : k + 1, 0],
            fronts[k : k + 1, 1],
            angles_deg[k : k + 1],
            np.array([speed]),
            np.array([4.6]),
        )
    return out


@pytest.mark.parametrize("radius_m", [6.0, 12.0, 30.0])
def test_rear_follows_a_circular_path(radius_m: float) -> None:
    """Driving anticlockwise on a circle: the rear sits on the circle one length (of arc)
    behind the front, so the body is the chord, not the tangent."""
    speed, length = 5.0, 4.6
    n = 200
    s = speed * DT_S * np.arange(n)
    phi = s / radius_m
    fronts = np.stack([radius_m * np.cos(phi), radius_m * np.sin(phi)], axis=1)
    heading = phi + np.pi / 2  # CCW travel
    nav = np.degrees(np.pi / 2 - heading) % 360
    x, y, yaw, body = _drive(PathBodies(np.array([length]), DT_S), fronts, nav, speed)
    rear_phi = phi[-1] - length / radius_m
    rear = radius_m * np.array([np.cos(rear_phi), np.sin(rear_phi)])
    u = np.array([np.cos(yaw[0]), np.sin(yaw[0])])
    got_rear = np.array([x[0], y[0]]) - 0.5 * body[0] * u
    chord = 2 * radius_m * np.sin(length / (2 * radius_m))
    assert np.hypot(*(got_rear - rear)) < 0.02
    assert body[0] == pytest.approx(chord, abs=0.02)
    front = np.array([x[0], y[0]]) + 0.5 * body[0] * u
    np.testing.assert_allclose(front, fronts[-1], atol=1e-9)


def test_a_lane_change_moves_the_whole_body_sideways() -> None:
    """SUMO changes lanes in one step (duration 0): the body keeps its heading and length."""
    speed = 10.0
    n = 40
    x_front = speed * DT_S * np.arange(n)
    y_front = np.where(np.arange(n) >= 30, 3.2, 0.0)
    fronts = np.stack([x_front, y_front], axis=1)
    x, y, yaw, body = _drive(PathBodies(np.array([4.6]), DT_S), fronts, np.full(n, 90.0), speed)
    assert yaw[0] == pytest.approx(0.0, abs=1e-9) and body[0] == pytest.approx(4.6)
    assert y[0] == pytest.approx(3.2) and x[0] == pytest.approx(x_front[-1] - 2.3)


def test_just_inserted_vehicle_extends_straight_back() -> None:
    x, y, yaw, body = _drive(
        PathBodies(np.array([4.6]), DT_S), np.array([[10.0, 0.0]]), np.array([0.0]), 0.0
    )
    # heading north (navigational 0): the box reaches 4.6 m south of the front
    assert (x[0], y[0], body[0]) == pytest.approx((10.0, -2.3, 4.6))
    assert yaw[0] == pytest.approx(np.pi / 2)
