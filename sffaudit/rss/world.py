"""Lane-based RSS world model from our data contract: ActorStates + RoadMap -> Constellations.

The frame is the ego's lane followed by its route (successor lanes; the first lane change ends
it) as one centre-line polyline, extended straight before its start and after its end. Every
other actor is projected onto it (vectorised over actors x segments):
- heading within 45 deg of the frame and within `corridor_m` laterally: same direction;
- heading beyond 135 deg and within the corridor: opposite direction (the other is in its
  correct lane when it is left of the ego's same-direction lanes, the ego when it is not);
- otherwise, when the actor's own lane path (its lane and first successors) crosses the ego's
  route ahead of both: an intersection constellation with the conflict area as wide as the other
  lane; priority: a vehicle already on a junction connector has it over one that is not, else
  the one whose approach stop line shows green (when `lights` are given), else same priority;
- everything else: not relevant.
Lateral coordinates are the ego frame's, growing to the right (ad-rss); a box's extent along
and across the frame is |L/2 cos| + |W/2 sin| and |L/2 sin| + |W/2 cos| of its relative yaw.
"""

from __future__ import annotations

import numpy as np

from sffaudit.errors import InvalidStateError
from sffaudit.log import ActorStates, LightState, RoadMap, TrafficLights
from sffaudit.rss import constellation as cs

SAME_MAX_RAD = np.pi / 4
OPPOSITE_MIN_RAD = 3 * np.pi / 4


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def route_polyline(
    road_map: RoadMap, ego_lane: int, route_lanes: np.ndarray | None, horizon_m: float = 200.0
) -> tuple[np.ndarray, np.ndarray]:
    """(K, 2) centre-line points of the ego's lane and route successors, and (K-1,) bool
    'segment lies on a junction connector'."""
    lanes = [int(ego_lane)]
    rest = [] if route_lanes is None else [int(x) for x in np.asarray(route_lanes)]
    if lanes[0] in rest:
        rest = rest[rest.index(lanes[0]) + 1 :]
    length = float(road_map.lane_length_m[lanes[0]])
    while length < horizon_m and len(lanes) < 12:
        succ = road_map.successors(lanes[-1])
        if succ.size == 0:
            break
        nxt = rest.pop(0) if rest and rest[0] in succ.tolist() else None
        if nxt is None:
            rest = []
            nxt = int(succ[0])
        lanes.append(nxt)
        length += float(road_map.lane_length_m[nxt])
    pts, junc = [], []
    for k, lane in enumerate(lanes):
        p = road_map.lane_points(lane)
        if k:
            p = p[1:] if np.allclose(p[0], pts[-1][-1]) else p
        pts.append(p)
        junc.append(np.full(p.shape[0], road_map.junction[lane] >= 0))
    points = np.concatenate(pts)
    on_junction = np.concatenate(junc)[1:]
    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-9])
    return points[keep], on_junction[keep[1:]]


