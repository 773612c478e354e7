"""Per-object RSS verdicts and the history-dependent response (numba), written as ad-rss-lib
writes them (one object at a time) and looped over rows: one call over M objects, or over all
object-steps of a log, costs one numba dispatch. `check` runs them for one step, the audit's
batched replay for a whole log; the safe distances they use are `formulas`'.

Per-object inputs travel as `VerdictInputs`, dynamics as float64 vectors in
`dynamics.DYN_FIELDS` order: one (10,) vector for the ego and an (M, 10) matrix for the objects.
Codes are `constellation`'s (types, relative positions) and `result`'s (responses, evaluators,
intersection states).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from sffaudit.rss.constellation import (
    INTERSECTION_EGO_PRIORITY,
    INTERSECTION_OBJECT_PRIORITY,
    LAT_AT_LEFT,
    LAT_AT_RIGHT,
    LAT_OVERLAP,
    LAT_OVERLAP_LEFT,
    LAT_OVERLAP_RIGHT,
    LON_IN_FRONT,
    LON_OVERLAP_FRONT,
    OPPOSITE_DIRECTION,
    SAME_DIRECTION,
)
from sffaudit.rss.dynamics import ACC, BMAX, BMIN, T_RESP, VMAX
from sffaudit.rss.formulas import (
    EPS_M,
    EPS_S,
    INF,
    gt,
    safe_lateral,
    safe_opposite_direction,
    safe_same_direction,
    stop_before_intersection,
    time_to_cover,
)
from sffaudit.rss.result import (
    EV_INT_EGO_FRONT,
    EV_INT_EGO_STOPS,
    EV_INT_OTHER_FRONT,
    EV_INT_OTHER_STOPS,
    EV_INT_OVERLAP,
    EV_OPP,
    EV_OPP_EGO_CORRECT,
    EV_SAME_EGO_FRONT,
    EV_SAME_OTHER_FRONT,
    INT_NO_TIME_OVERLAP,
    INT_NON_PRIO_ABLE_TO_BRAKE,
    INT_SAFE_LON_DISTANCE,
    LAT_BRAKE_MIN,
    LAT_NONE,
    LON_BRAKE_MIN,
    LON_BRAKE_MIN_CORRECT,
    LON_NONE,
)

_jit = njit(cache=True, error_model="numpy")


class VerdictInputs(NamedTuple):
    """The columns of M constellations that `verdict_rows` reads, all (M,) (`Constellations`
    fields): typ, lon_pos, lat_pos (int8 codes), lon_d, lat_d current distances [m]; ego and
    other longitudinal / lateral speed ranges [m/s] (e_lon_min ... o_lat_max); ego_correct
    (bool, the ego in its correct lane); e_enter, e_leave, o_enter, o_leave [m] distances to
    enter / leave the intersection's conflict area."""

    typ: np.ndarray
    lon_pos: np.ndarray
    lon_d: np.ndarray
    lat_pos: np.ndarray
    lat_d: np.ndarray
    e_lon_min: np.ndarray
    e_lon_max: np.ndarray
    e_lat_min: np.ndarray
    e_lat_max: np.ndarray
    o_lon_min: np.ndarray
    o_lon_max: np.ndarray
    o_lat_min: np.ndarray
    o_lat_max: np.ndarray
    ego_correct: np.ndarray
    e_enter: np.ndarray
    e_leave: np.ndarray
    o_enter: np.ndarray
    o_leave: np.ndarray


# ------------------------------------------------------------------ verdict of one object
@_jit
def _lateral_row(r: VerdictInputs, i: int, ego: np.ndarray, other: np.ndarray, out: np.ndarray):
    """(left safe, right safe) of row i; its left/right safe and current lateral distances [m]
    into columns 4..7 of out."""
    lat_pos, lat_d = r.lat_pos[i], r.lat_d[i]
    e_lat_min, e_lat_max = r.e_lat_min[i], r.e_lat_max[i]
    o_lat_min, o_lat_max = r.o_lat_min[i], r.o_lat_max[i]
    at_left = lat_pos == LAT_AT_LEFT  # ego left of the object: its right side faces it
    at_right = lat_pos == LAT_AT_RIGHT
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
    left_free = at_left or lat_pos == LAT_OVERLAP_LEFT
    right_free = at_right or lat_pos == LAT_OVERLAP_RIGHT
    out[i, 4], out[i, 5], out[i, 6], out[i, 7] = l_safe_m, l_cur_m, r_safe_m, r_cur_m
    return dist_safe or left_free, dist_safe or (not left_free and right_free)


