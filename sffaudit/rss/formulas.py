"""RSS safe distances (Shalev-Shwartz et al. 2017) with ad-rss-lib's exact conventions.

All functions are vectorised: speeds are numpy arrays (any broadcastable shapes) and the
`RssDynamics` fields may be arrays too. Decelerations are positive numbers in our API.

Where ad-rss departs from the paper's literal formulas, we follow ad-rss:
- the speed reached during the response time is capped by `max_speed_on_acceleration` (or the
  current speed if already higher), and never falls below 0 (longitudinally);
- `min_longitudinal_safety_distance` is added after the clamp at 0;
- laterally, a car still moving away after its response time gets no braking distance, and the
  margin 0.5 (mu_a + mu_b) is added before the clamp at 0;
- ad-rss's physics types compare with a precision of 1 mm (distance, speed, duration): two
  values closer than that are equal, so `max(x, 0)` keeps a tiny negative x, and a gap is safe
  only if it exceeds the safe distance by at least 1 mm. `tol_gt` / `tol_max` / `tol_min`
  reproduce these comparisons.
"""

from __future__ import annotations

import numpy as np

from sffaudit.rss.dynamics import RssDynamics

PRECISION_M = 1e-3  # ad::physics::Distance precision [m]
PRECISION_MPS = 1e-3  # ad::physics::Speed precision [m/s]
PRECISION_S = 1e-3  # ad::physics::Duration precision [s]


def tol_eq(a: np.ndarray, b: np.ndarray, eps: float = PRECISION_M) -> np.ndarray:
    """ad-physics equality: |a - b| < eps (inf == inf is True)."""
    a, b = np.asarray(a), np.asarray(b)
    with np.errstate(invalid="ignore"):
        return (np.abs(a - b) < eps) | ((a == b) & np.isinf(a))


def tol_gt(a: np.ndarray, b: np.ndarray, eps: float = PRECISION_M) -> np.ndarray:
    """ad-physics `a > b`: strictly greater and not equal within eps."""
    return (np.asarray(a) > np.asarray(b)) & ~tol_eq(a, b, eps)


def tol_max(a: np.ndarray, b: np.ndarray, eps: float = PRECISION_M) -> np.ndarray:
    """std::max(a, b) with ad-physics `<`: b only if b exceeds a by at least eps."""
    return np.where(tol_gt(b, a, eps), b, a)


def tol_min(a: np.ndarray, b: np.ndarray, eps: float = PRECISION_M) -> np.ndarray:
    """std::min(a, b) with ad-physics `<`: b only if b is below a by at least eps."""
    return np.where(tol_gt(a, b, eps), b, a)


