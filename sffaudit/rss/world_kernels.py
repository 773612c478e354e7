"""The numba kernels of the lane-based RSS world model (`world`): the relations of every
(step, object) row in its step's frame (`classify`), then every row whose lanes conflict with
the ego's lanes ahead turned into an intersection row with its priority (`mark_conflicts`).
Inputs and outputs travel as the named tuples below (and `frames.FrameLanes`,
`conflicts.ConflictKernel`); `world.constellation_batch` builds them and turns the result into
`Constellations`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from sffaudit.log import LightState
from sffaudit.rss.conflicts import ConflictKernel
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
from sffaudit.rss.frames import BLOCK_SEGMENTS, FrameLanes, LanePoints

SAME_MAX_RAD = np.pi / 4  # heading within this of the frame's: same direction
OPPOSITE_MIN_RAD = 3 * np.pi / 4  # heading beyond this: opposite direction
_GREEN = int(LightState.GREEN)


class RowFrame(NamedTuple):
    """R object rows in their step's frame, all (R,): step (row into the ego arrays), s, d [m]
    frame coordinates (d positive left), h [rad] frame heading there, x, y [m], yaw [rad], v
    [m/s], length, width [m], lane (-1 unknown), prev_lane (the lane driven before, -1
    unknown)."""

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
    prev_lane: np.ndarray


class EgoFrame(NamedTuple):
    """The ego at T steps in its frame, all (T,): s, d [m], h [rad], x, y [m], yaw [rad], v
    [m/s], length, width [m], lane, left_ext [m] the frame's left extent (its leftmost
    same-direction lane edge), frame (id in `frames.FrameLanes`), prev_lane (the lane driven
    before, -1 unknown)."""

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
    frame: np.ndarray
    prev_lane: np.ndarray


class Relations(NamedTuple):
    """Per-row results of `classify` (R,), completed in place by `mark_conflicts`: typ,
    lon_pos, lat_pos codes, lon_gap, lat_gap [m], ego_lon, ego_lat, o_lon, o_lat speeds
    [m/s], ego_ok, o_ok (in the correct lane), near (within range of the ego), e_enter,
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
    near: np.ndarray
    e_enter: np.ndarray
    e_leave: np.ndarray
    o_enter: np.ndarray
    o_leave: np.ndarray


class MapLights(NamedTuple):
    """Light tables for intersection priority: sig_state (T, S) int8 light state per step and
    signal (0 x 0 without lights), stop_start (L+1,) / stop_of_lane / stop_signal: the stop
    lines of each lane and their signal ids (`WorldCache`)."""

    sig_state: np.ndarray
    stop_start: np.ndarray
    stop_of_lane: np.ndarray
    stop_signal: np.ndarray


@njit(cache=True)
def _wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


@njit(cache=True)
def classify(
    r: RowFrame,
    e: EgoFrame,
    corridor_m: float,
    range_m: float,
    lon_code: np.ndarray,
    lat_code: np.ndarray,
) -> Relations:
    """Same/opposite-direction classification and lane-frame relations of every row (no
    intersections yet: e_enter, o_enter 0, e_leave, o_leave 1000 m)."""
    step, s, d, h, x, y, yaw, v = r.step, r.s, r.d, r.h, r.x, r.y, r.yaw, r.v
    length, width = r.length, r.width
    e_s, e_d, e_h, e_x, e_y, e_yaw, e_v = e.s, e.d, e.h, e.x, e.y, e.yaw, e.v
    e_len, e_wid, left_ext = e.length, e.width, e.left_ext
    n = s.shape[0]
    typ = np.zeros(n, np.int8)
    lon_pos, lat_pos = np.empty(n, np.int8), np.empty(n, np.int8)
    lon_gap, lat_gap = np.empty(n), np.empty(n)
    ego_lon, ego_lat, o_lon, o_lat = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    ego_ok, o_ok, near = np.empty(n, np.bool_), np.empty(n, np.bool_), np.empty(n, np.bool_)
    for i in range(n):
        k = step[i]
        dpe = _wrap(e_yaw[k] - e_h[k])
        dpo = _wrap(yaw[i] - h[i])
        ce, se, co, so = abs(np.cos(dpe)), abs(np.sin(dpe)), abs(np.cos(dpo)), abs(np.sin(dpo))
        e_lon_ext = 0.5 * e_len[k] * ce + 0.5 * e_wid[k] * se
        e_lat_ext = 0.5 * e_len[k] * se + 0.5 * e_wid[k] * ce
        o_lon_ext = 0.5 * length[i] * co + 0.5 * width[i] * so
        o_lat_ext = 0.5 * length[i] * so + 0.5 * width[i] * co
        near[i] = np.hypot(x[i] - e_x[k], y[i] - e_y[k]) <= range_m
        in_corr = near[i] and abs(d[i] - e_d[k]) <= corridor_m
        absd = abs(dpo)
        same = in_corr and absd <= SAME_MAX_RAD
        opp = in_corr and absd >= OPPOSITE_MIN_RAD
        typ[i] = SAME_DIRECTION if same else (OPPOSITE_DIRECTION if opp else NOT_RELEVANT)
        c, g = relative_position(
            e_s[k] - e_lon_ext, e_s[k] + e_lon_ext, s[i] - o_lon_ext, s[i] + o_lon_ext
        )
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
    return Relations(
        typ,
        lon_pos,
        lon_gap,
        lat_pos,
        lat_gap,
        ego_lon,
        ego_lat,
        o_lon,
        o_lat,
        ego_ok,
        o_ok,
        near,
        np.zeros(n),
        np.full(n, 1000.0),
        np.zeros(n),
        np.full(n, 1000.0),
    )