def project_on_polyline(
    points: np.ndarray, xy: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Arc length s [m], left-positive offset d [m] and heading [rad] of each xy (M, 2) on the
    polyline (K, 2), the first and last segments extended as straight lines."""
    a = points[:-1]
    seg = points[1:] - a
    seg_len = np.linalg.norm(seg, axis=1)
    s0 = np.concatenate([[0.0], np.cumsum(seg_len)])[:-1]
    rel = xy[:, None, :] - a[None]
    f = np.einsum("msk,sk->ms", rel, seg) / (seg_len**2)[None]
    lo = np.zeros(seg.shape[0])
    hi = np.ones(seg.shape[0])
    lo[0], hi[-1] = -np.inf, np.inf
    f = np.clip(f, lo[None], hi[None])
    foot = a[None] + f[..., None] * seg[None]
    j = np.argmin(np.sum((xy[:, None, :] - foot) ** 2, axis=-1), axis=1)
    rows = np.arange(xy.shape[0])
    fj = f[rows, j]
    s = s0[j] + fj * seg_len[j]
    cross = seg[j, 0] * rel[rows, j, 1] - seg[j, 1] * rel[rows, j, 0]
    return s, cross / seg_len[j], np.arctan2(seg[j, 1], seg[j, 0])


def _left_extent_m(road_map: RoadMap, lane: int) -> float:
    """Distance from the lane centre to the left edge of its same-direction lanes [m]."""
    ext = 0.5 * float(road_map.width_m[lane])
    cur, hops = lane, 0
    while road_map.left[cur] >= 0 and hops < 8:
        cur = int(road_map.left[cur])
        ext += float(road_map.width_m[cur])
        hops += 1
    return ext


def _has_green(road_map: RoadMap, lanes: np.ndarray, lights: TrafficLights | None) -> np.ndarray:
    """(M,) bool: a stop line on the lane shows green."""
    if lights is None or road_map.stop_lane.size == 0:
        return np.zeros(lanes.shape[0], dtype=bool)
    state = np.full(road_map.signal_junction.shape[0], LightState.OFF, dtype=np.int64)
    state[np.asarray(lights.ids, dtype=np.int64)] = np.asarray(lights.state)
    sig = road_map.stop_signal
    green_stop = (sig >= 0) & (state[np.maximum(sig, 0)] == LightState.GREEN)
    return np.isin(lanes, road_map.stop_lane[green_stop])


def _crossings(
    road_map: RoadMap, route: np.ndarray, states: ActorStates, cand: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """First crossing of each candidate's lane path with the ego route: hit (M,), s along the
    ego route [m], s along the candidate's path [m] and the candidate's position on it [m]."""
    m = cand.shape[0]
    hit = np.zeros(m, dtype=bool)
    s_ego = np.zeros(m)
    s_obj = np.zeros(m)
    s_self = np.zeros(m)
    if m == 0:
        return hit, s_ego, s_obj, s_self
    paths = [route_polyline(road_map, int(states.lane[i]), None, 80.0)[0] for i in cand]
    owner = np.concatenate([np.full(p.shape[0] - 1, k) for k, p in enumerate(paths)])
    pa = np.concatenate([p[:-1] for p in paths])
    pd = np.concatenate([np.diff(p, axis=0) for p in paths])
    plen = np.linalg.norm(pd, axis=1)
    ps0 = np.concatenate(
        [
            np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])[:-1]
            for p in paths
        ]
    )
    for k, p in enumerate(paths):
        s_self[k] = project_on_polyline(p, states.xy[cand[k]][None])[0][0]
    ea = route[:-1]
    ed = np.diff(route, axis=0)
    elen = np.linalg.norm(ed, axis=1)
    es0 = np.concatenate([[0.0], np.cumsum(elen)])[:-1]
    # segment i (ego) x segment j (candidate): a_e + t d_e = a_p + u d_p
    den = ed[:, None, 0] * pd[None, :, 1] - ed[:, None, 1] * pd[None, :, 0]
    diff = pa[None] - ea[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (diff[..., 0] * pd[None, :, 1] - diff[..., 1] * pd[None, :, 0]) / den
        u = (diff[..., 0] * ed[:, None, 1] - diff[..., 1] * ed[:, None, 0]) / den
    ok = (np.abs(den) > 1e-9) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    ok &= (ps0[None] + u * plen[None]) >= s_self[owner][None] - 10.0
    ii, jj = np.nonzero(ok)
    if ii.size:
        se = es0[ii] + t[ii, jj] * elen[ii]
        so = ps0[jj] + u[ii, jj] * plen[jj]
        own = owner[jj]
        order = np.lexsort((so, own))
        first = order[np.concatenate([[True], own[order][1:] != own[order][:-1]])]
        hit[own[first]] = True
        s_ego[own[first]] = se[first]
        s_obj[own[first]] = so[first]
    return hit, s_ego, s_obj, s_self


def build_constellations(
    states: ActorStates,
    ego_index: int,
    road_map: RoadMap,
    ego_route_lanes: np.ndarray | None = None,
    lights: TrafficLights | None = None,
    corridor_m: float = 8.0,
    range_m: float = 120.0,
) -> cs.Constellations:
    """One constellation per other actor (M = N - 1 rows, in actor order).

    states: all N actors; ego_index: the ego's row; ego_route_lanes: optional planned lanes;
    lights: optional signal states (intersection priority); corridor_m: lateral reach [m] of
    same/opposite-direction constellations; range_m: actors farther than this [m] from the ego
    are not relevant.
    """
    n = states.n
    if not 0 <= ego_index < n:
        raise InvalidStateError(f"ego_index {ego_index} is not a row of the {n} actor states.")
    ego_lane = int(states.lane[ego_index])
    if ego_lane < 0:
        ego_lane = int(
            road_map.project(states.xy[ego_index][None], states.yaw[ego_index : ego_index + 1])[0][
                0
            ]
        )
    if ego_lane < 0:
        raise InvalidStateError("the ego is not on any lane of the road map; RSS needs a lane.")
    route, _ = route_polyline(road_map, ego_lane, ego_route_lanes)
    others = np.delete(np.arange(n), ego_index)
    xy = states.xy
    s_all, d_all, h_all = project_on_polyline(route, xy)
    dpsi = _wrap(states.yaw - h_all)
    half_l, half_w = states.length / 2, states.width / 2
    lon_ext = np.abs(half_l * np.cos(dpsi)) + np.abs(half_w * np.sin(dpsi))
    lat_ext = np.abs(half_l * np.sin(dpsi)) + np.abs(half_w * np.cos(dpsi))
    y_all = -d_all  # right-positive lateral coordinate
    v = states.speed
    lon_v = v * np.cos(dpsi)
    lat_v = -v * np.sin(dpsi)

    e = ego_index
    o = others
    near = np.linalg.norm(xy[o] - xy[e], axis=1) <= range_m
    in_corr = near & (np.abs(d_all[o] - d_all[e]) <= corridor_m)
    absd = np.abs(dpsi[o])
    same = in_corr & (absd <= SAME_MAX_RAD)
    opp = in_corr & (absd >= OPPOSITE_MIN_RAD)
    cand_mask = near & ~same & ~opp & (states.lane[o] >= 0)
    cand = o[cand_mask]
    hit, s_ce, s_co, s_self = _crossings(road_map, route, states, cand)

    lon_pos, lon_gap = cs.relative_longitudinal_position(
        s_all[e] - lon_ext[e], s_all[e] + lon_ext[e], s_all[o] - lon_ext[o], s_all[o] + lon_ext[o]
    )
    lat_pos, lat_gap = cs.relative_lateral_position(
        y_all[e] - lat_ext[e], y_all[e] + lat_ext[e], y_all[o] - lat_ext[o], y_all[o] + lat_ext[o]
    )
    left_ext = _left_extent_m(road_map, ego_lane)
    m = o.shape[0]
    typ = np.where(same, cs.SAME_DIRECTION, np.where(opp, cs.OPPOSITE_DIRECTION, cs.NOT_RELEVANT))
    ego_correct = np.full(m, bool(d_all[e] <= left_ext))
    other_correct = np.where(opp, d_all[o] > left_ext, True)
    other_lon = np.where(opp, np.maximum(-lon_v[o], 0.0), np.maximum(lon_v[o], 0.0))
    other_lat = lat_v[o]
    ego_enter = np.zeros(m)
    ego_leave = np.full(m, 1000.0)
    other_enter = np.zeros(m)
    other_leave = np.full(m, 1000.0)

    if hit.any():
        rows = np.flatnonzero(cand_mask)[hit]
        ci = cand[hit]
        w_other = road_map.width_m[states.lane[ci]]
        w_ego = road_map.width_m[ego_lane]
        e_raw = s_ce[hit] - 0.5 * w_other - (s_all[e] + half_l[e])
        o_raw = s_co[hit] - 0.5 * w_ego - (s_self[hit] + half_l[ci])
        e_leave = s_ce[hit] + 0.5 * w_other - (s_all[e] - half_l[e])
        o_leave = s_co[hit] + 0.5 * w_ego - (s_self[hit] - half_l[ci])
        ahead = (e_leave > 0) & (o_leave > 0)
        rows, ci = rows[ahead], ci[ahead]
        e_raw, o_raw, e_leave, o_leave = e_raw[ahead], o_raw[ahead], e_leave[ahead], o_leave[ahead]
        ego_in_j = road_map.junction[ego_lane] >= 0
        obj_in_j = road_map.junction[states.lane[ci]] >= 0
        green = _has_green(road_map, np.concatenate([[ego_lane], states.lane[ci]]), lights)
        ego_p = (ego_in_j & ~obj_in_j) | ((ego_in_j == obj_in_j) & green[0] & ~green[1:])
        obj_p = (obj_in_j & ~ego_in_j) | ((ego_in_j == obj_in_j) & green[1:] & ~green[0])
        typ[rows] = np.where(
            ego_p,
            cs.INTERSECTION_EGO_PRIORITY,
            np.where(obj_p, cs.INTERSECTION_OBJECT_PRIORITY, cs.INTERSECTION_SAME_PRIORITY),
        )
        ip, ig = cs.intersection_relative_position(
            e_raw, states.length[e], o_raw, states.length[ci]
        )
        lon_pos[rows], lon_gap[rows] = ip, ig
        lat_pos[rows], lat_gap[rows] = cs.LAT_OVERLAP, 0.0
        ego_enter[rows] = np.maximum(e_raw, 0.0)
        ego_leave[rows] = np.maximum(e_leave, 0.0)
        other_enter[rows] = np.maximum(o_raw, 0.0)
        other_leave[rows] = np.maximum(o_leave, 0.0)
        other_lon[rows] = v[ci]
        other_lat[rows] = 0.0
        ego_correct[rows] = True
        other_correct[rows] = True

    ego_lon = max(float(lon_v[e]), 0.0)
    ego_lat = float(lat_v[e])
    return cs.Constellations.from_arrays(
        object_id=states.id[o],
        object_index=o,
        type=typ,
        lon_position=lon_pos,
        lon_distance_m=lon_gap,
        lat_position=lat_pos,
        lat_distance_m=lat_gap,
        ego_lon_speed_mps=np.full(m, ego_lon),
        ego_lat_speed_mps=np.where(np.isin(typ, cs.INTERSECTION_TYPES), 0.0, ego_lat),
        other_lon_speed_mps=other_lon,
        other_lat_speed_mps=other_lat,
        ego_in_correct_lane=ego_correct,
        other_in_correct_lane=other_correct,
        ego_enter_m=ego_enter,
        ego_leave_m=ego_leave,
        other_enter_m=other_enter,
        other_leave_m=other_leave,
    )
