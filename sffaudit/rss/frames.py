"""Geometry the lane-based RSS world model reuses from step to step, cached per road map.

- a **frame**: the ego's lane followed by its route ahead (successor lanes; beyond the route, or
  after the first step that is not a successor, the straightest successor) as one centre-line
  polyline of `horizon_m` from the start of the ego's lane, through the junction at its end at
  least; it changes only when the ego's lane or route does, so a run of steps shares one frame;
- the frames' lanes and where each starts on its frame, as flat arrays for the kernels
  (`frame_lanes`), and the road map's lane conflicts (`conflicts`, from `rss.conflicts`);
- the **projection** of points onto a polyline (`project`): arc length, offset and heading.

`WorldCache` is an explicit object (held by a policy for a run, or built by the replay for one
log), never module state. Polylines are float64 (K, 2) with per-segment arrays for the kernels.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from sffaudit.log import LightState, RoadMap
from sffaudit.log.roadmap import TURN_STRAIGHT
from sffaudit.rss.conflicts import ConflictKernel, ConflictTables


@dataclass(frozen=True, eq=False)
class Polyline:
    """points (K, 2) [m]; per segment (K-1,): start x/y, direction dx/dy, length, start arc
    length s0 [m], heading [rad]; on_junction (K-1,) bool. block_x/y/r (B,) [m]: a disc
    holding each run of `BLOCK_SEGMENTS` inner segments (1..K-3), for the projection's
    pruning."""

    points: np.ndarray
    ax: np.ndarray
    ay: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    length: np.ndarray
    s0: np.ndarray
    heading: np.ndarray
    on_junction: np.ndarray
    block_x: np.ndarray
    block_y: np.ndarray
    block_r: np.ndarray

    @classmethod
    def of(cls, points: np.ndarray, on_junction: np.ndarray) -> Polyline:
        a = points[:-1]
        d = np.diff(points, axis=0)
        seg_len = np.linalg.norm(d, axis=1)
        s0 = np.concatenate([[0.0], np.cumsum(seg_len)])[:-1]
        bx, by, br = _segment_blocks(np.ascontiguousarray(points, dtype=np.float64))
        return cls(
            points,
            np.ascontiguousarray(a[:, 0]),
            np.ascontiguousarray(a[:, 1]),
            np.ascontiguousarray(d[:, 0]),
            np.ascontiguousarray(d[:, 1]),
            seg_len,
            s0,
            np.arctan2(d[:, 1], d[:, 0]),
            on_junction,
            bx,
            by,
            br,
        )


BLOCK_SEGMENTS = 16


@njit(cache=True)
def _segment_blocks(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centre and radius [m] of a disc around each block of BLOCK_SEGMENTS inner segments
    (segments 1..K-3; the first and last ones extend to infinity and are never pruned). A
    segment lies in the hull of its end points, so the disc around the block's points holds
    all of it."""
    n_inner = max(points.shape[0] - 3, 0)
    n_blocks = (n_inner + BLOCK_SEGMENTS - 1) // BLOCK_SEGMENTS
    bx, by, br = np.zeros(n_blocks), np.zeros(n_blocks), np.zeros(n_blocks)
    for b in range(n_blocks):
        lo = 1 + b * BLOCK_SEGMENTS
        hi = min(lo + BLOCK_SEGMENTS, 1 + n_inner)  # points lo..hi hold segments lo..hi-1
        x0, x1, y0, y1 = np.inf, -np.inf, np.inf, -np.inf
        for q in range(lo, hi + 1):
            x0, x1 = min(x0, points[q, 0]), max(x1, points[q, 0])
            y0, y1 = min(y0, points[q, 1]), max(y1, points[q, 1])
        cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        r2 = 0.0
        for q in range(lo, hi + 1):
            r2 = max(r2, (points[q, 0] - cx) ** 2 + (points[q, 1] - cy) ** 2)
        bx[b], by[b], br[b] = cx, cy, math.sqrt(r2)
    return bx, by, br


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
    segments in order, but blocks of `block` inner segments whose disc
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


def project(line: Polyline, x: np.ndarray, y: np.ndarray):
    """(s, d, heading) of points (M,) on `line` (see `_project`)."""
    return _project(
        line.ax,
        line.ay,
        line.dx,
        line.dy,
        line.length,
        line.s0,
        line.heading,
        line.block_x,
        line.block_y,
        line.block_r,
        BLOCK_SEGMENTS,
        np.ascontiguousarray(x, dtype=np.float64),
        np.ascontiguousarray(y, dtype=np.float64),
    )


