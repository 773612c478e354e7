"""Lane geometry for the kernels, derived from any `RoadMap`: flat per-lane arrays, junction
conflict zones, and all-pairs routing (next hop and cheapest successor toward a destination).

`LaneGeometry.of(road_map)` is cached per road-map object; `LaneGeometry.kernel` is the named
tuple the numba kernels take.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

from sffaudit.log import RoadMap
from sffaudit.log.roadmap import TURN_LEFT, TURN_NONE, TURN_RIGHT, TURN_STRAIGHT

_LANE_CHANGE_COST_M = 15.0  # route cost of a lane change


def resample(poly: np.ndarray, spacing_m: float) -> np.ndarray:
    """Resample a dense polyline at uniform arc length (about `spacing_m`)."""
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-9])
    poly = poly[keep]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])
    n = max(2, int(np.ceil(s[-1] / spacing_m)) + 1)
    t = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(t, s, poly[:, 0]), np.interp(t, s, poly[:, 1])], axis=1)


class KernelGeometry(NamedTuple):
    """`LaneGeometry` as the numba kernels take it: one argument, fields by name.

    Per lane (L,): length [m], width [m], speed_limit [m/s], stop_s [m] (arc length of its stop
    line, -1 none) float64; left, right (neighbour lanes, -1 none), junction (-1 road lane),
    stop_signal (signal group, -1 none) int32; rank int8 (junction priority). lane_start (L + 1,)
    int64 first vertex of each lane; pts (P, 2) [m] and vertex_s (P,) [m] the centre-line vertices
    and their arc lengths; conflict (L, L) bool; zone_in / zone_out (L, L) [m]; next_hop and
    toward (L, L) int32 (see `LaneGeometry`)."""

    length: np.ndarray
    width: np.ndarray
    speed_limit: np.ndarray
    stop_s: np.ndarray
    left: np.ndarray
    right: np.ndarray
    junction: np.ndarray
    stop_signal: np.ndarray
    rank: np.ndarray
    lane_start: np.ndarray
    pts: np.ndarray
    vertex_s: np.ndarray
    conflict: np.ndarray
    zone_in: np.ndarray
    zone_out: np.ndarray
    next_hop: np.ndarray
    toward: np.ndarray


@dataclass(frozen=True, eq=False)
class LaneGeometry:
    """Flat per-lane arrays for the simulation kernels, derived from a RoadMap.

    pts (P, 2) and s (P,) as in the RoadMap; length (L,); stop_s (L,) arc length of the lane's
    stop line or -1; stop_signal (L,) its signal group or -1; rank (L,) int8 junction priority
    (straight 2 > right 1 > left 0; -1 for road lanes); conflict (L, L) bool for connectors of one
    junction that cross or merge; zone_in / zone_out (L, L): arc length on the row lane where the
    conflict zone with the column lane begins / ends [m]; next_hop (L, L) int32 next lane on the
    shortest route from the row lane to the column lane (-1 if equal or unreachable; a left/right
    neighbour means a lane change); route_cost_m (L, L); toward (L, L) int32 indexed
    [destination, lane]: the successor of `lane` on the cheapest way to the destination (its
    first successor if it is the destination; row-major per destination for cache locality).
    """

    pts: np.ndarray
    s: np.ndarray
    lane_start: np.ndarray
    length: np.ndarray
    width: np.ndarray
    speed_limit: np.ndarray
    left: np.ndarray
    right: np.ndarray
    succ_start: np.ndarray
    succ: np.ndarray
    junction: np.ndarray
    stop_s: np.ndarray
    stop_signal: np.ndarray
    rank: np.ndarray
    conflict: np.ndarray
    zone_in: np.ndarray
    zone_out: np.ndarray
    next_hop: np.ndarray
    route_cost_m: np.ndarray
    toward: np.ndarray

    @classmethod
    def of(cls, rm: RoadMap) -> LaneGeometry:
        """`from_road_map(rm)` with the defaults, cached for the last few road-map OBJECTS (a
        policy builds this at every reset, ~0.6 s; the worlds of one process share their map).
        RoadMap hashes by identity, so a map that is rebuilt gets its own."""
        return _geometry_of(rm)

    @classmethod
    def from_road_map(cls, rm: RoadMap, conflict_dist_m: float = 2.6) -> LaneGeometry:
        """Derive the geometry of `rm`; connectors closer than conflict_dist_m [m] conflict."""
        n = rm.n_lanes
        stop_s = np.full(n, -1.0)
        stop_signal = np.full(n, -1, dtype=np.int32)
        stop_s[rm.stop_lane] = rm.stop_s
        stop_signal[rm.stop_lane] = rm.stop_signal
        rank = np.full(n, -1, dtype=np.int8)
        rank[rm.turn == TURN_STRAIGHT] = 2
        rank[rm.turn == TURN_RIGHT] = 1
        rank[rm.turn == TURN_LEFT] = 0
        rank[(rm.junction >= 0) & (rm.turn == TURN_NONE)] = 1
        conflict, zin, zout = _conflicts(rm, conflict_dist_m)
        next_hop, cost = _routing(rm)
        return cls(
            pts=np.ascontiguousarray(rm.points),
            s=np.ascontiguousarray(rm.s),
            lane_start=rm.lane_start.astype(np.int64),
            length=rm.lane_length_m.copy(),
            width=rm.width_m.astype(np.float64),
            speed_limit=rm.speed_limit_mps.astype(np.float64),
            left=rm.left.astype(np.int32),
            right=rm.right.astype(np.int32),
            succ_start=rm.succ_start.astype(np.int64),
            succ=rm.succ.astype(np.int32),
            junction=rm.junction.astype(np.int32),
            stop_s=stop_s,
            stop_signal=stop_signal,
            rank=rank,
            conflict=conflict,
            zone_in=zin,
            zone_out=zout,
            next_hop=next_hop,
            route_cost_m=cost,
            toward=_toward(rm, cost),
        )

    @property
    def n_lanes(self) -> int:
        return int(self.length.shape[0])

    @cached_property
    def kernel(self) -> KernelGeometry:
        """The arrays the numba kernels take, as one named argument: contiguous read-only
        copies (one numba type whatever the source, so kernels compile once). Built once; the
        geometry must not change afterwards."""
        f64, i32 = np.float64, np.int32

        def frozen(a: np.ndarray, dtype) -> np.ndarray:
            out = np.array(a, dtype=dtype, order="C", copy=True)
            out.flags.writeable = False
            return out

        return KernelGeometry(
            length=frozen(self.length, f64),
            width=frozen(self.width, f64),
            speed_limit=frozen(self.speed_limit, f64),
            stop_s=frozen(self.stop_s, f64),
            left=frozen(self.left, i32),
            right=frozen(self.right, i32),
            junction=frozen(self.junction, i32),
            stop_signal=frozen(self.stop_signal, i32),
            rank=frozen(self.rank, np.int8),
            lane_start=frozen(self.lane_start, np.int64),
            pts=frozen(self.pts, f64),
            vertex_s=frozen(self.s, f64),
            conflict=frozen(self.conflict, np.bool_),
            zone_in=frozen(self.zone_in, f64),
            zone_out=frozen(self.zone_out, f64),
            next_hop=frozen(self.next_hop, i32),
            toward=frozen(self.toward, i32),
        )

    def route(self, lane: int, dest_lane: int, max_len: int = 256) -> np.ndarray:
        """(R,) int32 lane sequence from `lane` to `dest_lane` inclusive (lane changes appear as
        neighbour steps); just `[lane]` if equal, empty if unreachable."""
        out = [int(lane)]
        cur = int(lane)
        while cur != dest_lane and len(out) < max_len:
            cur = int(self.next_hop[cur, dest_lane])
            if cur < 0:
                return np.zeros(0, dtype=np.int32)
            out.append(cur)
        return np.array(out, dtype=np.int32)

    def pose(self, lane: np.ndarray, s_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Centre-line x, y [m] and heading [rad] at (lane, s), vectorised; each (M,)."""
        lane = np.asarray(lane, dtype=np.int64)
        s_m = np.clip(np.asarray(s_m, dtype=np.float64), 0.0, self.length[lane])
        lo, hi = self.lane_start[lane], self.lane_start[lane + 1] - 2
        n_seg = hi - lo + 1
        i = lo + np.minimum((s_m / self.length[lane] * n_seg).astype(np.int64), n_seg - 1)
        i = np.clip(i - (self.s[i] > s_m) + (self.s[np.minimum(i + 1, hi + 1)] < s_m), lo, hi)
        p0, p1 = self.pts[i], self.pts[i + 1]
        seg = p1 - p0
        f = (s_m - self.s[i]) / np.maximum(self.s[i + 1] - self.s[i], 1e-12)
        xy = p0 + seg * f[:, None]
        return xy[:, 0], xy[:, 1], np.arctan2(seg[:, 1], seg[:, 0])


