"""Scalar RSS kernels (numba): the formulas, the per-object verdict and the history-dependent
response, written once as ad-rss-lib writes them (one object at a time) and looped over rows.

`formulas.py` is the vectorised numpy statement of the same safe distances (the public API and
the reference the kernels are tested against); these kernels are what `check` and the audit's
batched replay run, so one call over M objects (or over all object-steps of a log) costs one
numba dispatch instead of hundreds of tiny numpy operations.

Dynamics travel as float64 vectors in `DYN_FIELDS` order (decelerations positive), one (10,)
vector for the ego and an (M, 10) matrix for the objects. Comparisons follow ad-physics: values
closer than the precision (1 mm, 1 mm/s, 1 ms, 1e-4 m/s^2) are equal.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sffaudit.rss.dynamics import _FIELDS as DYN_FIELDS

ACC, BMAX, BMIN, BCOR, LAT_ACC, LAT_BMIN, MU, T_RESP, VMAX, MIN_LON = range(10)
assert DYN_FIELDS[BMIN] == "alpha_lon_brake_min" and DYN_FIELDS[MIN_LON].startswith("min_lon")

EPS_M, EPS_MPS, EPS_S, EPS_MPS2 = 1e-3, 1e-3, 1e-3, 1e-4
INF = math.inf

# constellation codes (constellation.py) and verdict codes (check.py), repeated as literals
# because numba kernels cannot read module tuples of another module cheaply
_SAME, _OPP = 1, 2
_INT_EGO_PRIO, _INT_OBJ_PRIO, _INT_SAME_PRIO = 3, 4, 5
_LON_IN_FRONT, _LON_OVERLAP_FRONT = 0, 1
_LAT_AT_LEFT, _LAT_OVERLAP_LEFT, _LAT_OVERLAP, _LAT_OVERLAP_RIGHT, _LAT_AT_RIGHT = 0, 1, 2, 3, 4
_R_NONE, _R_BMC, _R_BM = 0, 1, 2
_EV_NONE, _EV_OPP_CORRECT, _EV_OPP, _EV_SAME_FRONT, _EV_SAME_BEHIND = 0, 1, 2, 3, 4
_EV_I_EGO_STOPS, _EV_I_OTHER_STOPS, _EV_I_EGO_FRONT, _EV_I_OTHER_FRONT, _EV_I_OVERLAP = (
    6,
    7,
    8,
    9,
    10,
)
_I_ABLE, _I_SAFE_LON, _I_NO_OVERLAP = 0, 1, 2

_jit = njit(cache=True, error_model="numpy")


# ------------------------------------------------------------------ ad-physics comparisons
@_jit
def eq(a: float, b: float, eps: float) -> bool:
    return a == b or abs(a - b) < eps


@_jit
def gt(a: float, b: float, eps: float) -> bool:
    return a > b and not eq(a, b, eps)


@_jit
def tmax(a: float, b: float, eps: float) -> float:
    return b if gt(b, a, eps) else a


@_jit
def tmin(a: float, b: float, eps: float) -> float:
    return b if gt(a, b, eps) else a


# ------------------------------------------------------------------ safe distances
@_jit
def accelerated_limited_movement(v: float, v_cap: float, a: float, t: float):
    """(speed [m/s], distance [m]) after `t` s at `a`, speed clamped at 0 and capped."""
    v_end = tmax(0.0, v + a * t, EPS_MPS)
    v_end = tmin(tmax(v_cap, v, EPS_MPS), v_end, EPS_MPS)
    t_acc = (v_end - v) / a if a != 0.0 else 0.0
    return v_end, v * t + 0.5 * a * t_acc * t_acc + (v_end - v) * (t - t_acc)


@_jit
def braking_pattern_distance(v: float, dyn: np.ndarray, brake: float) -> float:
    """Response time at accel_max (speed capped), then braking at `brake` > 0 to a stop [m]."""
    v_end, d = accelerated_limited_movement(v, dyn[VMAX], dyn[ACC], dyn[T_RESP])
    return d + v_end * v_end / (2.0 * brake)


@_jit
def safe_same_direction(v_front: float, v_rear: float, front: np.ndarray, rear: np.ndarray):
    d_rear = braking_pattern_distance(v_rear, rear, rear[BMIN])
    d_front = v_front * v_front / (2.0 * front[BMAX])
    return tmax(d_rear - d_front, 0.0, EPS_M) + rear[MIN_LON]


@_jit
def safe_opposite_direction(v_correct: float, v_other: float, dc: np.ndarray, do: np.ndarray):
    d_c = braking_pattern_distance(v_correct, dc, dc[BCOR])
    d_o = braking_pattern_distance(v_other, do, do[BMIN])
    return d_c + d_o + tmax(dc[MIN_LON], do[MIN_LON], EPS_M)


@_jit
def _lat_offset(v: float, accel: float, brake: float, t: float) -> float:
    v_end = v + accel * t
    d = v * t + 0.5 * accel * t * t
    if (math.copysign(1.0, v_end) < 0.0) != (math.copysign(1.0, brake) < 0.0):
        d += v_end * v_end / (2.0 * -brake)
    return d


@_jit
def safe_lateral(v_left: float, v_right: float, left: np.ndarray, right: np.ndarray) -> float:
    d_l = _lat_offset(v_left, left[LAT_ACC], -left[LAT_BMIN], left[T_RESP])
    d_r = _lat_offset(v_right, -right[LAT_ACC], right[LAT_BMIN], right[T_RESP])
    return tmax(d_l - d_r + 0.5 * (left[MU] + right[MU]), 0.0, EPS_M)


@_jit
def stop_before_intersection(v: float, dyn: np.ndarray) -> float:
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


# ------------------------------------------------------------------ verdict of one object
@_jit
def _lateral_row(lat_pos, lat_d, e_lat_min, e_lat_max, o_lat_min, o_lat_max, ego, other, out, i):
    """Left/right safe and current lateral distances and safe flags (columns 4..9 of out)."""
    at_left = lat_pos == _LAT_AT_LEFT  # ego left of the object: its right side faces it
    at_right = lat_pos == _LAT_AT_RIGHT
    dist_safe = False
    l_safe_m, l_cur_m, r_safe_m, r_cur_m = 0.0, 0.0, 0.0, 0.0
    if at_left:
        r_safe_m = safe_lateral(e_lat_max, o_lat_min, ego, other)
        r_cur_m, l_safe_m, l_cur_m = lat_d, INF, INF
        dist_safe = gt(lat_d, r_safe_m, EPS_M)
    elif at_right:
        l_safe_m = safe_lateral(o_lat_max, e_lat_min, other, ego)
        l_cur_m, r_safe_m, r_cur_m = lat_d, INF, INF
        dist_safe = gt(lat_d, l_safe_m, EPS_M)
    left_free = at_left or lat_pos == _LAT_OVERLAP_LEFT
    right_free = at_right or lat_pos == _LAT_OVERLAP_RIGHT
    out[i, 4], out[i, 5], out[i, 6], out[i, 7] = l_safe_m, l_cur_m, r_safe_m, r_cur_m
    return dist_safe or left_free, dist_safe or (not left_free and right_free)


@_jit
def _intersection_row(typ, lon_pos, lon_d, e_lon_min, e_lon_max, o_lon_min, o_lon_max,
                      e_enter, e_leave, o_enter, o_leave, ego, other):
    """(safe, safe_m, current_m, evaluator, intersection state) of one intersection object."""
    ego_stop_m = stop_before_intersection(e_lon_max, ego)
    ego_stops = typ != _INT_EGO_PRIO and gt(e_enter, ego_stop_m, EPS_M)
    if ego_stops:
        return True, ego_stop_m, e_enter, _EV_I_EGO_STOPS, _I_ABLE
    other_stop_m = stop_before_intersection(o_lon_max, other)
    if typ != _INT_OBJ_PRIO and gt(o_enter, other_stop_m, EPS_M):
        return True, other_stop_m, o_enter, _EV_I_OTHER_STOPS, _I_ABLE
    ego_front = lon_pos == _LON_IN_FRONT
    if ego_front:
        lon_safe_m = safe_same_direction(e_lon_min, o_lon_max, ego, other)
    else:
        lon_safe_m = safe_same_direction(o_lon_min, e_lon_max, other, ego)
    if gt(lon_d, lon_safe_m, EPS_M):
        ev = _EV_I_EGO_FRONT if ego_front else _EV_I_OTHER_FRONT
        return True, lon_safe_m, lon_d, ev, _I_SAFE_LON
    # ad-rss uses the EGO's max_speed_on_acceleration for the other vehicle too
    cap = ego[VMAX]
    t_reach_ego = time_to_cover(e_lon_max, cap, ego[T_RESP], ego[ACC], -ego[BMIN], e_enter)
    t_reach_other = time_to_cover(o_lon_max, cap, other[T_RESP], other[ACC], -other[BMIN],
                                  o_enter)
    t_leave_ego = time_to_cover(e_lon_min, cap, ego[T_RESP], -ego[BMAX], -ego[BMAX], e_leave)
    t_leave_other = time_to_cover(o_lon_min, cap, other[T_RESP], -other[BMAX], -other[BMAX],
                                  o_leave)
    no_overlap = (
        gt(t_reach_ego, t_leave_other, EPS_S)
        or gt(t_reach_other, t_leave_ego, EPS_S)
        or (math.isinf(t_reach_ego) and math.isinf(t_reach_other))
    )
    return no_overlap, 0.0, 0.0, _EV_I_OVERLAP, _I_NO_OVERLAP


# columns of the float output of `verdict_rows`
(V_LON_SAFE_M, V_LON_CUR_M, _unused2, _unused3, V_LAT_L_SAFE_M, V_LAT_L_CUR_M, V_LAT_R_SAFE_M,
 V_LAT_R_CUR_M) = range(8)
# columns of the int8 output
(C_LON_SAFE, C_LON_RESP, C_LON_EV, C_LAT_L_SAFE, C_LAT_L_RESP, C_LAT_R_SAFE, C_LAT_R_RESP,
 C_DANGER, C_I_STATE) = range(9)


@_jit
def verdict_rows(typ, lon_pos, lon_d, lat_pos, lat_d, e_lon_min, e_lon_max, e_lat_min,
                 e_lat_max, o_lon_min, o_lon_max, o_lat_min, o_lat_max, ego_correct, e_enter,
                 e_leave, o_enter, o_leave, ego, other):
    """History-independent verdict of every row (ad-rss RssSituationChecking before the
    response resolution). All inputs (M,), ego (10,), other (M, 10). Returns float (M, 8)
    distances [m] (V_* columns, inf where a side is not evaluated) and int8 (M, 9) flags and
    codes (C_* columns; responses before the history is applied, intersection response none)."""
    m = typ.shape[0]
    fo = np.empty((m, 8))
    co = np.zeros((m, 9), dtype=np.int8)
    for i in range(m):
        t = typ[i]
        oth = other[i]
        nonint = t in (_SAME, _OPP)
        inter = t >= _INT_EGO_PRIO
        fo[i, 2], fo[i, 3] = 0.0, 0.0
        if not (nonint or inter):  # not relevant: safe on every side
            fo[i, 0], fo[i, 1] = INF, INF
            fo[i, 4], fo[i, 5], fo[i, 6], fo[i, 7] = INF, INF, INF, INF
            co[i, C_LON_SAFE], co[i, C_LAT_L_SAFE], co[i, C_LAT_R_SAFE] = 1, 1, 1
            continue
        if inter:
            safe, s_m, c_m, ev, st = _intersection_row(
                t, lon_pos[i], lon_d[i], e_lon_min[i], e_lon_max[i], o_lon_min[i],
                o_lon_max[i], e_enter[i], e_leave[i], o_enter[i], o_leave[i], ego, oth)
            fo[i, 0], fo[i, 1] = s_m, c_m
            fo[i, 4], fo[i, 5], fo[i, 6], fo[i, 7] = 0.0, 0.0, 0.0, 0.0
            co[i, C_LON_SAFE], co[i, C_LON_EV], co[i, C_I_STATE] = safe, ev, st
            co[i, C_DANGER] = not safe  # laterally always unsafe (overlapping)
            continue
        if t == _SAME:
            if lon_pos[i] == _LON_IN_FRONT or lon_pos[i] == _LON_OVERLAP_FRONT:
                s_m = safe_same_direction(e_lon_min[i], o_lon_max[i], ego, oth)
                resp, ev = _R_NONE, _EV_SAME_FRONT
            else:
                s_m = safe_same_direction(o_lon_min[i], e_lon_max[i], oth, ego)
                resp, ev = _R_BM, _EV_SAME_BEHIND
        elif ego_correct[i]:
            s_m = safe_opposite_direction(e_lon_max[i], o_lon_max[i], ego, oth)
            resp, ev = _R_BMC, _EV_OPP_CORRECT
        else:
            s_m = safe_opposite_direction(o_lon_max[i], e_lon_max[i], oth, ego)
            resp, ev = _R_BM, _EV_OPP
        lon_safe = gt(lon_d[i], s_m, EPS_M)
        fo[i, 0], fo[i, 1] = s_m, lon_d[i]
        l_safe, r_safe = _lateral_row(lat_pos[i], lat_d[i], e_lat_min[i], e_lat_max[i],
                                      o_lat_min[i], o_lat_max[i], ego, oth, fo, i)
        co[i, C_LON_SAFE], co[i, C_LON_EV] = lon_safe, ev
        co[i, C_LON_RESP] = _R_NONE if lon_safe else resp
        co[i, C_LAT_L_SAFE], co[i, C_LAT_R_SAFE] = l_safe, r_safe
        co[i, C_LAT_L_RESP] = 0 if l_safe else 1
        co[i, C_LAT_R_RESP] = 0 if r_safe else 1
        co[i, C_DANGER] = (not lon_safe) and not (l_safe and r_safe)
    return fo, co


# ------------------------------------------------------------------ history-dependent response
@_jit
def resolve_row(co, i, typ, lon_pos, lat_pos, prev_known, prev_lon, prev_lat, prev_int):
    """Apply the last state before the danger threshold to row i of `co` (in place) and return
    what to remember: (rem_lon, rem_lat, intersection state; -1 unknown).

    Non-intersection: if the object was laterally safe then, its lateral move made it
    dangerous, so no longitudinal response; if longitudinally safe, no lateral response; an
    object that appears already dangerous in the same lane (lateral overlap) counts as
    longitudinally safe before. Intersection: the response follows the last safe state."""
    t = typ
    lon_safe = co[i, C_LON_SAFE] != 0
    if t in (_SAME, _OPP):
        lat_safe = co[i, C_LAT_L_SAFE] != 0 and co[i, C_LAT_R_SAFE] != 0
        if co[i, C_DANGER]:
            overlap = lat_pos in (_LAT_OVERLAP_LEFT, _LAT_OVERLAP, _LAT_OVERLAP_RIGHT)
            rem_lon = prev_lon if prev_known else (t == _SAME and overlap)
            rem_lat = prev_known and prev_lat
        else:
            rem_lon, rem_lat = lon_safe, lat_safe
        if rem_lat and not rem_lon:
            co[i, C_LON_RESP] = _R_NONE
        if rem_lon and not rem_lat:
            co[i, C_LAT_L_RESP], co[i, C_LAT_R_RESP] = 0, 0
        return rem_lon, rem_lat, prev_int
    if t >= _INT_EGO_PRIO:
        if lon_safe:
            co[i, C_LON_RESP] = _R_NONE
            return False, False, co[i, C_I_STATE]
        # safe before thanks to our priority / our lead: no braking needed
        keep_going = (prev_int == _I_ABLE and t == _INT_EGO_PRIO) or (
            prev_int == _I_SAFE_LON and lon_pos == _LON_IN_FRONT
        )
        co[i, C_LON_RESP] = _R_NONE if keep_going else _R_BM
        return False, False, prev_int
    return False, False, prev_int


@_jit
def resolve_rows(co, typ, lon_pos, lat_pos, prev_known, prev_lon, prev_lat, prev_int):
    """`resolve_row` over all rows of one check; returns rem_lon, rem_lat, state (M,)."""
    m = typ.shape[0]
    rem_lon = np.zeros(m, dtype=np.bool_)
    rem_lat = np.zeros(m, dtype=np.bool_)
    state = np.full(m, -1, dtype=np.int8)
    for i in range(m):
        a, b, s = resolve_row(co, i, typ[i], lon_pos[i], lat_pos[i], prev_known[i],
                              prev_lon[i], prev_lat[i], prev_int[i])
        rem_lon[i], rem_lat[i], state[i] = a, b, s
    return rem_lon, rem_lat, state


@_jit
def resolve_sequence(co, typ, lon_pos, lat_pos, prev_row):
    """History over a whole log: rows of many steps, `prev_row[i]` the row of the same object
    at the previous step (-1 none), every prev_row[i] < i. In place on `co`."""
    m = typ.shape[0]
    rem_lon = np.zeros(m, dtype=np.bool_)
    rem_lat = np.zeros(m, dtype=np.bool_)
    state = np.full(m, -1, dtype=np.int8)
    for i in range(m):
        p = prev_row[i]
        known, p_lon, p_lat, p_int = False, False, False, -1
        if p >= 0 and typ[p] == typ[i]:
            if typ[i] <= _OPP:
                known, p_lon, p_lat = True, rem_lon[p], rem_lat[p]
            else:
                p_int = state[p]
        a, b, s = resolve_row(co, i, typ[i], lon_pos[i], lat_pos[i], known, p_lon, p_lat, p_int)
        rem_lon[i], rem_lat[i], state[i] = a, b, s
    return rem_lon, rem_lat, state