def straightest_successor(road_map: RoadMap, lane: int) -> int:
    """The successor marked straight, else the first one; -1 at a dead end."""
    succ = road_map.successors(lane)
    if succ.size == 0:
        return -1
    straight = succ[road_map.turn[succ] == TURN_STRAIGHT]
    return int(straight[0]) if straight.size else int(succ[0])


def lane_chain(
    road_map: RoadMap, lane: int, route: tuple[int, ...], horizon_m: float, max_lanes: int = 12
) -> tuple[int, ...]:
    """`lane`, then the route's lanes while each is a successor of the last, then straightest
    successors, until `horizon_m` [m] from the start of `lane` or `max_lanes` lanes; but at
    least one lane after `lane`, and never ending on a junction connector (so the junction at
    the end of a long lane is in the frame, with the lane after it)."""
    rest = list(route)
    if lane in rest:
        rest = rest[rest.index(lane) + 1 :]
    lanes = [int(lane)]
    length = float(road_map.lane_length_m[lane])
    while len(lanes) < max_lanes:
        if length >= horizon_m and len(lanes) > 1 and road_map.junction[lanes[-1]] < 0:
            break
        succ = road_map.successors(lanes[-1])
        if succ.size == 0:
            break
        if rest and rest[0] in succ.tolist():
            nxt = int(rest.pop(0))
        else:
            rest = []
            nxt = straightest_successor(road_map, lanes[-1])
        lanes.append(nxt)
        length += float(road_map.lane_length_m[nxt])
    return tuple(lanes)


def chain_polyline(road_map: RoadMap, lanes: tuple[int, ...]) -> Polyline:
    """The lanes' centre lines joined into one polyline (shared end points once)."""
    pts, junc = [], []
    for k, lane in enumerate(lanes):
        p = road_map.lane_points(lane)
        if k and np.allclose(p[0], pts[-1][-1]):
            p = p[1:]
        pts.append(p)
        junc.append(np.full(p.shape[0], road_map.junction[lane] >= 0))
    points = np.concatenate(pts)
    on_junction = np.concatenate(junc)[1:]
    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-9])
    return Polyline.of(points[keep], on_junction[keep[1:]])


def left_extent_m(road_map: RoadMap, lane: int) -> float:
    """Distance from the lane centre to the left edge of its same-direction lanes [m]."""
    ext = 0.5 * float(road_map.width_m[lane])
    cur, hops = lane, 0
    while road_map.left[cur] >= 0 and hops < 8:
        cur = int(road_map.left[cur])
        ext += float(road_map.width_m[cur])
        hops += 1
    return ext


@dataclass(frozen=True, eq=False)
class Frame:
    """The ego frame: lanes, polyline, the ego lane's left extent [m] and width [m]; lane_s0
    (len(lanes),) [m] the arc length on the frame where each lane starts."""

    lanes: tuple[int, ...]
    line: Polyline
    lane_s0: np.ndarray
    left_extent_m: float
    ego_lane_width_m: float


class FrameLanes(NamedTuple):
    """Every frame's lanes, CSR: frame f holds lanes[start[f]:start[f+1]], each beginning at
    arc length s0 [m] on the frame (start (F+1,) int64, lanes (K,) int64, s0 (K,) float64)."""

    start: np.ndarray
    lanes: np.ndarray
    s0: np.ndarray


class LanePoints(NamedTuple):
    """The road map's centre lines for projecting an object onto its own lane: points (P, 2)
    [m], lane_start (L+1,) int64, s (P,) [m] arc length of each vertex on its lane; the discs
    of each lane's inner segments in blocks of `BLOCK_SEGMENTS` (as `Polyline`'s), CSR:
    lane l owns blocks block_start[l]:block_start[l+1] with centres block_x/y, radii block_r
    [m]."""

    points: np.ndarray
    lane_start: np.ndarray
    s: np.ndarray
    block_start: np.ndarray
    block_x: np.ndarray
    block_y: np.ndarray
    block_r: np.ndarray


