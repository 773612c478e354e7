"""The numba kernels of the lane-based RSS world model (`world`): the relations of every
(step, object) row in its step's frame, then the rows whose path crosses the frame ahead of both
turned into intersection rows with their priority. Inputs and outputs travel as the named tuples
below; `world.constellation_batch` builds them and turns the result into `Constellations`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from sffaudit.log import LightState
from sffaudit.rss.constellation import (
    INTERSECTION_EGO_PRIORITY,
    INTERSECTION_OBJECT_PRIORITY,
    INTERSECTION_SAME_PRIORITY,
    LAT_OVERLAP,
    NOT_RELEVANT,
    OPPOSITE_DIRECTION,
    SAME_DIRECTION,
    relative_position,
)

SAME_MAX_RAD = np.pi / 4  # heading within this of the frame's: same direction
OPPOSITE_MIN_RAD = 3 * np.pi / 4  # heading beyond this: opposite direction
_GREEN = int(LightState.GREEN)


class RowFrame(NamedTuple):
    """R object rows in their step's frame, all (R,): step (row into the ego arrays), s, d [m]
    frame coordinates (d positive left), h [rad] frame heading there, x, y [m], yaw [rad], v
    [m/s], length, width [m], lane (-1 unknown)."""

    step: np.ndarray
    s: np.ndarray
    d: np.ndarray
    h: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    length: np.ndarray
    width: np.ndarray
    lane: np.ndarray


class EgoFrame(NamedTuple):
    """The ego at T steps in its frame, all (T,): s, d [m], h [rad], x, y [m], yaw [rad], v
    [m/s], length, width [m], lane, left_ext [m] the frame's left extent (its leftmost
    same-direction lane edge)."""

    s: np.ndarray
    d: np.ndarray
    h: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    length: np.ndarray
    width: np.ndarray
    lane: np.ndarray
    left_ext: np.ndarray


class Relations(NamedTuple):
    """Per-row results of `classify` (R,), completed in place by `mark_intersections`: typ,
    lon_pos, lat_pos codes, lon_gap, lat_gap [m], ego_lon, ego_lat, o_lon, o_lat speeds
    [m/s], ego_ok, o_ok (in the correct lane), cand (an intersection candidate), e_enter,
    e_leave, o_enter, o_leave [m] distances to the conflict area."""

    typ: np.ndarray
    lon_pos: np.ndarray
    lon_gap: np.ndarray
    lat_pos: np.ndarray
    lat_gap: np.ndarray
    ego_lon: np.ndarray
    ego_lat: np.ndarray
    o_lon: np.ndarray
    o_lat: np.ndarray
    ego_ok: np.ndarray
    o_ok: np.ndarray
    cand: np.ndarray
    e_enter: np.ndarray
    e_leave: np.ndarray
    o_enter: np.ndarray
    o_leave: np.ndarray


class Crossings(NamedTuple):
    """Candidate rows whose path crosses the ego's frame, all (Q,): rows (row indices), s_ce
    [m] the crossing on the ego frame, s_co [m] on the object's path, s_self [m] the object's
    own position on that path."""

    rows: np.ndarray
    s_ce: np.ndarray
    s_co: np.ndarray
    s_self: np.ndarray


class MapLights(NamedTuple):
    """Road map and light tables for intersection priority: lane_width (L,) [m], in_junction
    (L,) bool, sig_state (T, S) int8 light state per step and signal (0 x 0 without lights),
    stop_start (L+1,) / stop_of_lane / stop_signal: the stop lines of each lane and their
    signal ids (`WorldCache`)."""

    lane_width: np.ndarray
    in_junction: np.ndarray
    sig_state: np.ndarray
    stop_start: np.ndarray
    stop_of_lane: np.ndarray
    stop_signal: np.ndarray


@njit(cache=True)
def _wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


@njit(cache=True)
def classify(r: RowFrame, e: EgoFrame, corridor_m: float, range_m: float, lon_code: np.ndarray,
              lat_code: np.ndarray) -> Relations:
    """Same/opposite/candidate classification and lane-frame relations of every row (no
    intersections yet: e_enter, o_enter 0, e_leave, o_leave 1000 m)."""
    step, s, d, h, x, y, yaw, v = r.step, r.s, r.d, r.h, r.x, r.y, r.yaw, r.v
    length, width, lane = r.length, r.width, r.lane
    e_s, e_d, e_h, e_x, e_y, e_yaw, e_v = e.s, e.d, e.h, e.x, e.y, e.yaw, e.v
    e_len, e_wid, left_ext = e.length, e.width, e.left_ext
    n = s.shape[0]
    typ = np.zeros(n, np.int8)
    lon_pos, lat_pos = np.empty(n, np.int8), np.empty(n, np.int8)
    lon_gap, lat_gap = np.empty(n), np.empty(n)
    ego_lon, ego_lat, o_lon, o_lat = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    ego_ok, o_ok, cand = np.empty(n, np.bool_), np.empty(n, np.bool_), np.zeros(n, np.bool_)
    for i in range(n):
        k = step[i]
        dpe = _wrap(e_yaw[k] - e_h[k])
        dpo = _wrap(yaw[i] - h[i])
        ce, se, co, so = abs(np.cos(dpe)), abs(np.sin(dpe)), abs(np.cos(dpo)), abs(np.sin(dpo))
        e_lon_ext = 0.5 * e_len[k] * ce + 0.5 * e_wid[k] * se
        e_lat_ext = 0.5 * e_len[k] * se + 0.5 * e_wid[k] * ce
        o_lon_ext = 0.5 * length[i] * co + 0.5 * width[i] * so
        o_lat_ext = 0.5 * length[i] * so + 0.5 * width[i] * co
        near = np.hypot(x[i] - e_x[k], y[i] - e_y[k]) <= range_m
        in_corr = near and abs(d[i] - e_d[k]) <= corridor_m
        absd = abs(dpo)
        same = in_corr and absd <= SAME_MAX_RAD
        opp = in_corr and absd >= OPPOSITE_MIN_RAD
        cand[i] = near and not same and not opp and lane[i] >= 0
        typ[i] = SAME_DIRECTION if same else (OPPOSITE_DIRECTION if opp else NOT_RELEVANT)
        c, g = relative_position(e_s[k] - e_lon_ext, e_s[k] + e_lon_ext, s[i] - o_lon_ext,
                         s[i] + o_lon_ext)
        lon_pos[i], lon_gap[i] = lon_code[c], g
        ye, yo = -e_d[k], -d[i]  # right-positive
        c, g = relative_position(ye - e_lat_ext, ye + e_lat_ext, yo - o_lat_ext, yo + o_lat_ext)
        lat_pos[i], lat_gap[i] = lat_code[c], g
        ego_ok[i] = e_d[k] <= left_ext[k]
        o_ok[i] = d[i] > left_ext[k] if opp else True
        lon_v = v[i] * np.cos(dpo)
        o_lon[i] = max(-lon_v, 0.0) if opp else max(lon_v, 0.0)
        o_lat[i] = -v[i] * np.sin(dpo)
        ego_lon[i] = max(e_v[k] * np.cos(dpe), 0.0)
        ego_lat[i] = -e_v[k] * np.sin(dpe)
    return Relations(typ, lon_pos, lon_gap, lat_pos, lat_gap, ego_lon, ego_lat, o_lon, o_lat,
                     ego_ok, o_ok, cand, np.zeros(n), np.full(n, 1000.0), np.zeros(n),
                     np.full(n, 1000.0))


@njit(cache=True)
def _green(lane, step, sig_state, stop_start, stop_of_lane, stop_signal):
    """A stop line on `lane` shows green at `step`."""
    for q in range(stop_start[lane], stop_start[lane + 1]):
        g = stop_signal[stop_of_lane[q]]
        if g >= 0 and sig_state[step, g] == _GREEN:
            return True
    return False


@njit(cache=True)
def mark_intersections(cr: Crossings, r: RowFrame, e: EgoFrame, ml: MapLights, out: Relations,
                   lon_code: np.ndarray) -> None:
    """Turn candidate rows whose path crosses the frame ahead of both into intersection rows
    (in place in `out`)."""
    rows, s_ce, s_co, s_self = cr.rows, cr.s_ce, cr.s_co, cr.s_self
    step, lane, length, v = r.step, r.lane, r.length, r.v
    e_s, e_len, e_lane = e.s, e.length, e.lane
    lane_width, in_junction, sig_state = ml.lane_width, ml.in_junction, ml.sig_state
    stop_start, stop_of_lane, stop_signal = ml.stop_start, ml.stop_of_lane, ml.stop_signal
    typ, lon_pos, lon_gap = out.typ, out.lon_pos, out.lon_gap
    lat_pos, lat_gap = out.lat_pos, out.lat_gap
    ego_lat, o_lon, o_lat, ego_ok, o_ok = out.ego_lat, out.o_lon, out.o_lat, out.ego_ok, out.o_ok
    e_enter, e_leave, o_enter, o_leave = out.e_enter, out.e_leave, out.o_enter, out.o_leave
    for q in range(rows.shape[0]):
        i, k = rows[q], step[rows[q]]
        el = e_lane[k]
        w_other, w_ego = lane_width[lane[i]], lane_width[el]
        e_raw = s_ce[q] - 0.5 * w_other - (e_s[k] + 0.5 * e_len[k])
        o_raw = s_co[q] - 0.5 * w_ego - (s_self[q] + 0.5 * length[i])
        e_lv = s_ce[q] + 0.5 * w_other - (e_s[k] - 0.5 * e_len[k])
        o_lv = s_co[q] + 0.5 * w_ego - (s_self[q] - 0.5 * length[i])
        if not (e_lv > 0.0 and o_lv > 0.0):
            continue
        ego_j, obj_j = in_junction[el], in_junction[lane[i]]
        g_e, g_o = False, False
        if sig_state.shape[0] > 0:
            g_e = _green(el, k, sig_state, stop_start, stop_of_lane, stop_signal)
            g_o = _green(lane[i], k, sig_state, stop_start, stop_of_lane, stop_signal)
        if (ego_j and not obj_j) or (ego_j == obj_j and g_e and not g_o):
            typ[i] = INTERSECTION_EGO_PRIORITY
        elif (obj_j and not ego_j) or (ego_j == obj_j and g_o and not g_e):
            typ[i] = INTERSECTION_OBJECT_PRIORITY
        else:
            typ[i] = INTERSECTION_SAME_PRIORITY
        c, g = relative_position(o_raw, o_raw + length[i], e_raw, e_raw + e_len[k])
        lon_pos[i], lon_gap[i] = lon_code[c], g
        lat_pos[i], lat_gap[i] = LAT_OVERLAP, 0.0
        e_enter[i], e_leave[i] = max(e_raw, 0.0), max(e_lv, 0.0)
        o_enter[i], o_leave[i] = max(o_raw, 0.0), max(o_lv, 0.0)
        o_lon[i], o_lat[i], ego_lat[i] = v[i], 0.0, 0.0
        ego_ok[i], o_ok[i] = True, True
