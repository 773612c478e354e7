"""Closed forms of the scalar RSS kernels (`formulas`); their safe distances against the real
ad-rss are in `test_against_adrss`."""

from __future__ import annotations

import numpy as np

from sffaudit.rss import formulas as fm
from sffaudit.rss.dynamics import RssDynamics, dynamics_vector


def test_stop_before_intersection_closed_form() -> None:
    """Response time at accel max (speed capped at 11 m/s after 0.5 s: 10 + 0.25 + 0.5 m), then
    v^2 / 2 b_min, plus the minimum gap."""
    d = RssDynamics(alpha_lon_accel_max=2.0, alpha_lon_brake_min=4.0, response_time_s=1.0,
                    max_speed_on_acceleration_mps=11.0, min_longitudinal_safety_distance_m=0.5)
    vec = dynamics_vector(d)
    assert abs(fm.stop_before_intersection(10.0, vec) - (10.75 + 11.0**2 / 8.0 + 0.5)) < 1e-12
    assert abs(fm.stop_before_intersection(0.0, vec) - (1.0 + 2.0**2 / 8.0 + 0.5)) < 1e-12


def test_time_to_cover_is_inf_when_stopping_short() -> None:
    # 10 m/s, no acceleration for 1 s (10 m), then braking at 5 m/s^2 (10 m more): 20 m
    assert fm.time_to_cover(10.0, 100.0, 1.0, 0.0, -5.0, 25.0) == np.inf
    t = fm.time_to_cover(10.0, 100.0, 1.0, 0.0, -5.0, 15.0)
    assert 1.0 < t < 2.0 and abs(10.0 + 10.0 * (t - 1) - 2.5 * (t - 1) ** 2 - 15.0) < 1e-9