@_jit
def _intersection_row(r: VerdictInputs, i: int, ego: np.ndarray, other: np.ndarray):
    """(safe, safe_m [m], current_m [m], evaluator, intersection state) of intersection row i."""
    typ, lon_pos, lon_d = r.typ[i], r.lon_pos[i], r.lon_d[i]
    e_lon_min, e_lon_max = r.e_lon_min[i], r.e_lon_max[i]
    o_lon_min, o_lon_max = r.o_lon_min[i], r.o_lon_max[i]
    e_enter, e_leave, o_enter, o_leave = r.e_enter[i], r.e_leave[i], r.o_enter[i], r.o_leave[i]
    ego_stop_m = stop_before_intersection(e_lon_max, ego)
    ego_stops = typ != INTERSECTION_EGO_PRIORITY and gt(e_enter, ego_stop_m, EPS_M)
    if ego_stops:
        return True, ego_stop_m, e_enter, EV_INT_EGO_STOPS, INT_NON_PRIO_ABLE_TO_BRAKE
    other_stop_m = stop_before_intersection(o_lon_max, other)
    if typ != INTERSECTION_OBJECT_PRIORITY and gt(o_enter, other_stop_m, EPS_M):
        return True, other_stop_m, o_enter, EV_INT_OTHER_STOPS, INT_NON_PRIO_ABLE_TO_BRAKE
    ego_front = lon_pos == LON_IN_FRONT
    if ego_front:
        lon_safe_m = safe_same_direction(e_lon_min, o_lon_max, ego, other)
    else:
        lon_safe_m = safe_same_direction(o_lon_min, e_lon_max, other, ego)
    if gt(lon_d, lon_safe_m, EPS_M):
        ev = EV_INT_EGO_FRONT if ego_front else EV_INT_OTHER_FRONT
        return True, lon_safe_m, lon_d, ev, INT_SAFE_LON_DISTANCE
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
    return no_overlap, 0.0, 0.0, EV_INT_OVERLAP, INT_NO_TIME_OVERLAP


# columns of the float output of `verdict_rows`
(V_LON_SAFE_M, V_LON_CUR_M, _unused2, _unused3, V_LAT_L_SAFE_M, V_LAT_L_CUR_M, V_LAT_R_SAFE_M,
 V_LAT_R_CUR_M) = range(8)
# columns of the int8 output
(C_LON_SAFE, C_LON_RESP, C_LON_EV, C_LAT_L_SAFE, C_LAT_L_RESP, C_LAT_R_SAFE, C_LAT_R_RESP,
 C_DANGER, C_I_STATE) = range(9)