@njit(cache=True)
def _may_go(lane: int, k: int, ml: MapLights) -> bool:
    """The signal lets a vehicle on `lane` go at step k: a stop line of the lane shows green, or
    the lane has no signalised stop line, or no lights are given."""
    if ml.sig_state.shape[0] == 0 or lane < 0:
        return True
    signalised = False
    for q in range(ml.stop_start[lane], ml.stop_start[lane + 1]):
        g = ml.stop_signal[ml.stop_of_lane[q]]
        if g >= 0:
            signalised = True
            if ml.sig_state[k, g] == _GREEN:
                return True
    return not signalised


@njit(cache=True)
def _seg_s(lp: LanePoints, j: int, first: bool, last: bool, x: float, y: float):
    """(squared distance [m^2], arc length [m]) of (x, y) to segment j of the points; the
    parameter is clamped to the segment except beyond a `first` / `last` segment's open end."""
    ax, ay = lp.points[j, 0], lp.points[j, 1]
    dx, dy = lp.points[j + 1, 0] - ax, lp.points[j + 1, 1] - ay
    seg2 = dx * dx + dy * dy
    if seg2 <= 0.0:
        return np.inf, lp.s[j]
    f = ((x - ax) * dx + (y - ay) * dy) / seg2
    if f < 0.0 and not first:
        f = 0.0
    if f > 1.0 and not last:
        f = 1.0
    ex, ey = x - ax - f * dx, y - ay - f * dy
    return ex * ex + ey * ey, lp.s[j] + f * np.sqrt(seg2)


@njit(cache=True)
def _s_on_lane(lp: LanePoints, lane: int, x: float, y: float) -> float:
    """Arc length [m] of (x, y) projected onto `lane`'s centre line, its first and last
    segments extended (a point before the start gets s < 0): the nearest segment (the first
    on ties), skipping blocks of inner segments whose disc is farther than an upper bound of
    the nearest distance (as `frames._project`; a skipped segment is never the nearest)."""
    lo, hi = lp.lane_start[lane], lp.lane_start[lane + 1] - 1  # segments lo .. hi-1
    b0, b1 = lp.block_start[lane], lp.block_start[lane + 1]
    best, best_s = _seg_s(lp, lo, True, hi - 1 == lo, x, y)
    ub = best
    if hi - 1 > lo:
        ub = min(ub, _seg_s(lp, hi - 1, False, True, x, y)[0])
    near_b, near_lb = -1, np.inf
    for b in range(b0, b1):
        lb = np.hypot(x - lp.block_x[b], y - lp.block_y[b]) - lp.block_r[b]
        if lb < near_lb:
            near_b, near_lb = b, lb
    if near_b >= 0:
        j0 = lo + 1 + (near_b - b0) * BLOCK_SEGMENTS
        for j in range(j0, min(j0 + BLOCK_SEGMENTS, hi - 1)):
            ub = min(ub, _seg_s(lp, j, False, False, x, y)[0])
    for b in range(b0, b1):
        lb = np.hypot(x - lp.block_x[b], y - lp.block_y[b]) - lp.block_r[b] - 1e-6
        if lb > 0.0 and lb * lb > ub:
            continue
        j0 = lo + 1 + (b - b0) * BLOCK_SEGMENTS
        for j in range(j0, min(j0 + BLOCK_SEGMENTS, hi - 1)):
            d2, sj = _seg_s(lp, j, False, False, x, y)
            if d2 < best:
                best, best_s = d2, sj
    if hi - 1 > lo:
        d2, sj = _seg_s(lp, hi - 1, False, True, x, y)
        if d2 < best:
            best_s = sj
    return best_s