def accelerated_limited_movement(
    v_mps: np.ndarray, v_cap_mps: np.ndarray, accel_mps2: np.ndarray, duration_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Speed [m/s] and distance [m] after accelerating (or braking) for `duration_s`, the speed
    clamped at 0 and capped at max(v_cap, v) (ad-rss `calculateAcceleratedLimitedMovement`).
    Inputs broadcast; v_mps >= 0."""
    v = np.asarray(v_mps, dtype=np.float64)
    a = np.asarray(accel_mps2, dtype=np.float64)
    t = np.asarray(duration_s, dtype=np.float64)
    v_end = tol_max(0.0, v + a * t, PRECISION_MPS)
    v_end = tol_min(tol_max(v_cap_mps, v, PRECISION_MPS), v_end, PRECISION_MPS)
    nonzero = a != 0.0
    t_acc = np.where(nonzero, (v_end - v) / np.where(nonzero, a, 1.0), 0.0)
    dist = v * t + 0.5 * a * t_acc * t_acc + (v_end - v) * (t - t_acc)
    return v_end, dist


def stopping_distance(v_mps: np.ndarray, brake_mps2: np.ndarray) -> np.ndarray:
    """v^2 / (2 * brake) [m]; brake > 0 [m/s^2]."""
    v = np.asarray(v_mps, dtype=np.float64)
    return v * v / (2.0 * np.asarray(brake_mps2, dtype=np.float64))


def lon_distance_after_braking_pattern(
    v_mps: np.ndarray, dyn: RssDynamics, brake_mps2: np.ndarray
) -> np.ndarray:
    """Distance [m] covered accelerating at accel_max for the response time (speed capped),
    then braking at `brake_mps2` (> 0) to a stop."""
    v_end, d_resp = accelerated_limited_movement(
        v_mps, dyn.max_speed_on_acceleration_mps, dyn.alpha_lon_accel_max, dyn.response_time_s
    )
    return d_resp + stopping_distance(v_end, brake_mps2)


def safe_longitudinal_distance_same_direction(
    v_front_mps: np.ndarray,
    v_rear_mps: np.ndarray,
    dyn_front: RssDynamics,
    dyn_rear: RssDynamics,
) -> np.ndarray:
    """Minimal safe gap [m] (bumper to bumper) behind a vehicle driving the same way.

    v_front_mps: the front vehicle's (minimal) longitudinal speed, v_rear_mps: the rear
    vehicle's (maximal) speed, both >= 0 [m/s]. The rear accelerates for its response time then
    brakes at brake_min; the front brakes at brake_max. Returns the broadcast shape.
    """
    d_rear = lon_distance_after_braking_pattern(v_rear_mps, dyn_rear, dyn_rear.alpha_lon_brake_min)
    d_front = stopping_distance(v_front_mps, dyn_front.alpha_lon_brake_max)
    return tol_max(d_rear - d_front, 0.0) + dyn_rear.min_longitudinal_safety_distance_m


def safe_longitudinal_distance_opposite_direction(
    v_correct_mps: np.ndarray,
    v_other_mps: np.ndarray,
    dyn_correct: RssDynamics,
    dyn_other: RssDynamics,
) -> np.ndarray:
    """Minimal safe gap [m] between two vehicles driving towards each other.

    v_correct_mps: speed of the vehicle in its correct lane (it brakes at brake_min_correct),
    v_other_mps: speed of the other (brakes at brake_min); both (maximal) speeds >= 0 [m/s]
    towards each other. Both accelerate for their response times first.
    """
    d_correct = lon_distance_after_braking_pattern(
        v_correct_mps, dyn_correct, dyn_correct.alpha_lon_brake_min_correct
    )
    d_other = lon_distance_after_braking_pattern(
        v_other_mps, dyn_other, dyn_other.alpha_lon_brake_min
    )
    return (
        d_correct
        + d_other
        + tol_max(
            dyn_correct.min_longitudinal_safety_distance_m,
            dyn_other.min_longitudinal_safety_distance_m,
        )
    )


def _lat_offset(
    v_mps: np.ndarray, accel_mps2: np.ndarray, brake_mps2: np.ndarray, t_s: np.ndarray
) -> np.ndarray:
    """Signed lateral offset [m] (positive right): accelerate at `accel` (signed) for t_s, then
    brake with signed deceleration `brake` to a lateral stop if still moving that way."""
    v = np.asarray(v_mps, dtype=np.float64)
    v_end = v + accel_mps2 * t_s
    d = v * t_s + 0.5 * accel_mps2 * t_s * t_s
    moving_towards = np.signbit(v_end) != np.signbit(np.asarray(brake_mps2, dtype=np.float64))
    return d + np.where(moving_towards, v_end * v_end / (2.0 * -brake_mps2), 0.0)


def safe_lateral_distance(
    v_lat_left_mps: np.ndarray,
    v_lat_right_mps: np.ndarray,
    dyn_left: RssDynamics,
    dyn_right: RssDynamics,
) -> np.ndarray:
    """Minimal safe lateral gap [m] between a left and a right vehicle.

    Lateral speeds are positive to the RIGHT (ad-rss): v_lat_left_mps is the left vehicle's
    (maximal) lateral speed, v_lat_right_mps the right vehicle's (minimal) one. Each accelerates
    towards the other at alpha_lat_accel_max for its response time, then brakes laterally at
    alpha_lat_brake_min; margin 0.5 (mu_left + mu_right) is added before the clamp at 0.
    """
    a_l = np.asarray(dyn_left.alpha_lat_accel_max, dtype=np.float64)
    b_l = np.asarray(dyn_left.alpha_lat_brake_min, dtype=np.float64)
    a_r = np.asarray(dyn_right.alpha_lat_accel_max, dtype=np.float64)
    b_r = np.asarray(dyn_right.alpha_lat_brake_min, dtype=np.float64)
    d_left = _lat_offset(v_lat_left_mps, a_l, -b_l, dyn_left.response_time_s)
    d_right = _lat_offset(v_lat_right_mps, -a_r, b_r, dyn_right.response_time_s)
    safe = d_left - d_right
    safe = safe + 0.5 * (
        np.asarray(dyn_left.lateral_fluctuation_margin)
        + np.asarray(dyn_right.lateral_fluctuation_margin)
    )
    return tol_max(safe, 0.0)


def stop_in_front_of_intersection_distance(v_mps: np.ndarray, dyn: RssDynamics) -> np.ndarray:
    """Distance [m] a vehicle needs to stop (response time at accel_max, then brake_min), plus
    min_longitudinal_safety_distance: the non-priority vehicle must have more than this to the
    intersection entry (ad-rss `checkStopInFrontIntersection`)."""
    return (
        lon_distance_after_braking_pattern(v_mps, dyn, dyn.alpha_lon_brake_min)
        + dyn.min_longitudinal_safety_distance_m
    )
