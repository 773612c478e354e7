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
(step, object) pairs, each step has its frame; the numba kernels (`world_kernels`) do the
per-row geometry.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sffaudit.errors import InvalidStateError
from sffaudit.log import ActorStates, RoadMap, TrafficLights
from sffaudit.rss import constellation as cs
from sffaudit.rss.frames import WorldCache, project
from sffaudit.rss.world_kernels import (
    Crossings,
    EgoFrame,
    MapLights,
    RowFrame,
    classify,
    mark_intersections,
)

BEHIND_PATH_START_M = 10.0  # a crossing this far behind an object on its own path is ignored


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
    rf = RowFrame(rows.step, s, d, h, rows.x, rows.y, rows.yaw, rows.speed, rows.length,
                  rows.width, rows.lane)
    ef = EgoFrame(e_s, e_d, e_h, ego.x, ego.y, ego.yaw, ego.speed, ego.length, ego.width,
                  ego.lane, left_ext)
    rel = classify(rf, ef, corridor_m, range_m, cs.LON_CODE, cs.LAT_CODE)

    ci = np.flatnonzero(rel.cand)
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
            cr = Crossings(np.concatenate(hit_rows), np.concatenate(hit_ce),
                           np.concatenate(hit_co), np.concatenate(hit_self))
            ml = MapLights(rm.width_m, cache.lane_in_junction, sig, cache.stop_start,
                           cache.stop_of_lane, cache.stop_signal)
            mark_intersections(cr, rf, ef, ml, rel, cs.LON_CODE)
    return cs.Constellations(
        object_id=rows.id, object_index=rows.index, type=rel.typ, lon_position=rel.lon_pos,
        lon_distance_m=rel.lon_gap, lat_position=rel.lat_pos, lat_distance_m=rel.lat_gap,
        ego_lon_speed_min_mps=rel.ego_lon, ego_lon_speed_max_mps=rel.ego_lon,
        ego_lat_speed_min_mps=rel.ego_lat, ego_lat_speed_max_mps=rel.ego_lat,
        other_lon_speed_min_mps=rel.o_lon, other_lon_speed_max_mps=rel.o_lon,
        other_lat_speed_min_mps=rel.o_lat, other_lat_speed_max_mps=rel.o_lat,
        ego_in_correct_lane=rel.ego_ok, other_in_correct_lane=rel.o_ok, ego_enter_m=rel.e_enter,
        ego_leave_m=rel.e_leave, other_enter_m=rel.o_enter, other_leave_m=rel.o_leave,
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
