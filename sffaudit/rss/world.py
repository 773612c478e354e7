"""Lane-based RSS world model from our data contract: ActorStates + RoadMap -> Constellations.

The frame is the ego's lane followed by its route (see `frames.lane_chain`) as one centre-line
polyline, extended straight before its start and after its end. Every other actor within
`range_m` is projected onto it:
- heading within 45 deg of the frame and within `corridor_m` laterally: same direction;
- heading beyond 135 deg and within the corridor: opposite direction (the other is in its
  correct lane when it is left of the ego's same-direction lanes, the ego when it is not);
- otherwise, when the actor's own lane path (its lane and straightest successors) crosses the
  ego's route ahead of both: an intersection constellation with the conflict area as wide as the
  other lane; priority: a vehicle already on a junction connector has it over one that is not,
  else the one whose approach stop line shows green (when lights are given), else same priority;
- everything else (and everything beyond `range_m`): not relevant.
Lateral coordinates are the ego frame's, growing to the right (ad-rss); a box's extent along
and across the frame is |L/2 cos| + |W/2 sin| and |L/2 sin| + |W/2 cos| of its relative yaw.

One batched construction serves both a single step (`build_constellations`, the RSS policy)
and all steps of a log at once (`constellation_batch`, the audit's replay): rows are
(step, object) pairs, each step has its frame; the numba kernels do the per-row geometry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from sffaudit.errors import InvalidStateError
from sffaudit.log import ActorStates, LightState, RoadMap, TrafficLights
from sffaudit.rss import constellation as cs
from sffaudit.rss.frames import BLOCK_SEGMENTS, Polyline, WorldCache
from sffaudit.rss.kernels import EPS_M, gt

SAME_MAX_RAD = np.pi / 4
OPPOSITE_MIN_RAD = 3 * np.pi / 4
BEHIND_PATH_START_M = 10.0  # a crossing this far behind an object on its own path is ignored
_GREEN = int(LightState.GREEN)


@dataclass(frozen=True, eq=False)
class EgoSteps:
    """The ego at T steps, every array (T,): pose [m, rad], speed [m/s], box [m], lane (>= 0,
    resolved), frame id in the `WorldCache`."""

    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    speed: np.ndarray
    length: np.ndarray
    width: np.ndarray
    lane: np.ndarray
    frame: np.ndarray


@dataclass(frozen=True, eq=False)
class ObjectRows:
    """R (step, object) rows: `step` (R,) row into EgoSteps, id / index (the object's row in
    ActorStates or column in a StateSeries), pose, speed, box, lane (-1 unknown)."""

    step: np.ndarray
    id: np.ndarray
    index: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    speed: np.ndarray
    length: np.ndarray
    width: np.ndarray
    lane: np.ndarray

    def take(self, idx: np.ndarray) -> ObjectRows:
        return ObjectRows(**{k: getattr(self, k)[idx] for k in self.__dataclass_fields__})


# ------------------------------------------------------------------ kernels
@njit(cache=True)
def _seg_d2(pl_ax, pl_ay, pl_dx, pl_dy, pl_len, j, m, xi, yi):
    """Squared distance of (xi, yi) to segment j and its parameter f (the first and last
    segments extend as straight lines)."""
    rx, ry = xi - pl_ax[j], yi - pl_ay[j]
    f = (rx * pl_dx[j] + ry * pl_dy[j]) / (pl_len[j] * pl_len[j])
    if f < 0.0 and j > 0:
        f = 0.0
    if f > 1.0 and j < m - 1:
        f = 1.0
    ex, ey = rx - f * pl_dx[j], ry - f * pl_dy[j]
    return ex * ex + ey * ey, f


@njit(cache=True)
def _project(pl_ax, pl_ay, pl_dx, pl_dy, pl_len, pl_s0, pl_h, bl_x, bl_y, bl_r, block, x, y):
    """Arc length s, left-positive offset d [m] and heading [rad] of each point on a polyline
    whose first and last segments extend as straight lines.

    The nearest segment (the first one on ties) is found as by the plain scan over all
    segments in order (`_project_scan`), but blocks of `block` inner segments whose disc
    (bl_x, bl_y, bl_r) is farther than an upper bound of the nearest distance are skipped:
    the bound comes first from the end segments and the block with the nearest disc. A
    skipped segment is farther than the nearest one, so the result is the scan's, bit for
    bit."""
    n, m, nb = x.shape[0], pl_ax.shape[0], bl_x.shape[0]
    s, d, h = np.empty(n), np.empty(n), np.empty(n)
    lb2 = np.empty(nb)
    for i in range(n):
        xi, yi = x[i], y[i]
        ub, _ = _seg_d2(pl_ax, pl_ay, pl_dx, pl_dy, pl_len, 0, m, xi, yi)
        if m > 1:
            ub = min(ub, _seg_d2(pl_ax, pl_ay, pl_dx, pl_dy, pl_len, m - 1, m, xi, yi)[0])
        near_b, near_lb = -1, np.inf
        for b in range(nb):
            lb = math.hypot(xi - bl_x[b], yi - bl_y[b]) - bl_r[b] - 1e-6
            lb2[b] = lb * lb if lb > 0.0 else 0.0
            if lb < near_lb:
                near_b, near_lb = b, lb
        if near_b >= 0:
            lo = 1 + near_b * block
            for j in range(lo, min(lo + block, m - 1)):
                ub = min(ub, _seg_d2(pl_ax, pl_ay, pl_dx, pl_dy, pl_len, j, m, xi, yi)[0])
        best, bf = _seg_d2(pl_ax, pl_ay, pl_dx, pl_dy, pl_len, 0, m, xi, yi)
        bj = 0
        for b in range(nb):
            if lb2[b] > ub:
                continue
            lo = 1 + b * block
            for j in range(lo, min(lo + block, m - 1)):
                d2, f = _seg_d2(pl_ax, pl_ay, pl_dx, pl_dy, pl_len, j, m, xi, yi)
                if d2 < best:
                    best, bj, bf = d2, j, f
        if m > 1:
            d2, f = _seg_d2(pl_ax, pl_ay, pl_dx, pl_dy, pl_len, m - 1, m, xi, yi)
            if d2 < best:
                best, bj, bf = d2, m - 1, f
        rx, ry = xi - pl_ax[bj], yi - pl_ay[bj]
        s[i] = pl_s0[bj] + bf * pl_len[bj]
        d[i] = (pl_dx[bj] * ry - pl_dy[bj] * rx) / pl_len[bj]
        h[i] = pl_h[bj]
    return s, d, h


@njit(cache=True)
def _project_scan(pl_ax, pl_ay, pl_dx, pl_dy, pl_len, pl_s0, pl_h, x, y):
    """`_project` by a plain scan over every segment (the reference for tests)."""
    n, m = x.shape[0], pl_ax.shape[0]
    s, d, h = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        best, bj, bf = np.inf, 0, 0.0
        for j in range(m):
            rx, ry = x[i] - pl_ax[j], y[i] - pl_ay[j]
            f = (rx * pl_dx[j] + ry * pl_dy[j]) / (pl_len[j] * pl_len[j])
            if f < 0.0 and j > 0:
                f = 0.0
            if f > 1.0 and j < m - 1:
                f = 1.0
            ex, ey = rx - f * pl_dx[j], ry - f * pl_dy[j]
            d2 = ex * ex + ey * ey
            if d2 < best:
                best, bj, bf = d2, j, f
        rx, ry = x[i] - pl_ax[bj], y[i] - pl_ay[bj]
        s[i] = pl_s0[bj] + bf * pl_len[bj]
        d[i] = (pl_dx[bj] * ry - pl_dy[bj] * rx) / pl_len[bj]
        h[i] = pl_h[bj]
    return s, d, h


def project(line: Polyline, x: np.ndarray, y: np.ndarray):
    """(s, d, heading) of points (M,) on `line` (see `_project`)."""
    return _project(line.ax, line.ay, line.dx, line.dy, line.length, line.s0, line.heading,
                    line.block_x, line.block_y, line.block_r, BLOCK_SEGMENTS,
                    np.ascontiguousarray(x, dtype=np.float64),
                    np.ascontiguousarray(y, dtype=np.float64))


@njit(cache=True)
def _wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


@njit(cache=True)
def _relative(a_min, a_max, b_min, b_max):
    """ad-rss relative position of range a to range b along an axis: 0 a beyond b, 1 a before
    b, 2 overlapping beyond, 3 overlapping before, 4 overlapping; and the gap [m]."""
    if gt(a_min, b_max, EPS_M):
        return 0, a_min - b_max
    if gt(b_min, a_max, EPS_M):
        return 1, b_min - a_max
    if gt(a_min, b_min, EPS_M) and gt(a_max, b_max, EPS_M):
        return 2, 0.0
    if gt(b_min, a_min, EPS_M) and gt(b_max, a_max, EPS_M):
        return 3, 0.0
    return 4, 0.0


_LON_CODE = np.array([cs.LON_IN_FRONT, cs.LON_AT_BACK, cs.LON_OVERLAP_FRONT, cs.LON_OVERLAP_BACK,
                      cs.LON_OVERLAP], dtype=np.int8)
_LAT_CODE = np.array([cs.LAT_AT_RIGHT, cs.LAT_AT_LEFT, cs.LAT_OVERLAP_RIGHT, cs.LAT_OVERLAP_LEFT,
                      cs.LAT_OVERLAP], dtype=np.int8)


@njit(cache=True)
def _classify(step, s, d, h, x, y, yaw, v, length, width, lane, e_s, e_d, e_h, e_x, e_y, e_yaw,
              e_v, e_len, e_wid, left_ext, corridor_m, range_m, lon_code, lat_code):
    """Same/opposite/candidate classification and lane-frame relations of every row."""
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
        typ[i] = 1 if same else (2 if opp else 0)
        c, g = _relative(e_s[k] - e_lon_ext, e_s[k] + e_lon_ext, s[i] - o_lon_ext,
                         s[i] + o_lon_ext)
        lon_pos[i], lon_gap[i] = lon_code[c], g
        ye, yo = -e_d[k], -d[i]  # right-positive
        c, g = _relative(ye - e_lat_ext, ye + e_lat_ext, yo - o_lat_ext, yo + o_lat_ext)
        lat_pos[i], lat_gap[i] = lat_code[c], g
        ego_ok[i] = e_d[k] <= left_ext[k]
        o_ok[i] = d[i] > left_ext[k] if opp else True
        lon_v = v[i] * np.cos(dpo)
        o_lon[i] = max(-lon_v, 0.0) if opp else max(lon_v, 0.0)
        o_lat[i] = -v[i] * np.sin(dpo)
        ego_lon[i] = max(e_v[k] * np.cos(dpe), 0.0)
        ego_lat[i] = -e_v[k] * np.sin(dpe)
    return (typ, lon_pos, lon_gap, lat_pos, lat_gap, ego_lon, ego_lat, o_lon, o_lat, ego_ok, o_ok,
            cand)


@njit(cache=True)
def _green(lane, step, sig_state, stop_start, stop_of_lane, stop_signal):
    """A stop line on `lane` shows green at `step`."""
    for q in range(stop_start[lane], stop_start[lane + 1]):
        g = stop_signal[stop_of_lane[q]]
        if g >= 0 and sig_state[step, g] == _GREEN:
            return True
    return False


@njit(cache=True)
def _intersections(rows, s_ce, s_co, s_self, step, lane, length, v, e_s, e_len, e_lane,
                   lane_width, in_junction, sig_state, stop_start, stop_of_lane, stop_signal,
                   typ, lon_pos, lon_gap, lat_pos, lat_gap, ego_lat, o_lon, o_lat, ego_ok, o_ok,
                   e_enter, e_leave, o_enter, o_leave, lon_code):
    """Turn candidate rows whose path crosses the frame ahead of both into intersection rows
    (in place)."""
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
            typ[i] = 3
        elif (obj_j and not ego_j) or (ego_j == obj_j and g_o and not g_e):
            typ[i] = 4
        else:
            typ[i] = 5
        c, g = _relative(o_raw, o_raw + length[i], e_raw, e_raw + e_len[k])
        lon_pos[i], lon_gap[i] = lon_code[c], g
        lat_pos[i], lat_gap[i] = 2, 0.0
        e_enter[i], e_leave[i] = max(e_raw, 0.0), max(e_lv, 0.0)
        o_enter[i], o_leave[i] = max(o_raw, 0.0), max(o_lv, 0.0)
        o_lon[i], o_lat[i], ego_lat[i] = v[i], 0.0, 0.0
        ego_ok[i], o_ok[i] = True, True


# ------------------------------------------------------------------ the batched world model
def _by_group(keys: np.ndarray):
    """Yield (key, indices) of equal keys."""
    order = np.argsort(keys, kind="stable")
    sk = keys[order]
    cuts = np.flatnonzero(np.diff(sk)) + 1
    for idx in np.split(order, cuts):
        if idx.size:
            yield int(keys[idx[0]]), idx


def _candidate_groups(row_frame: np.ndarray, lane: np.ndarray, ci: np.ndarray, one_frame: bool):
    """Yield (frame id, lane, row indices) of the candidate rows `ci`, grouped."""
    if one_frame:  # a handful of rows: plain dict grouping is cheapest
        fid = int(row_frame[0])
        groups: dict[int, list[int]] = {}
        for i, ln in zip(ci.tolist(), lane[ci].tolist(), strict=True):
            groups.setdefault(ln, []).append(i)
        for ln, idx in groups.items():
            yield fid, ln, np.array(idx, dtype=np.int64)
        return
    n_lanes = int(lane.max()) + 1
    for key, g in _by_group(row_frame[ci] * n_lanes + lane[ci]):
        fid, ln = divmod(key, n_lanes)
        yield fid, ln, ci[g]


def constellation_batch(
    cache: WorldCache,
    ego: EgoSteps,
    rows: ObjectRows,
    sig_state: np.ndarray | None = None,
    corridor_m: float = 8.0,
    range_m: float = 120.0,
) -> cs.Constellations:
    """One constellation per row (R,) for rows of many steps at once.

    sig_state: (T, n_signals) int8 light state per signal id and step (`WorldCache.
    signal_states`), None without lights. Row order is kept; rows beyond `range_m` are not
    relevant (a caller may drop them before, with the same result for the others).
    """
    rm = cache.road_map
    T, R = ego.x.shape[0], rows.x.shape[0]
    e_s, e_d, e_h = np.empty(T), np.empty(T), np.empty(T)
    s, d, h = np.empty(R), np.empty(R), np.empty(R)
    left_ext = cache.left_extents(ego.frame)
    row_frame = ego.frame[rows.step]
    if T == 1:  # one step, one frame: no grouping
        line = cache.frames[int(ego.frame[0])].line
        e_s[:], e_d[:], e_h[:] = project(line, ego.x, ego.y)
        s[:], d[:], h[:] = project(line, rows.x, rows.y)
    else:
        for fid, idx in _by_group(ego.frame):
            line = cache.frames[fid].line
            e_s[idx], e_d[idx], e_h[idx] = project(line, ego.x[idx], ego.y[idx])
        for fid, idx in _by_group(row_frame):
            line = cache.frames[fid].line
            s[idx], d[idx], h[idx] = project(line, rows.x[idx], rows.y[idx])
    (typ, lon_pos, lon_gap, lat_pos, lat_gap, ego_lon, ego_lat, o_lon, o_lat, ego_ok, o_ok,
     cand) = _classify(rows.step, s, d, h, rows.x, rows.y, rows.yaw, rows.speed, rows.length,
                       rows.width, rows.lane, e_s, e_d, e_h, ego.x, ego.y, ego.yaw, ego.speed,
                       ego.length, ego.width, left_ext, corridor_m, range_m, _LON_CODE,
                       _LAT_CODE)
    e_enter, o_enter = np.zeros(R), np.zeros(R)
    e_leave, o_leave = np.full(R, 1000.0), np.full(R, 1000.0)

    ci = np.flatnonzero(cand)
    if ci.size:
        hit_rows, hit_ce, hit_co, hit_self = [], [], [], []
        for fid, lane, idx in _candidate_groups(row_frame, rows.lane, ci, T == 1):
            se, so = cache.crossings(fid, lane)
            if se.size == 0:
                continue
            s_self, _, _ = project(cache.path(lane), rows.x[idx], rows.y[idx])
            first = np.searchsorted(so, s_self - BEHIND_PATH_START_M, side="left")
            ok = first < so.size
            if ok.any():
                hit_rows.append(idx[ok])
                hit_ce.append(se[first[ok]])
                hit_co.append(so[first[ok]])
                hit_self.append(s_self[ok])
        if hit_rows:
            sig = (np.zeros((0, 0), np.int8) if sig_state is None
                   else np.ascontiguousarray(sig_state, dtype=np.int8))
            _intersections(
                np.concatenate(hit_rows), np.concatenate(hit_ce), np.concatenate(hit_co),
                np.concatenate(hit_self), rows.step, rows.lane, rows.length, rows.speed, e_s,
                ego.length, ego.lane, rm.width_m, cache.lane_in_junction, sig,
                cache.stop_start, cache.stop_of_lane, cache.stop_signal, typ,
                lon_pos, lon_gap, lat_pos, lat_gap, ego_lat, o_lon, o_lat, ego_ok, o_ok,
                e_enter, e_leave, o_enter, o_leave, _LON_CODE,
            )
    return cs.Constellations(
        object_id=rows.id, object_index=rows.index, type=typ, lon_position=lon_pos,
        lon_distance_m=lon_gap, lat_position=lat_pos, lat_distance_m=lat_gap,
        ego_lon_speed_min_mps=ego_lon, ego_lon_speed_max_mps=ego_lon,
        ego_lat_speed_min_mps=ego_lat, ego_lat_speed_max_mps=ego_lat,
        other_lon_speed_min_mps=o_lon, other_lon_speed_max_mps=o_lon,
        other_lat_speed_min_mps=o_lat, other_lat_speed_max_mps=o_lat,
        ego_in_correct_lane=ego_ok, other_in_correct_lane=o_ok, ego_enter_m=e_enter,
        ego_leave_m=e_leave, other_enter_m=o_enter, other_leave_m=o_leave,
    )


def resolve_ego_lane(road_map: RoadMap, lane: int, x: float, y: float, yaw: float) -> int:
    """The ego's lane; projected from its pose when unknown (-1). Raises if off the map."""
    if lane < 0:
        lane = int(road_map.project(np.array([[x, y]]), np.array([yaw]))[0][0])
    if lane < 0:
        raise InvalidStateError("the ego is not on any lane of the road map; RSS needs a lane.")
    return lane


