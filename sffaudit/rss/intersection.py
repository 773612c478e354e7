"""Time to cover a distance under RSS's stated braking patterns, vectorised; used by the
intersection rule "do both vehicles' occupation times of the conflict area overlap?"
(ad-rss `calculateTimeToCoverDistance`, `checkLateralIntersect`). Times in s, inf = never.
"""

from __future__ import annotations

import numpy as np

from sffaudit.rss.formulas import (
    PRECISION_M,
    PRECISION_MPS,
    PRECISION_S,
    accelerated_limited_movement,
    tol_eq,
    tol_gt,
)

PRECISION_MPS2 = 1e-4  # ad::physics::Acceleration precision [m/s^2]


def _required_time(v: np.ndarray, a: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Earliest positive t with v t + a t^2 / 2 = s (a != 0); NaN if never."""
    with np.errstate(invalid="ignore", divide="ignore"):
        first = -v / a
        second = np.sqrt(first * first + 2.0 * s / a)
    t1, t2 = first + second, first - second
    return np.where(tol_gt(t2, 0.0, PRECISION_S), t2, t1)


def time_for_distance(
    v_mps: np.ndarray, v_cap_mps: np.ndarray, accel_mps2: np.ndarray, dist_m: np.ndarray
) -> np.ndarray:
    """Time [s] to cover `dist_m` from speed v at constant `accel_mps2` (signed), the speed
    capped at `v_cap_mps` when accelerating. v >= 0; the distance must be reachable."""
    v, cap, a, s = np.broadcast_arrays(
        *(np.asarray(x, dtype=np.float64) for x in (v_mps, v_cap_mps, accel_mps2, dist_m))
    )
    const = tol_eq(a, 0.0, PRECISION_MPS2) | (
        ~tol_gt(cap, v, PRECISION_MPS) & tol_gt(a, 0.0, PRECISION_MPS2)
    )
    moving = ~tol_eq(v, 0.0, PRECISION_MPS)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_const = np.where(moving, s / np.where(moving, v, 1.0), np.inf)
        a_safe = np.where(const, 1.0, a)
        t_acc = _required_time(v, a_safe, s)
        t_to_cap = (cap - v) / a_safe
        capped = ~const & tol_gt(a, 0.0, PRECISION_MPS2) & tol_gt(t_acc, t_to_cap, PRECISION_S)
        d_cap = v * t_to_cap + 0.5 * a_safe * t_to_cap * t_to_cap
        t_capped = _required_time(v, a_safe, d_cap) + (s - d_cap) / cap
    return np.where(const, t_const, np.where(capped, t_capped, t_acc))


def time_to_cover_distance(
    v_mps: np.ndarray,
    v_cap_mps: np.ndarray,
    response_time_s: np.ndarray,
    accel_until_response_mps2: np.ndarray,
    accel_after_response_mps2: np.ndarray,
    dist_m: np.ndarray,
) -> np.ndarray:
    """Time [s] until a vehicle has covered `dist_m` >= 0 when it accelerates with the first
    (signed) acceleration for the response time and then with the second (a deceleration < 0)
    until it stops; inf if it stops before."""
    v_t, d_t = accelerated_limited_movement(
        v_mps, v_cap_mps, accel_until_response_mps2, response_time_s
    )
    s = np.asarray(dist_m, dtype=np.float64)
    a2 = np.asarray(accel_after_response_mps2, dtype=np.float64)
    reached_in_response = ~tol_gt(s, d_t, PRECISION_M)
    t_a = time_for_distance(v_mps, v_cap_mps, accel_until_response_mps2, s)
    stopped = tol_eq(v_t, 0.0, PRECISION_MPS)
    with np.errstate(divide="ignore", invalid="ignore"):
        stop_d = v_t * v_t / (2.0 * -a2)
    reaches = tol_gt(d_t + stop_d, s, PRECISION_M)
    t_c = response_time_s + time_for_distance(v_t, 1000.0, a2, s - d_t)
    return np.where(reached_in_response, t_a, np.where(stopped | ~reaches, np.inf, t_c))
