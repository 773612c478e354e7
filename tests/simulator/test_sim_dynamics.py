import numpy as np

from simulator.config import DEFAULT_BLUEPRINTS
from simulator.dynamics import bicycle_step


def test_limits_respected_for_every_blueprint():
    rng = np.random.default_rng(0)
    n = 400
    for bp in DEFAULT_BLUEPRINTS:
        v = rng.uniform(0, 15, n)
        a_cmd = rng.uniform(-30, 30, n)
        s_cmd = rng.uniform(-2, 2, n)
        ones = np.ones(n)
        x, y, yaw, v2, acc, st = bicycle_step(
            np.zeros(n), np.zeros(n), np.zeros(n), v, a_cmd, s_cmd, bp.wheelbase_m * ones,
            bp.max_accel_mps2 * ones, bp.max_brake_mps2 * ones, bp.max_steer_rad * ones, 0.05)
        assert np.all(v2 >= 0)
        assert np.all(acc <= bp.max_accel_mps2 + 1e-9)
        assert np.all(acc >= -bp.max_brake_mps2 - 1e-9)
        assert np.all(np.abs(st) <= bp.max_steer_rad + 1e-12)
        assert np.all(np.abs(st) < np.abs(s_cmd) + 1e-12)


def test_circle_radius_matches_centre_bicycle():
    wb, steer, v = 2.8, 0.3, 5.0
    x, y, yaw, sp = np.zeros(1), np.zeros(1), np.zeros(1), np.array([v])
    pts = []
    for _ in range(2000):
        x, y, yaw, sp, _, _ = bicycle_step(x, y, yaw, sp, np.zeros(1), np.array([steer]),
                                           np.array([wb]), np.array([3.0]), np.array([8.0]),
                                           np.array([0.6]), 0.01)
        pts.append((x[0], y[0]))
    pts = np.array(pts)
    beta = np.arctan(0.5 * np.tan(steer))
    r_expected = 0.5 * wb / np.sin(beta)
    centre = pts.mean(axis=0)
    r = np.linalg.norm(pts - centre, axis=1)
    assert abs(r.mean() - r_expected) / r_expected < 0.02


def test_brake_never_reverses():
    x, y, yaw, v, acc, _ = bicycle_step(np.zeros(1), np.zeros(1), np.zeros(1), np.array([0.1]),
                                        np.array([-8.0]), np.zeros(1), np.array([2.8]),
                                        np.array([3.0]), np.array([8.0]), np.array([0.6]), 0.05)
    assert v[0] == 0.0 and x[0] >= 0.0 and acc[0] > -8.0