@njit(cache=True)
def _priority(go_e: bool, go_o: bool, rank_e: int, rank_o: int) -> int:
    """Intersection type from who may go (signal) and, when both or neither may, the lanes'
    right-of-way ranks (`conflicts.ConflictTables`)."""
    if go_e != go_o:
        return INTERSECTION_EGO_PRIORITY if go_e else INTERSECTION_OBJECT_PRIORITY
    if rank_e != rank_o:
        return INTERSECTION_EGO_PRIORITY if rank_e > rank_o else INTERSECTION_OBJECT_PRIORITY
    return INTERSECTION_SAME_PRIORITY


@njit(cache=True)
def mark_conflicts(
    r: RowFrame,
    e: EgoFrame,
    fl: FrameLanes,
    ct: ConflictKernel,
    ml: MapLights,
    lp: LanePoints,
    out: Relations,
    lon_code: np.ndarray,
) -> None:
    """Turn every row within range whose lanes (previous, current, every successor) conflict
    with a lane of the ego (its previous lane, then its frame's lanes) into an intersection row,
    in place in `out`: the conflict neither has left yet that the ego reaches first (ties: the
    object first).

    Distances along each vehicle's own lanes: to enter = zone start - front bumper, to leave =
    zone end - rear bumper [m] (raw values give the intersection-centric position, the stored
    ones are clamped at 0). Who may go: a vehicle whose conflict lane is the one it is on (or
    just left) inside a junction may; otherwise the signal of the lane before the conflict lane
    decides (`_may_go`)."""
    lane, prev_l, step = r.lane, r.prev_lane, r.step
    conflict, zin, zout, length_of = ct.conflict, ct.zone_in, ct.zone_out, ct.lane_length
    for i in range(lane.shape[0]):
        li = lane[i]
        if li < 0 or not out.near[i]:
            continue
        k = step[i]
        f = e.frame[k]
        f0, f1 = fl.start[f], fl.start[f + 1]
        s0, s1 = ct.succ_start[li], ct.succ_start[li + 1]
        s_self = np.nan
        best_e, best_o, best = np.inf, np.inf, (0.0, 0.0, 0)
        for c in range(s1 - s0 + 2):  # the object's lanes: previous, current, successors
            x_lane = prev_l[i] if c == 0 else (li if c == 1 else ct.succ[s0 + c - 2])
            if x_lane < 0:
                continue
            for q in range(f0 - 1, f1):  # the ego's lanes: previous, then the frame's
                y_lane = e.prev_lane[k] if q < f0 else fl.lanes[q]
                if y_lane < 0 or not conflict[y_lane, x_lane]:
                    continue
                if np.isnan(s_self):
                    s_self = _s_on_lane(lp, li, r.x[i], r.y[i])
                y0 = -length_of[y_lane] if q < f0 else fl.s0[q]
                e_raw = y0 + zin[y_lane, x_lane] - (e.s[k] + 0.5 * e.length[k])
                e_lv = y0 + zout[y_lane, x_lane] - (e.s[k] - 0.5 * e.length[k])
                sx = s_self + (length_of[x_lane] if c == 0 else (0.0 if c == 1 else -length_of[li]))
                o_raw = zin[x_lane, y_lane] - (sx + 0.5 * r.length[i])
                o_lv = zout[x_lane, y_lane] - (sx - 0.5 * r.length[i])
                first = e_raw < best_e or (e_raw == best_e and o_raw < best_o)
                if e_lv > 0.0 and o_lv > 0.0 and first:
                    go_e = (ct.in_junction[y_lane] if q <= f0 else False) or _may_go(
                        e.lane[k] if q <= f0 else fl.lanes[q - 1], k, ml
                    )
                    go_o = (ct.in_junction[x_lane] if c <= 1 else False) or _may_go(li, k, ml)
                    typ = _priority(go_e, go_o, ct.rank[y_lane], ct.rank[x_lane])
                    best_e, best_o, best = e_raw, o_raw, (e_lv, o_lv, typ)
        if best_e == np.inf:
            continue
        e_raw, o_raw = best_e, best_o
        e_lv, o_lv, typ = best
        out.typ[i] = typ
        c_pos, g = relative_position(o_raw, o_raw + r.length[i], e_raw, e_raw + e.length[k])
        out.lon_pos[i], out.lon_gap[i] = lon_code[c_pos], g
        out.lat_pos[i], out.lat_gap[i] = LAT_OVERLAP, 0.0
        out.e_enter[i], out.e_leave[i] = max(e_raw, 0.0), max(e_lv, 0.0)
        out.o_enter[i], out.o_leave[i] = max(o_raw, 0.0), max(o_lv, 0.0)
        out.o_lon[i], out.o_lat[i], out.ego_lat[i] = r.v[i], 0.0, 0.0
        out.ego_ok[i], out.o_ok[i] = True, True