@_jit
def verdict_rows(r: VerdictInputs, ego: np.ndarray, other: np.ndarray):
    """History-independent verdict of every row (ad-rss RssSituationChecking before the
    response resolution). r: (M,) columns; ego (10,), other (M, 10) dynamics in `DYN_FIELDS`
    order. Returns float (M, 8)
    distances [m] (V_* columns, inf where a side is not evaluated) and int8 (M, 9) flags and
    codes (C_* columns; responses before the history is applied, intersection response none)."""
    typ, lon_pos, lon_d = r.typ, r.lon_pos, r.lon_d
    e_lon_min, e_lon_max, o_lon_min, o_lon_max = r.e_lon_min, r.e_lon_max, r.o_lon_min, r.o_lon_max
    m = typ.shape[0]
    fo = np.empty((m, 8))
    co = np.zeros((m, 9), dtype=np.int8)
    for i in range(m):
        t = typ[i]
        oth = other[i]
        nonint = t in (SAME_DIRECTION, OPPOSITE_DIRECTION)
        inter = t >= INTERSECTION_EGO_PRIORITY
        fo[i, 2], fo[i, 3] = 0.0, 0.0
        if not (nonint or inter):  # not relevant: safe on every side
            fo[i, 0], fo[i, 1] = INF, INF
            fo[i, 4], fo[i, 5], fo[i, 6], fo[i, 7] = INF, INF, INF, INF
            co[i, C_LON_SAFE], co[i, C_LAT_L_SAFE], co[i, C_LAT_R_SAFE] = 1, 1, 1
            continue
        if inter:
            safe, s_m, c_m, ev, st = _intersection_row(r, i, ego, oth)
            fo[i, 0], fo[i, 1] = s_m, c_m
            fo[i, 4], fo[i, 5], fo[i, 6], fo[i, 7] = 0.0, 0.0, 0.0, 0.0
            co[i, C_LON_SAFE], co[i, C_LON_EV], co[i, C_I_STATE] = safe, ev, st
            co[i, C_DANGER] = not safe  # laterally always unsafe (overlapping)
            continue
        if t == SAME_DIRECTION:
            if lon_pos[i] == LON_IN_FRONT or lon_pos[i] == LON_OVERLAP_FRONT:
                s_m = safe_same_direction(e_lon_min[i], o_lon_max[i], ego, oth)
                resp, ev = LON_NONE, EV_SAME_EGO_FRONT
            else:
                s_m = safe_same_direction(o_lon_min[i], e_lon_max[i], oth, ego)
                resp, ev = LON_BRAKE_MIN, EV_SAME_OTHER_FRONT
        elif r.ego_correct[i]:
            s_m = safe_opposite_direction(e_lon_max[i], o_lon_max[i], ego, oth)
            resp, ev = LON_BRAKE_MIN_CORRECT, EV_OPP_EGO_CORRECT
        else:
            s_m = safe_opposite_direction(o_lon_max[i], e_lon_max[i], oth, ego)
            resp, ev = LON_BRAKE_MIN, EV_OPP
        lon_safe = gt(lon_d[i], s_m, EPS_M)
        fo[i, 0], fo[i, 1] = s_m, lon_d[i]
        l_safe, r_safe = _lateral_row(r, i, ego, oth, fo)
        co[i, C_LON_SAFE], co[i, C_LON_EV] = lon_safe, ev
        co[i, C_LON_RESP] = LON_NONE if lon_safe else resp
        co[i, C_LAT_L_SAFE], co[i, C_LAT_R_SAFE] = l_safe, r_safe
        co[i, C_LAT_L_RESP] = LAT_NONE if l_safe else LAT_BRAKE_MIN
        co[i, C_LAT_R_RESP] = LAT_NONE if r_safe else LAT_BRAKE_MIN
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
    if t in (SAME_DIRECTION, OPPOSITE_DIRECTION):
        lat_safe = co[i, C_LAT_L_SAFE] != 0 and co[i, C_LAT_R_SAFE] != 0
        if co[i, C_DANGER]:
            overlap = lat_pos in (LAT_OVERLAP_LEFT, LAT_OVERLAP, LAT_OVERLAP_RIGHT)
            rem_lon = prev_lon if prev_known else (t == SAME_DIRECTION and overlap)
            rem_lat = prev_known and prev_lat
        else:
            rem_lon, rem_lat = lon_safe, lat_safe
        if rem_lat and not rem_lon:
            co[i, C_LON_RESP] = LON_NONE
        if rem_lon and not rem_lat:
            co[i, C_LAT_L_RESP], co[i, C_LAT_R_RESP] = LAT_NONE, LAT_NONE
        return rem_lon, rem_lat, prev_int
    if t >= INTERSECTION_EGO_PRIORITY:
        if lon_safe:
            co[i, C_LON_RESP] = LON_NONE
            return False, False, co[i, C_I_STATE]
        # safe before thanks to our priority / our lead: no braking needed
        keep_going = (
            prev_int == INT_NON_PRIO_ABLE_TO_BRAKE and t == INTERSECTION_EGO_PRIORITY
        ) or (prev_int == INT_SAFE_LON_DISTANCE and lon_pos == LON_IN_FRONT)
        co[i, C_LON_RESP] = LON_NONE if keep_going else LON_BRAKE_MIN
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
            if typ[i] <= OPPOSITE_DIRECTION:
                known, p_lon, p_lat = True, rem_lon[p], rem_lat[p]
            else:
                p_int = state[p]
        a, b, s = resolve_row(co, i, typ[i], lon_pos[i], lat_pos[i], known, p_lon, p_lat, p_int)
        rem_lon[i], rem_lat[i], state[i] = a, b, s
    return rem_lon, rem_lat, state