def build_constellations(
    states: ActorStates,
    ego_index: int,
    road_map: RoadMap,
    ego_route_lanes: np.ndarray | None = None,
    lights: TrafficLights | None = None,
    corridor_m: float = 8.0,
    range_m: float = 120.0,
    cache: WorldCache | None = None,
    only_near: bool = False,
) -> cs.Constellations:
    """One constellation per other actor (M = N - 1 rows, in actor order).

    states: all N actors; ego_index: the ego's row; ego_route_lanes: optional planned lanes;
    lights: optional signal states (intersection priority); corridor_m: lateral reach [m] of
    same/opposite-direction constellations; range_m: actors farther than this [m] from the ego
    are not relevant; cache: a `WorldCache` of `road_map` to reuse between steps; only_near:
    keep only the rows within `range_m` (the others are not relevant anyway).
    """
    n = states.n
    if not 0 <= ego_index < n:
        raise InvalidStateError(f"ego_index {ego_index} is not a row of the {n} actor states.")
    if cache is None or cache.road_map is not road_map:
        cache = WorldCache(road_map)
    e = ego_index
    lane = resolve_ego_lane(road_map, int(states.lane[e]), float(states.x[e]),
                            float(states.y[e]), float(states.yaw[e]))
    route = () if ego_route_lanes is None else tuple(np.asarray(ego_route_lanes).tolist())
    fid = cache.frame_id(lane, route)
    ego = EgoSteps(states.x[e:e + 1], states.y[e:e + 1], states.yaw[e:e + 1],
                   states.speed[e:e + 1], states.length[e:e + 1], states.width[e:e + 1],
                   np.array([lane], np.int64), np.array([fid], np.int64))
    if only_near:
        keep = np.hypot(states.x - states.x[e], states.y - states.y[e]) <= range_m
        keep[e] = False
        o = np.flatnonzero(keep)
    else:
        o = np.delete(np.arange(n), e)
    rows = ObjectRows(np.zeros(o.size, np.int64), states.id[o], o, states.x[o], states.y[o],
                      states.yaw[o], states.speed[o], states.length[o], states.width[o],
                      states.lane[o].astype(np.int64))
    sig = None
    if lights is not None:
        sig = cache.signal_states(lights.ids, np.asarray(lights.state)[None])
    return constellation_batch(cache, ego, rows, sig, corridor_m, range_m)