@functools.lru_cache(maxsize=4)
def _geometry_of(rm: RoadMap) -> LaneGeometry:
    return LaneGeometry.from_road_map(rm)


def _toward(rm: RoadMap, cost: np.ndarray) -> np.ndarray:
    n = rm.n_lanes
    out = np.full((n, n), -1, dtype=np.int32)
    for a in range(n):
        succ = rm.successors(a)
        if succ.size == 0:
            continue
        c = cost[succ, :].copy()  # (k, n): cost from each successor to every destination
        c[np.arange(succ.size), succ] = 0.0
        out[:, a] = succ[np.argmin(c, axis=0)]
    return out


def _conflicts(
    rm: RoadMap, thr_m: float, merge_dist_m: float = 6.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Conflict matrix and zones between connectors of the same junction: pairs that come
    within `thr_m` of each other (within `merge_dist_m` if they exit onto the same road), except
    pairs leaving the same road, which run side by side or simply follow)."""
    n = rm.n_lanes
    conflict = np.zeros((n, n), dtype=bool)
    zin = np.zeros((n, n))
    zout = np.zeros((n, n))
    pred = np.full(n, -1)
    for ln in range(n):
        for t in rm.successors(ln):
            if rm.junction[t] >= 0:
                pred[t] = ln
    s_all = rm.s

    def same_road(p: int, q: int) -> bool:
        return p == q or rm.left[p] == q or rm.right[p] == q

    for J in np.unique(rm.junction[rm.junction >= 0]):
        conns = np.flatnonzero(rm.junction == J)
        for a in conns:
            pa, sa = rm.lane_points(a), s_all[rm.lane_start[a] : rm.lane_start[a + 1]]
            pa = _densify(pa)
            sa = np.linspace(sa[0], sa[-1], pa.shape[0])
            for b in conns:
                if a == b or same_road(pred[a], pred[b]):
                    continue
                pb = _densify(rm.lane_points(b))
                dist = np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=-1).min(axis=1)
                # Paths merging into neighbouring exit lanes: a long vehicle's rotated box
                # reaches into the other lane, so they conflict near the exit too.
                merge = same_road(int(rm.successors(a)[0]), int(rm.successors(b)[0]))
                close = dist < (merge_dist_m if merge else thr_m)
                if close.any():
                    conflict[a, b] = True
                    zin[a, b] = sa[close].min()
                    zout[a, b] = sa[close].max()
    return conflict, zin, zout


def _densify(p: np.ndarray, step_m: float = 0.5) -> np.ndarray:
    return resample(p, step_m) if p.shape[0] >= 2 else p


def _routing(rm: RoadMap) -> tuple[np.ndarray, np.ndarray]:
    """All-pairs shortest routes over successor edges (cost: the lane left behind) and lane
    change edges (a fixed penalty), by Floyd-Warshall with next-hop tracking."""
    n = rm.n_lanes
    cost = np.full((n, n), np.inf)
    nh = np.full((n, n), -1, dtype=np.int32)
    length = rm.lane_length_m
    for a in range(n):
        for b in rm.successors(a):
            cost[a, b] = length[a]
            nh[a, b] = b
        for b in (rm.left[a], rm.right[a]):
            if b >= 0 and rm.junction[a] < 0:
                cost[a, b] = _LANE_CHANGE_COST_M
                nh[a, b] = b
    np.fill_diagonal(cost, 0.0)
    for k in range(n):
        via = cost[:, k : k + 1] + cost[k : k + 1, :]
        better = via < cost
        cost = np.where(better, via, cost)
        nh = np.where(better, nh[:, k : k + 1], nh)
    np.fill_diagonal(nh, -1)
    return nh, cost


def strongly_connected(rm: RoadMap, with_lane_changes: bool = True) -> bool:
    """True if every lane can reach every other lane."""
    _, cost = _routing(rm) if with_lane_changes else _routing_no_lc(rm)
    return bool(np.all(np.isfinite(cost)))


def _routing_no_lc(rm: RoadMap) -> tuple[np.ndarray, np.ndarray]:
    bare = RoadMap(
        **{
            **{f: getattr(rm, f) for f in rm.__dataclass_fields__},
            "left": np.full(rm.n_lanes, -1, dtype=np.int32),
            "right": np.full(rm.n_lanes, -1, dtype=np.int32),
        }
    )
    return _routing(bare)
