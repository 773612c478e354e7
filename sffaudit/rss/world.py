"""Lane-based RSS world model from our data contract: ActorStates + RoadMap -> Constellations.

The frame is the ego's lane followed by its route (see `frames.lane_chain`) as one centre-line
polyline, extended straight before its start and after its end. Every other actor within
`range_m` of the ego is related to it in two ways, the second one winning:
- by heading, in the frame: within 45 deg of the frame and within `corridor_m` laterally: same
  direction; beyond 135 deg and within the corridor: opposite direction (the other is in its
  correct lane when it is left of the ego's same-direction lanes, the ego when it is not);
- by **lane conflict** (ad-rss's intersection constellations): when one of the actor's lanes
  (the lane it just left, its lane, and every successor of it: its intent is not in the states,
  so each connector it may take counts, as ad-rss scenes take every route of an object)
  crosses or merges with one of the ego's lanes (the lane it just left, then its frame's lanes)
  per `conflicts.ConflictTables`, and neither has left that conflict area yet, the row is an
  intersection row about the first such area on the ego's way. The conflict area is the
  overlap of the two lane polygons; each vehicle's distances to enter (zone start - front
  bumper) and to leave it (zone end - rear bumper) run along its own lanes; the longitudinal
  position is intersection-centric (the one closer to its entry is
  "in front"); laterally both overlap, lateral speeds 0.
- Priority (ego has / object has / same priority): who may go decides, then right of way.
  A vehicle may go when it is already on the conflict lane (or just left it) inside a junction,
  or when the lane before the conflict lane shows green at its stop line (or has no signalised
  stop line, or no lights are given). If exactly one may go, it has priority; otherwise the
  higher-ranked lane (straight > right turn > left turn) has it; equal ranks: same priority.
- everything else (and everything beyond `range_m`): not relevant.
Relevance is thus decided by the lanes, not by a distance ranking: a car on a conflicting
connector is relevant however far it is within `range_m`, a car close by on a lane that does
not conflict is not (unless same / opposite direction).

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
    EgoFrame,
    MapLights,
    RowFrame,
    classify,
    mark_conflicts,
)


@dataclass(frozen=True, eq=False)
class EgoSteps:
    """The ego at T steps, every array (T,): pose [m, rad], speed [m/s], box [m], lane (>= 0,
    resolved), frame id in the `WorldCache`, prev_lane the lane driven before (-1 unknown)."""

    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    speed: np.ndarray
    length: np.ndarray
    width: np.ndarray
    lane: np.ndarray
    frame: np.ndarray
    prev_lane: np.ndarray


@dataclass(frozen=True, eq=False)
class ObjectRows:
    """R (step, object) rows: `step` (R,) row into EgoSteps, id / index (the object's row in
    ActorStates or column in a StateSeries), pose, speed, box, lane (-1 unknown), prev_lane
    (the lane driven before, -1 unknown)."""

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
    prev_lane: np.ndarray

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
    rf = RowFrame(
        rows.step,
        s,
        d,
        h,
        rows.x,
        rows.y,
        rows.yaw,
        rows.speed,
        rows.length,
        rows.width,
        rows.lane,
        rows.prev_lane,
    )
    ef = EgoFrame(
        e_s,
        e_d,
        e_h,
        ego.x,
        ego.y,
        ego.yaw,
        ego.speed,
        ego.length,
        ego.width,
        ego.lane,
        left_ext,
        ego.frame,
        ego.prev_lane,
    )
    rel = classify(rf, ef, corridor_m, range_m, cs.LON_CODE, cs.LAT_CODE)
    sig = (
        np.zeros((0, 0), np.int8)
        if sig_state is None
        else np.ascontiguousarray(sig_state, dtype=np.int8)
    )
    ml = MapLights(sig, cache.stop_start, cache.stop_of_lane, cache.stop_signal)
    mark_conflicts(
        rf, ef, cache.frame_lanes(), cache.conflicts, ml, cache.lane_points, rel, cs.LON_CODE
    )
    return cs.Constellations(
        object_id=rows.id,
        object_index=rows.index,
        type=rel.typ,
        lon_position=rel.lon_pos,
        lon_distance_m=rel.lon_gap,
        lat_position=rel.lat_pos,
        lat_distance_m=rel.lat_gap,
        ego_lon_speed_min_mps=rel.ego_lon,
        ego_lon_speed_max_mps=rel.ego_lon,
        ego_lat_speed_min_mps=rel.ego_lat,
        ego_lat_speed_max_mps=rel.ego_lat,
        other_lon_speed_min_mps=rel.o_lon,
        other_lon_speed_max_mps=rel.o_lon,
        other_lat_speed_min_mps=rel.o_lat,
        other_lat_speed_max_mps=rel.o_lat,
        ego_in_correct_lane=rel.ego_ok,
        other_in_correct_lane=rel.o_ok,
        ego_enter_m=rel.e_enter,
        ego_leave_m=rel.e_leave,
        other_enter_m=rel.o_enter,
        other_leave_m=rel.o_leave,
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
    previous_lanes: np.ndarray | None = None,
) -> cs.Constellations:
    """One constellation per other actor (M = N - 1 rows, in actor order).

    states: all N actors; ego_index: the ego's row; ego_route_lanes: optional planned lanes;
    lights: optional signal states (intersection priority); corridor_m: lateral reach [m] of
    same/opposite-direction constellations; range_m: actors farther than this [m] from the ego
    are not relevant; cache: a `WorldCache` of `road_map` to reuse between steps; only_near:
    keep only the rows within `range_m` (the others are not relevant anyway); previous_lanes:
    (N,) the lane each actor drove before its current one (-1 unknown;
    `Observation.previous_lane`), None: all unknown.
    """
    n = states.n
    if not 0 <= ego_index < n:
        raise InvalidStateError(f"ego_index {ego_index} is not a row of the {n} actor states.")
    if cache is None or cache.road_map is not road_map:
        cache = WorldCache.of(road_map)
    e = ego_index
    lane = resolve_ego_lane(
        road_map, int(states.lane[e]), float(states.x[e]), float(states.y[e]), float(states.yaw[e])
    )
    route = () if ego_route_lanes is None else tuple(np.asarray(ego_route_lanes).tolist())
    fid = cache.frame_id(lane, route)
    ego = EgoSteps(
        states.x[e : e + 1],
        states.y[e : e + 1],
        states.yaw[e : e + 1],
        states.speed[e : e + 1],
        states.length[e : e + 1],
        states.width[e : e + 1],
        np.array([lane], np.int64),
        np.array([fid], np.int64),
        _lanes_of(previous_lanes, n)[e : e + 1],
    )
    if only_near:
        keep = np.hypot(states.x - states.x[e], states.y - states.y[e]) <= range_m
        keep[e] = False
        o = np.flatnonzero(keep)
    else:
        o = np.delete(np.arange(n), e)
    rows = ObjectRows(
        np.zeros(o.size, np.int64),
        states.id[o],
        o,
        states.x[o],
        states.y[o],
        states.yaw[o],
        states.speed[o],
        states.length[o],
        states.width[o],
        states.lane[o].astype(np.int64),
        _lanes_of(previous_lanes, n)[o],
    )
    sig = None
    if lights is not None:
        sig = cache.signal_states(lights.ids, np.asarray(lights.state)[None])
    return constellation_batch(cache, ego, rows, sig, corridor_m, range_m)


def _lanes_of(lanes: np.ndarray | None, n: int) -> np.ndarray:
    """(n,) int64 lanes, all -1 (unknown) for None."""
    if lanes is None:
        return np.full(n, -1, np.int64)
    return np.asarray(lanes, dtype=np.int64)
