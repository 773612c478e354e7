"""The numba kernels against the numpy formulas (themselves checked against ad-rss)."""

from __future__ import annotations

import numpy as np

from sffaudit.rss import formulas as fm
from sffaudit.rss import kernels as kn
from sffaudit.rss.check import dynamics_vector
from sffaudit.rss.dynamics import RssDynamics


def _dyn(rng: np.random.Generator) -> RssDynamics:
    bmax = rng.uniform(6.0, 10.0)
    bmin = rng.uniform(3.0, bmax)
    return RssDynamics(
        alpha_lon_accel_max=rng.choice([0.0, rng.uniform(0.0, 5.0)]),
        alpha_lon_brake_max=bmax,
        alpha_lon_brake_min=bmin,
        alpha_lon_brake_min_correct=rng.uniform(1.0, bmin),
        alpha_lat_accel_max=rng.uniform(0.0, 1.0),
        alpha_lat_brake_min=rng.uniform(0.3, 2.0),
        lateral_fluctuation_margin=rng.uniform(0.0, 0.5),
        response_time_s=rng.uniform(0.1, 3.0),
        max_speed_on_acceleration_mps=rng.uniform(3.0, 40.0),
        min_longitudinal_safety_distance_m=rng.choice([0.0, rng.uniform(0.0, 3.0)]),
    )


def test_kernel_safe_distances_equal_numpy_formulas() -> None:
    rng = np.random.default_rng(3)
    for _ in range(500):
        d1, d2 = _dyn(rng), _dyn(rng)
        v1, v2 = rng.choice([0.0, 0.0005, rng.uniform(0, 40)], 2)
        l1, l2 = rng.uniform(-3, 3, 2)
        a, b = dynamics_vector(d1), dynamics_vector(d2)
        assert kn.safe_same_direction(v1, v2, a, b) == float(
            fm.safe_longitudinal_distance_same_direction(v1, v2, d1, d2)
        )
        assert kn.safe_opposite_direction(v1, v2, a, b) == float(
            fm.safe_longitudinal_distance_opposite_direction(v1, v2, d1, d2)
        )
        assert kn.safe_lateral(l1, l2, a, b) == float(fm.safe_lateral_distance(l1, l2, d1, d2))
        assert kn.stop_before_intersection(v1, a) == float(
            fm.stop_in_front_of_intersection_distance(v1, d1)
        )


def test_time_to_cover_is_inf_when_stopping_short() -> None:
    # 10 m/s, no acceleration for 1 s (10 m), then braking at 5 m/s^2 (10 m more): 20 m
    assert kn.time_to_cover(10.0, 100.0, 1.0, 0.0, -5.0, 25.0) == np.inf
    t = kn.time_to_cover(10.0, 100.0, 1.0, 0.0, -5.0, 15.0)
    assert 1.0 < t < 2.0 and abs(10.0 + 10.0 * (t - 1) - 2.5 * (t - 1) ** 2 - 15.0) < 1e-9