class WorldCache:
    """Frames and the lane tables of one road map, built on first use."""

    @classmethod
    def of(cls, road_map: RoadMap) -> WorldCache:
        """A cache of `road_map` with the default reach, shared by everyone who asks for the
        same road-map OBJECT (the audit of each log of one town reuses the frames, paths and
        crossings already built; they depend on the map alone)."""
        return _shared_cache(road_map)

    def __init__(self, road_map: RoadMap, horizon_m: float = 200.0):
        self.road_map = road_map
        self.horizon_m = horizon_m
        self.frames: list[Frame] = []
        self._frame_ids: dict[tuple[int, ...], int] = {}
        self._frame_of_route: dict[tuple[int, ...], int] = {}
        self._frame_lanes: FrameLanes | None = None
        rm = road_map
        # stop lines per lane (CSR) for "the lane's stop line shows green"
        order = np.argsort(rm.stop_lane, kind="stable")
        self.stop_of_lane = order.astype(np.int64)
        counts = (
            np.bincount(rm.stop_lane, minlength=rm.n_lanes)
            if rm.stop_lane.size
            else (np.zeros(rm.n_lanes, dtype=np.int64))
        )
        self.stop_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self.stop_signal = rm.stop_signal.astype(np.int64)
        self.n_signals = int(rm.signal_junction.shape[0])
        self._signal_ids = np.arange(self.n_signals)
        self._identity_ids: object = None  # the last light_ids array found to be the identity

    def left_extents(self, frame_ids: np.ndarray) -> np.ndarray:
        """(T,) left extent [m] of each step's frame."""
        if frame_ids.shape[0] == 1:
            return np.array([self.frames[int(frame_ids[0])].left_extent_m])
        return np.array([f.left_extent_m for f in self.frames])[frame_ids]

    def frame_id(self, ego_lane: int, route: tuple[int, ...]) -> int:
        """Id of the frame for the ego on `ego_lane` with `route` ahead (lanes)."""
        key = (int(ego_lane), *route)
        fid = self._frame_of_route.get(key)
        if fid is not None:
            return fid
        lanes = lane_chain(self.road_map, int(ego_lane), route, self.horizon_m)
        fid = self._frame_ids.get(lanes)
        if fid is None:
            fid = len(self.frames)
            rm = self.road_map
            s0 = np.concatenate([[0.0], np.cumsum(rm.lane_length_m[list(lanes)])[:-1]])
            self.frames.append(
                Frame(
                    lanes,
                    chain_polyline(rm, lanes),
                    s0,
                    left_extent_m(rm, lanes[0]),
                    float(rm.width_m[lanes[0]]),
                )
            )
            self._frame_ids[lanes] = fid
        self._frame_of_route[key] = fid
        return fid

    def frame_lanes(self) -> FrameLanes:
        """`FrameLanes` of all frames built so far (rebuilt when a frame was added)."""
        fl = self._frame_lanes
        if fl is None or fl.start.shape[0] != len(self.frames) + 1:
            counts = [len(f.lanes) for f in self.frames]
            fl = FrameLanes(
                np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
                np.array([ln for f in self.frames for ln in f.lanes], dtype=np.int64),
                np.concatenate([f.lane_s0 for f in self.frames]) if self.frames else np.zeros(0),
            )
            self._frame_lanes = fl
        return fl

    @functools.cached_property
    def lane_points(self) -> LanePoints:
        """The road map's centre lines as `LanePoints` (contiguous float64 / int64)."""
        rm = self.road_map
        pts = np.ascontiguousarray(rm.points, dtype=np.float64)
        blocks = [
            _segment_blocks(np.ascontiguousarray(rm.lane_points(a), dtype=np.float64))
            for a in range(rm.n_lanes)
        ]
        counts = [b[0].shape[0] for b in blocks]
        return LanePoints(
            pts,
            rm.lane_start.astype(np.int64),
            np.ascontiguousarray(rm.s, np.float64),
            np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
            *(np.concatenate([b[q] for b in blocks]) for q in range(3)),
        )

    @functools.cached_property
    def conflicts(self) -> ConflictKernel:
        """The road map's lane conflicts and zones (`rss.conflicts`), built on first use."""
        return ConflictTables.of(self.road_map).kernel

    def signal_states(self, light_ids: np.ndarray, light_state: np.ndarray) -> np.ndarray:
        """(T, n_signals) int8 states by signal id (OFF where unknown) from (T, G) states of
        the groups `light_ids` (G,)."""
        light_state = np.atleast_2d(np.asarray(light_state))
        if light_ids is self._identity_ids or (
            len(light_ids) == self.n_signals == light_state.shape[1]
            and np.array_equal(light_ids, self._signal_ids)
        ):  # the usual case: one group per signal id, in id order (the same array each step)
            self._identity_ids = light_ids
            return light_state.astype(np.int8)
        out = np.full((light_state.shape[0], self.n_signals), LightState.OFF, dtype=np.int8)
        ids = np.asarray(light_ids, dtype=np.int64)
        ok = (ids >= 0) & (ids < self.n_signals)
        out[:, ids[ok]] = light_state[:, ok]
        return out


@functools.lru_cache(maxsize=4)
def _shared_cache(road_map: RoadMap) -> WorldCache:
    return WorldCache(road_map)  # RoadMap hashes by identity
