"""The bundled town: 9 signalised 4-way crossroads in a 3x3 grid, 2 lanes per direction, the
border arms joined pairwise by loop roads so the lane graph is strongly connected.

`build_town(cfg)` returns a `sffaudit.log.RoadMap`; `LaneGeometry.from_road_map(road_map)`
precomputes what simulation needs from any RoadMap (flat arrays, junction conflict zones and an
all-pairs next-hop routing table), so a policy can rebuild it from the map in its observation.

Arms / directions are numbered 0 = east, 1 = north, 2 = west, 3 = south. A crossroad's signal
group `4 * junction + arm` governs the traffic arriving from that arm; `extra["signal_axis"]`
says 0 for north-south approaches and 1 for east-west ones.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

from sffaudit.log import RoadMap
from sffaudit.log.roadmap import TURN_LEFT, TURN_NONE, TURN_RIGHT, TURN_STRAIGHT
from simulator.config import TownConfig

_DIRS = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
_LANE_CHANGE_COST_M = 15.0
# Perimeter pairing of the 12 border arms, (col, row, arm): joined by loop roads.
_BORDER_PAIRS = (
    ((0, 0, 3), (1, 0, 3)),
    ((2, 0, 3), (2, 0, 0)),
    ((2, 1, 0), (2, 2, 0)),
    ((2, 2, 1), (1, 2, 1)),
    ((0, 2, 1), (0, 2, 2)),
    ((0, 1, 2), (0, 0, 2)),
)


def _bezier(p0, t0, p3, t3, k_m: float, n: int = 400) -> np.ndarray:
    """(n, 2) cubic Bezier from p0 leaving along unit t0 to p3 arriving along unit t3."""
    u = np.linspace(0.0, 1.0, n)[:, None]
    p1, p2 = p0 + k_m * t0, p3 - k_m * t3
    return (1 - u) ** 3 * p0 + 3 * (1 - u) ** 2 * u * p1 + 3 * (1 - u) * u**2 * p2 + u**3 * p3


def _resample(poly: np.ndarray, spacing_m: float) -> np.ndarray:
    """Resample a dense polyline at uniform arc length (about `spacing_m`)."""
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-9])
    poly = poly[keep]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])
    n = max(2, int(np.ceil(s[-1] / spacing_m)) + 1)
    t = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(t, s, poly[:, 0]), np.interp(t, s, poly[:, 1])], axis=1)


def _offset(axis: np.ndarray, off_m: float) -> np.ndarray:
    """Shift a dense polyline `off_m` to its right."""
    d = np.gradient(axis, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    right = np.stack([d[:, 1], -d[:, 0]], axis=1)
    return axis + off_m * right


def min_radius_m(poly: np.ndarray) -> float:
    """Smallest radius of curvature of a polyline [m] (inf for a straight line)."""
    d = np.diff(poly, axis=0)
    h = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    ds = 0.5 * (np.linalg.norm(d[1:], axis=1) + np.linalg.norm(d[:-1], axis=1))
    kappa = np.abs(np.diff(h)) / np.maximum(ds, 1e-9)
    return float(1.0 / kappa.max()) if kappa.size and kappa.max() > 1e-9 else float("inf")


def _loop_axis(pa, ta, pb, tb) -> np.ndarray:
    """Road axis of a border loop from pa (leaving along ta) to pb (arriving along tb); the
    Bezier control length is chosen to maximise the smallest radius."""
    best, best_r = None, -1.0
    for k in np.arange(30.0, 160.0, 5.0):
        c = _bezier(pa, ta, pb, tb, float(k))
        r = min_radius_m(c[::8])
        if r > best_r:
            best, best_r = c, r
    return best


def build_town(cfg: TownConfig | None = None) -> RoadMap:
    """The 3x3 town as a RoadMap (lanes sampled every `cfg.point_spacing_m`)."""
    cfg = cfg or TownConfig()
    w, h, B = cfg.lane_width_m, cfg.junction_half_m, cfg.block_m
    v_lim = cfg.speed_limit_kmh / 3.6
    centers = np.array([[i * B, j * B] for j in range(3) for i in range(3)], dtype=np.float64)

    def jid(i: int, j: int) -> int:
        return j * 3 + i

    lanes: list[np.ndarray] = []
    meta: list[dict] = []  # junction, turn
    in_lane: dict[tuple[int, int, int], int] = {}  # (junction, arm came from, k) -> lane
    out_lane: dict[tuple[int, int, int], int] = {}  # (junction, arm left by, k) -> lane

    def add(poly: np.ndarray, junction: int = -1, turn: int = TURN_NONE) -> int:
        lanes.append(_resample(poly, cfg.point_spacing_m))
        meta.append({"junction": junction, "turn": turn})
        return len(lanes) - 1

    # Internal roads between neighbouring crossroads, both directions, lane 0 = left (inner).
    for j in range(3):
        for i in range(3):
            for arm in (0, 1):  # east and north neighbour
                ni, nj = i + (arm == 0), j + (arm == 1)
                if ni > 2 or nj > 2:
                    continue
                for a_from, a_to, (ci, cj), (di, dj) in (
                    (arm, arm + 2, (i, j), (ni, nj)),
                    (arm + 2, arm, (ni, nj), (i, j)),
                ):
                    u = _DIRS[a_from]
                    r = np.array([u[1], -u[0]])
                    for k in range(2):
                        off = (k + 0.5) * w * r
                        p0 = centers[jid(ci, cj)] + u * h + off
                        p1 = centers[jid(di, dj)] - u * h + off
                        ln = add(np.stack([p0, p1]))
                        out_lane[(jid(ci, cj), a_from, k)] = ln
                        in_lane[(jid(di, dj), a_to, k)] = ln

    # Border loops: leave crossroad A by its border arm, come back into crossroad B.
    for (ia, ja, aa), (ib, jb, ab) in _BORDER_PAIRS:
        ca, cb = centers[jid(ia, ja)], centers[jid(ib, jb)]
        da, db = _DIRS[aa], _DIRS[ab]
        pa0, pa1 = ca + da * h, ca + da * (h + cfg.border_stub_m)
        pb0, pb1 = cb + db * h, cb + db * (h + cfg.border_stub_m)
        axis = np.concatenate(
            [
                np.linspace(pa0, pa1, 40, endpoint=False),
                _loop_axis(pa1, da, pb1, -db),
                np.linspace(pb1, pb0, 40)[1:],
            ]
        )
        for k in range(2):
            fwd = add(_offset(axis, (k + 0.5) * w))
            out_lane[(jid(ia, ja), aa, k)] = fwd
            in_lane[(jid(ib, jb), ab, k)] = fwd
            back = add(_offset(axis[::-1], (k + 0.5) * w))
            out_lane[(jid(ib, jb), ab, k)] = back
            in_lane[(jid(ia, ja), aa, k)] = back

    n_road = len(lanes)
    succ: list[list[int]] = [[] for _ in range(n_road)]
    # Connectors: straight from both lanes, left from the left lane, right from the right lane.
    for J in range(9):
        c = centers[J]
        for a in range(4):
            u_in = -_DIRS[a]
            r_in = np.array([u_in[1], -u_in[0]])
            for b, turn, ks in (
                ((a + 2) % 4, TURN_STRAIGHT, ((0, 0), (1, 1))),
                ((a + 3) % 4, TURN_LEFT, ((0, 0),)),
                ((a + 1) % 4, TURN_RIGHT, ((1, 1),)),
            ):
                u_out = _DIRS[b]
                r_out = np.array([u_out[1], -u_out[0]])
                for k_in, k_out in ks:
                    src, dst = in_lane[(J, a, k_in)], out_lane[(J, b, k_out)]
                    p0 = c - u_in * h + (k_in + 0.5) * w * r_in
                    p3 = c + u_out * h + (k_out + 0.5) * w * r_out
                    if turn == TURN_STRAIGHT:
                        poly = np.stack([p0, p3])
                    else:
                        chord = float(np.linalg.norm(p3 - p0))
                        poly = _bezier(p0, u_in, p3, u_out, 0.5523 * chord / np.sqrt(2.0))
                    ln = add(poly, J, turn)
                    succ.append([dst])
                    succ[src].append(ln)

    n = len(lanes)
    left = np.full(n, -1, dtype=np.int32)
    right = np.full(n, -1, dtype=np.int32)
    for (J, a, k), ln in out_lane.items():
        if k == 0:
            right[ln] = out_lane[(J, a, 1)]
        else:
            left[ln] = out_lane[(J, a, 0)]
    speed = np.full(n, v_lim)
    for ln, poly in enumerate(lanes):
        r = min_radius_m(poly)
        if np.isfinite(r):
            speed[ln] = min(v_lim, float(np.sqrt(cfg.turn_lateral_accel_mps2 * r)))

    stop_keys = sorted(in_lane.items(), key=lambda kv: kv[1])
    counts = np.array([p.shape[0] for p in lanes], dtype=np.int64)
    return RoadMap(
        points=np.concatenate(lanes),
        lane_start=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        width_m=np.full(n, w),
        speed_limit_mps=speed,
        left=left,
        right=right,
        succ_start=np.concatenate([[0], np.cumsum([len(s) for s in succ])]).astype(np.int64),
        succ=np.array([x for s in succ for x in s], dtype=np.int32),
        junction=np.array([m["junction"] for m in meta], dtype=np.int32),
        turn=np.array([m["turn"] for m in meta], dtype=np.int8),
        stop_lane=np.array([ln for _, ln in stop_keys], dtype=np.int32),
        stop_s=np.array(
            [
                float(np.sum(np.linalg.norm(np.diff(lanes[ln], axis=0), axis=1)))
                for _, ln in stop_keys
            ]
        ),
        stop_signal=np.array([4 * J + a for (J, a, _k), _ in stop_keys], dtype=np.int32),
        signal_junction=np.repeat(np.arange(9, dtype=np.int32), 4),
        junction_center=centers,
        junction_radius_m=np.full(9, h * np.sqrt(2.0)),
        name="sffaudit-town-3x3",
        extra={"signal_axis": [int(a % 2 == 0) for _ in range(9) for a in range(4)]},
    )


# ----------------------------------------------------------------------------- geometry
class KernelGeometry(NamedTuple):
    """`LaneGeometry` packed for the kernels (pass as `*packed`): lane_f (4, L) float64 rows
    length, width, speed_limit, stop_s; lane_i (4, L) int32 rows left, right, junction,
    stop_signal; rank (L,) int8; lane_start (L + 1,) int64; pts (P, 2); s (P,); conflict (L, L)
    bool; zones (2, L, L) zone_in, zone_out [m]; hops (2, L, L) int32 next_hop, toward."""

    lane_f: np.ndarray
    lane_i: np.ndarray
    rank: np.ndarray
    lane_start: np.ndarray
    pts: np.ndarray
    s: np.ndarray
    conflict: np.ndarray
    zones: np.ndarray
    hops: np.ndarray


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
    def packed(self) -> KernelGeometry:
        """The arrays the numba kernels take, stacked into few arguments (numba's call cost
        grows with the argument count). Built once; the geometry must not change afterwards."""
        return KernelGeometry(
            lane_f=np.ascontiguousarray(
                np.stack([self.length, self.width, self.speed_limit, self.stop_s]), np.float64
            ),
            lane_i=np.ascontiguousarray(
                np.stack([self.left, self.right, self.junction, self.stop_signal]), np.int32
            ),
            rank=np.ascontiguousarray(self.rank, np.int8),
            lane_start=np.ascontiguousarray(self.lane_start, np.int64),
            pts=np.ascontiguousarray(self.pts, np.float64),
            s=np.ascontiguousarray(self.s, np.float64),
            conflict=np.ascontiguousarray(self.conflict, np.bool_),
            zones=np.ascontiguousarray(np.stack([self.zone_in, self.zone_out]), np.float64),
            hops=np.ascontiguousarray(np.stack([self.next_hop, self.toward]), np.int32),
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
    return _resample(p, step_m) if p.shape[0] >= 2 else p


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
