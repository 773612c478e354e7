"""RSS safe distances (Shalev-Shwartz et al. 2017) with ad-rss-lib's exact conventions.

One implementation: scalar numba kernels, written as ad-rss writes them (one pair of vehicles at
a time). The check and the audit's replay call them row by row inside their own kernels
(`kernels.verdict_rows`); the public functions at the end are their vectorised face, which
broadcasts speeds and `RssDynamics` (whose fields may be arrays) and loops the same kernels over
the elements. The kernels take each vehicle's dynamics as a (10,) float64 vector in
`dynamics.DYN_FIELDS` order (`dynamics.dynamics_vector`); decelerations are positive numbers.

Where ad-rss departs from the paper's literal formulas, we follow ad-rss:
- the speed reached during the response time is capped by `max_speed_on_acceleration` (or the
  current speed if already higher), and never falls below 0 (longitudinally);
- `min_longitudinal_safety_distance` is added after the clamp at 0;
- laterally, a car still moving away after its response time gets no braking distance, and the
  margin 0.5 (mu_a + mu_b) is added before the clamp at 0;
- ad-rss's physics types compare with a precision (1 mm, 1 mm/s, 1 ms, 1e-4 m/s^2): two values
  closer than that are equal, so `max(x, 0)` keeps a tiny negative x, and a gap is safe only if
  it exceeds the safe distance by at least 1 mm. `eq` / `gt` / `tmax` / `tmin` are these
  comparisons.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sffaudit.rss.dynamics import (
    ACC,
    BCOR,
    BMAX,
    BMIN,
    DYN_FIELDS,
    LAT_ACC,
    LAT_BMIN,
    MIN_LON,
    MU,
    T_RESP,
    VMAX,
    RssDynamics,
)

# ad-physics precisions: Distance [m], Speed [m/s], Duration [s], Acceleration [m/s^2]
EPS_M, EPS_MPS, EPS_S, EPS_MPS2 = 1e-3, 1e-3, 1e-3, 1e-4
INF = math.inf

_jit = njit(cache=True, error_model="numpy")


# ------------------------------------------------------------------ ad-physics comparisons
@_jit
def eq(a: float, b: float, eps: float) -> bool:
    """a == b within eps (inf == inf)."""
    return a == b or abs(a - b) < eps


@_jit
def gt(a: float, b: float, eps: float) -> bool:
    """a > b and not equal within eps."""
    return a > b and not eq(a, b, eps)


@_jit
def tmax(a: float, b: float, eps: float) -> float:
    """std::max(a, b) with the ad-physics `<`: b only if it exceeds a by at least eps."""
    return b if gt(b, a, eps) else a


@_jit
def tmin(a: float, b: float, eps: float) -> float:
    """std::min(a, b) with the ad-physics `<`: b only if it is below a by at least eps."""
    return b if gt(a, b, eps) else a


# ------------------------------------------------------------------ safe distances
@_jit
def accelerated_limited_movement(v: float, v_cap: float, a: float, t: float):
    """(speed [m/s], distance [m]) after `t` [s] at `a` [m/s^2] from speed v >= 0, the speed
    clamped at 0 and capped at max(v_cap, v) (ad-rss `calculateAcceleratedLimitedMovement`)."""
    v_end = tmax(0.0, v + a * t, EPS_MPS)
    v_end = tmin(tmax(v_cap, v, EPS_MPS), v_end, EPS_MPS)
    t_acc = (v_end - v) / a if a != 0.0 else 0.0
    return v_end, v * t + 0.5 * a * t_acc * t_acc + (v_end - v) * (t - t_acc)


@_jit
def braking_pattern_distance(v: float, dyn: np.ndarray, brake: float) -> float:
    """Distance [m] covered accelerating at accel_max for the response time (speed capped),
    then braking at `brake` > 0 [m/s^2] to a stop."""
    v_end, d = accelerated_limited_movement(v, dyn[VMAX], dyn[ACC], dyn[T_RESP])
    return d + v_end * v_end / (2.0 * brake)


@_jit
def safe_same_direction(v_front: float, v_rear: float, front: np.ndarray, rear: np.ndarray):
    """Minimal safe gap [m] (bumper to bumper) behind a vehicle driving the same way: the rear
    (maximal speed v_rear) accelerates for its response time then brakes at brake_min; the front
    (minimal speed v_front) brakes at brake_max. Speeds >= 0 [m/s]."""
    d_rear = braking_pattern_distance(v_rear, rear, rear[BMIN])
    d_front = v_front * v_front / (2.0 * front[BMAX])
    return tmax(d_rear - d_front, 0.0, EPS_M) + rear[MIN_LON]


@_jit
def safe_opposite_direction(v_correct: float, v_other: float, dc: np.ndarray, do: np.ndarray):
    """Minimal safe gap [m] between two vehicles driving towards each other: the one in its
    correct lane (dynamics dc) brakes at brake_min_correct, the other at brake_min, both after
    accelerating for their response times. (Maximal) speeds >= 0 [m/s] towards each other."""
    d_c = braking_pattern_distance(v_correct, dc, dc[BCOR])
    d_o = braking_pattern_distance(v_other, do, do[BMIN])
    return d_c + d_o + tmax(dc[MIN_LON], do[MIN_LON], EPS_M)


@_jit
def _lat_offset(v: float, accel: float, brake: float, t: float) -> float:
    """Signed lateral offset [m] (positive right): accelerate at `accel` (signed) for t [s],
    then brake with signed deceleration `brake` to a lateral stop if still moving that way."""
    v_end = v + accel * t
    d = v * t + 0.5 * accel * t * t
    if (math.copysign(1.0, v_end) < 0.0) != (math.copysign(1.0, brake) < 0.0):
        d += v_end * v_end / (2.0 * -brake)
    return d


@_jit
def safe_lateral(v_left: float, v_right: float, left: np.ndarray, right: np.ndarray) -> float:
    """Minimal safe lateral gap [m] between a left and a right vehicle. Lateral speeds are
    positive to the RIGHT: v_left the left vehicle's (maximal), v_right the right one's
    (minimal) [m/s]. Each accelerates towards the other at alpha_lat_accel_max for its response
    time, then brakes at alpha_lat_brake_min; 0.5 (mu_left + mu_right) is added before the clamp
    at 0."""
    d_l = _lat_offset(v_left, left[LAT_ACC], -left[LAT_BMIN], left[T_RESP])
    d_r = _lat_offset(v_right, -right[LAT_ACC], right[LAT_BMIN], right[T_RESP])
    return tmax(d_l - d_r + 0.5 * (left[MU] + right[MU]), 0.0, EPS_M)


@_jit
def stop_before_intersection(v: float, dyn: np.ndarray) -> float:
    """Distance [m] a vehicle at speed v [m/s] needs to stop (response time at accel_max, then
    brake_min), plus min_longitudinal_safety_distance: the non-priority vehicle must have more
    than this to the conflict area (ad-rss `checkStopInFrontIntersection`)."""
    return braking_pattern_distance(v, dyn, dyn[BMIN]) + dyn[MIN_LON]


# ------------------------------------------------------------------ time to cover a distance
@_jit
def _required_time(v: float, a: float, s: float) -> float:
    first = -v / a
    second = np.sqrt(first * first + 2.0 * s / a)
    t2 = first - second
    return t2 if gt(t2, 0.0, EPS_S) else first + second


@_jit
def time_for_distance(v: float, cap: float, a: float, s: float) -> float:
    """Time [s] to cover s [m] from speed v [m/s] at constant a [m/s^2], the speed capped at
    `cap`; inf when it never gets there."""
    if eq(a, 0.0, EPS_MPS2) or (not gt(cap, v, EPS_MPS) and gt(a, 0.0, EPS_MPS2)):
        return s / v if not eq(v, 0.0, EPS_MPS) else INF
    t_acc = _required_time(v, a, s)
    t_to_cap = (cap - v) / a
    if gt(a, 0.0, EPS_MPS2) and gt(t_acc, t_to_cap, EPS_S):
        d_cap = v * t_to_cap + 0.5 * a * t_to_cap * t_to_cap
        return _required_time(v, a, d_cap) + (s - d_cap) / cap
    return t_acc


@_jit
def time_to_cover(v: float, cap: float, t_resp: float, a1: float, a2: float, s: float):
    """Time [s] to cover `s` accelerating at a1 for t_resp then at a2 < 0; inf if it stops."""
    v_t, d_t = accelerated_limited_movement(v, cap, a1, t_resp)
    if not gt(s, d_t, EPS_M):
        return time_for_distance(v, cap, a1, s)
    if eq(v_t, 0.0, EPS_MPS) or not gt(d_t + v_t * v_t / (2.0 * -a2), s, EPS_M):
        return INF
    return t_resp + time_for_distance(v_t, 1000.0, a2, s - d_t)


# ------------------------------------------------------------------ the vectorised face
_SAME, _OPPOSITE, _LATERAL = 0, 1, 2


@_jit
def _pair_rows(formula: int, v_a: np.ndarray, v_b: np.ndarray, dyn_a: np.ndarray,
               dyn_b: np.ndarray) -> np.ndarray:
    """`formula` (_SAME, _OPPOSITE or _LATERAL) of each pair i: speeds (N,), dynamics (N, 10)."""
    out = np.empty(v_a.shape[0])
    for i in range(v_a.shape[0]):
        if formula == _SAME:
            out[i] = safe_same_direction(v_a[i], v_b[i], dyn_a[i], dyn_b[i])
        elif formula == _OPPOSITE:
            out[i] = safe_opposite_direction(v_a[i], v_b[i], dyn_a[i], dyn_b[i])
        else:
            out[i] = safe_lateral(v_a[i], v_b[i], dyn_a[i], dyn_b[i])
    return out


def _broadcast_pairs(formula: int, v_a: np.ndarray, v_b: np.ndarray, dyn_a: RssDynamics,
                     dyn_b: RssDynamics) -> np.ndarray:
    """Broadcast both speeds and every dynamics field to one shape, run `_pair_rows` over the
    flattened elements and return that shape (a numpy scalar for scalar inputs)."""
    va, vb = np.asarray(v_a, dtype=np.float64), np.asarray(v_b, dtype=np.float64)
    cols_a = [np.asarray(getattr(dyn_a, f), dtype=np.float64) for f in DYN_FIELDS]
    cols_b = [np.asarray(getattr(dyn_b, f), dtype=np.float64) for f in DYN_FIELDS]
    shape = np.broadcast_shapes(va.shape, vb.shape, *(c.shape for c in cols_a + cols_b))

    def flat(x: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(np.broadcast_to(x, shape)).reshape(-1)

    mat_a = np.stack([flat(c) for c in cols_a], axis=1)
    mat_b = np.stack([flat(c) for c in cols_b], axis=1)
    return _pair_rows(formula, flat(va), flat(vb), mat_a, mat_b).reshape(shape)[()]


def safe_longitudinal_distance_same_direction(
    v_front_mps: np.ndarray,
    v_rear_mps: np.ndarray,
    dyn_front: RssDynamics,
    dyn_rear: RssDynamics,
) -> np.ndarray:
    """`safe_same_direction` [m] over broadcast inputs: v_front_mps the front vehicle's
    (minimal) speed, v_rear_mps the rear vehicle's (maximal) speed, both >= 0 [m/s]; dynamics
    fields may be arrays. Returns the broadcast shape."""
    return _broadcast_pairs(_SAME, v_front_mps, v_rear_mps, dyn_front, dyn_rear)


def safe_longitudinal_distance_opposite_direction(
    v_correct_mps: np.ndarray,
    v_other_mps: np.ndarray,
    dyn_correct: RssDynamics,
    dyn_other: RssDynamics,
) -> np.ndarray:
    """`safe_opposite_direction` [m] over broadcast inputs: v_correct_mps the speed of the
    vehicle in its correct lane, v_other_mps the other's, both >= 0 [m/s] towards each other."""
    return _broadcast_pairs(_OPPOSITE, v_correct_mps, v_other_mps, dyn_correct, dyn_other)


def safe_lateral_distance(
    v_lat_left_mps: np.ndarray,
    v_lat_right_mps: np.ndarray,
    dyn_left: RssDynamics,
    dyn_right: RssDynamics,
) -> np.ndarray:
    """`safe_lateral` [m] over broadcast inputs: lateral speeds positive to the RIGHT [m/s],
    v_lat_left_mps the left vehicle's (maximal), v_lat_right_mps the right one's (minimal)."""
    return _broadcast_pairs(_LATERAL, v_lat_left_mps, v_lat_right_mps, dyn_left, dyn_right)
