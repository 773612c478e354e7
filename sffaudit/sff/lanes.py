"""Resampled lane centre lines and the lane frame used by `brake-along-lane`.

Every lane is resampled at a uniform step h_l <= `lane_step_m`, so a pose at arc length s is pure
index arithmetic: segment k = floor(s / h_l), fraction u = s / h_l - k. The lane frame is the
"bisector frame": vertex k carries the unit normal N_k of the bisector of its two segments and
the (per-lane unwrapped) heading H_k of that bisector; inside a segment both are interpolated
linearly, so a point with lane coordinates (s, d) is

    P(s, d) = C_k + u (C_{k+1} - C_k) + d (N_k + u (N_{k+1} - N_k)),   heading H(s) = lerp(H_k).

The inverse map (`to_frame`) solves the same equation exactly (a quadratic in u inside the
segment found by bisection over the vertex bisector lines), so forward and inverse agree to
rounding: an actor that executes its procedure is re-projected onto the very (s, d) its claim
predicted. That exactness is what the SFF theorem test relies on. Past the lane ends the frame
is extended straight along the end segments with constant normal.

Works for numpy arrays and (differentiably in s, d, x, y) for `dual.Dual`s.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from sffaudit.log.roadmap import RoadMap
from sffaudit.sff._xp import wrap_angle
from sffaudit.sff.dual import primal


@dataclass(frozen=True, eq=False)
class LaneTable:
    """Resampled lanes. L lanes, V resampled vertices.

    vstart (L+1,) int64 vertex offsets; step_m (L,) resampling step [m]; n_seg (L,) segments;
    length_m (L,) [m]; C (V, 2) vertices [m]; N (V, 2) unit left normals of the vertex
    bisectors; T (V, 2) unit bisector tangents; H (V,) bisector heading [rad], unwrapped per
    lane; next_lane (L,) default successor (smallest heading change, -1 at dead ends);
    chain (L, M) default path from each lane (-1 padded); road_map: the source map.
    """

    vstart: np.ndarray
    step_m: np.ndarray
    n_seg: np.ndarray
    length_m: np.ndarray
    C: np.ndarray
    N: np.ndarray
    T: np.ndarray
    H: np.ndarray
    next_lane: np.ndarray
    chain: np.ndarray
    road_map: RoadMap

    @property
    def n_lanes(self) -> int:
        return int(self.n_seg.shape[0])

    @cached_property
    def max_bisect_iters(self) -> int:
        return int(np.ceil(np.log2(max(int(self.n_seg.max()), 1) + 1))) + 1


def build_lane_table(road_map: RoadMap, lane_step_m: float = 0.5, path_lanes: int = 8) -> LaneTable:
    """Resample every lane of `road_map` at a uniform step <= `lane_step_m` [m]."""
    length = road_map.lane_length_m.astype(np.float64)
    n_seg = np.maximum(np.ceil(length / lane_step_m - 1e-9).astype(np.int64), 1)
    step = np.maximum(length, 1e-6) / n_seg
    vstart = np.concatenate([[0], np.cumsum(n_seg + 1)]).astype(np.int64)
    lane_of_v = np.repeat(np.arange(road_map.n_lanes), n_seg + 1)
    k_of_v = np.arange(vstart[-1]) - vstart[lane_of_v]
    x, y, _ = road_map.pose_at(lane_of_v, k_of_v * step[lane_of_v])
    C = np.stack([x, y], axis=1)
    T = np.zeros_like(C)
    H = np.zeros(C.shape[0])
    for lane in range(road_map.n_lanes):
        a, b = vstart[lane], vstart[lane + 1]
        seg = np.diff(C[a:b], axis=0)
        seg /= np.maximum(np.linalg.norm(seg, axis=1, keepdims=True), 1e-12)
        tan = np.concatenate([seg[:1], seg[:-1] + seg[1:], seg[-1:]], axis=0)
        tan /= np.maximum(np.linalg.norm(tan, axis=1, keepdims=True), 1e-12)
        T[a:b] = tan
        H[a:b] = np.unwrap(np.arctan2(tan[:, 1], tan[:, 0]))
    N = np.stack([-T[:, 1], T[:, 0]], axis=1)
    next_lane = _default_successors(road_map, H, vstart)
    chain = np.full((road_map.n_lanes, path_lanes), -1, dtype=np.int64)
    chain[:, 0] = np.arange(road_map.n_lanes)
    for j in range(1, path_lanes):
        prev = chain[:, j - 1]
        chain[:, j] = np.where(prev >= 0, next_lane[np.maximum(prev, 0)], -1)
    return LaneTable(vstart, step, n_seg, length, C, N, T, H, next_lane, chain, road_map)


def _default_successors(road_map: RoadMap, H: np.ndarray, vstart: np.ndarray) -> np.ndarray:
    """Per lane the successor whose start heading differs least from the lane's end heading."""
    out = np.full(road_map.n_lanes, -1, dtype=np.int64)
    for lane in range(road_map.n_lanes):
        succ = road_map.successors(lane)
        if succ.size == 0:
            continue
        end_h = H[vstart[lane + 1] - 1]
        change = np.abs(wrap_angle(H[vstart[succ]] - end_h))
        out[lane] = int(succ[np.argmin(change)])
    return out


def as_lane_table(road_map: RoadMap | LaneTable | None, lane_step_m: float, path_lanes: int
                  ) -> LaneTable | None:
    """Pass a `LaneTable` through, build one from a `RoadMap`; the tables of the last few
    road-map objects are kept (the audits of one town's logs share one map object)."""
    if road_map is None or isinstance(road_map, LaneTable):
        return road_map
    return _cached_table(road_map, float(lane_step_m), int(path_lanes))


@functools.lru_cache(maxsize=4)
def _cached_table(road_map: RoadMap, lane_step_m: float, path_lanes: int) -> LaneTable:
    return build_lane_table(road_map, lane_step_m, path_lanes)  # RoadMap hashes by identity


def frame_pose(lt: LaneTable, lane: Any, s: Any, d: Any) -> tuple[Any, Any, Any]:
    """Forward map: lane coordinates -> world pose. lane (...) int, s, d (...) [m].

    Returns x, y [m] and heading H(s) [rad].
    """
    h = lt.step_m[lane]
    nseg = lt.n_seg[lane]
    f = s / h
    k = np.clip(np.floor(f), 0, None).astype(np.int64)  # floor: a plain array for a Dual
    k = np.minimum(k, nseg - 1)
    u = f - k
    uc = np.clip(u, 0.0, 1.0)
    i = lt.vstart[lane] + k
    C, N, H = lt.C, lt.N, lt.H
    c0, c1, n0, n1 = C[i], C[i + 1], N[i], N[i + 1]
    nx = n0[..., 0] + uc * (n1[..., 0] - n0[..., 0])
    ny = n0[..., 1] + uc * (n1[..., 1] - n0[..., 1])
    x = c0[..., 0] + u * (c1[..., 0] - c0[..., 0]) + d * nx
    y = c0[..., 1] + u * (c1[..., 1] - c0[..., 1]) + d * ny
    heading = H[i] + uc * (H[i + 1] - H[i])
    return x, y, heading


def frame_curvature(lt: LaneTable, lane: np.ndarray, s: np.ndarray) -> np.ndarray:
    """dH/ds [1/m] of the lane frame at (lane, s), numpy."""
    h = lt.step_m[lane]
    k = np.clip(np.floor(s / h).astype(np.int64), 0, lt.n_seg[lane] - 1)
    i = lt.vstart[lane] + k
    return (lt.H[i + 1] - lt.H[i]) / h


def to_frame(lt: LaneTable, lane: Any, x: Any, y: Any) -> tuple[Any, Any, Any]:
    """Inverse map: world point -> (s, d, H(s)) in the frame of `lane` (exact inverse of
    `frame_pose`). lane (M,) int >= 0; x, y (M,) [m]. Differentiable in x, y (`dual.Dual`)."""
    C, T, N = lt.C, lt.T, lt.N
    v0 = lt.vstart[lane]
    nseg = lt.n_seg[lane]
    xd, yd = primal(x), primal(y)  # the segment search needs no tangents
    lo = np.zeros_like(nseg)
    hi = nseg - 1
    for _ in range(lt.max_bisect_iters):  # largest k with (P - C_k) . T_k >= 0
        mid = (lo + hi + 1) // 2
        j = v0 + mid
        g = (xd - C[j][..., 0]) * T[j][..., 0] + (yd - C[j][..., 1]) * T[j][..., 1]
        ok = g >= 0
        lo = np.where(ok, mid, lo)
        hi = np.where(ok, hi, mid - 1)
        hi = np.maximum(hi, lo)
    k = lo
    i = v0 + k
    c0, c1, n0, n1 = C[i], C[i + 1], N[i], N[i + 1]
    qx, qy = x - c0[..., 0], y - c0[..., 1]
    ex, ey = c1[..., 0] - c0[..., 0], c1[..., 1] - c0[..., 1]
    dnx, dny = n1[..., 0] - n0[..., 0], n1[..., 1] - n0[..., 1]
    # cross(q - u e, n0 + u dn) = 0  ->  A u^2 + B u + Cc = 0
    a2 = -(ex * dny - ey * dnx)
    b1 = (qx * dny - qy * dnx) - (ex * n0[..., 1] - ey * n0[..., 0])
    c0q = qx * n0[..., 1] - qy * n0[..., 0]
    disc = np.clip(b1 * b1 - 4.0 * a2 * c0q, 0.0, None)
    sgn = np.where(b1 >= 0, 1.0, -1.0)
    den = b1 + sgn * np.sqrt(disc)
    den = np.where(np.abs(den) < 1e-15, sgn * 1e-15, den)
    u = -2.0 * c0q / den
    # straight extension before the first / after the last vertex: constant normal
    u_pre = c0q / _nz(ex * n0[..., 1] - ey * n0[..., 0])
    q1x, q1y = x - c1[..., 0], y - c1[..., 1]
    den1 = _nz(ex * n1[..., 1] - ey * n1[..., 0])
    u_post = 1.0 + (q1x * n1[..., 1] - q1y * n1[..., 0]) / den1
    u = np.where((k == 0) & (u_pre < 0), u_pre, u)
    u = np.where((k == nseg - 1) & (u_post > 1), u_post, u)
    uc = np.clip(u, 0.0, 1.0)
    nx = n0[..., 0] + uc * dnx
    ny = n0[..., 1] + uc * dny
    rx, ry = qx - u * ex, qy - u * ey
    d = (rx * nx + ry * ny) / (nx * nx + ny * ny)
    s = (k + u) * lt.step_m[lane]
    heading = lt.H[i] + uc * (lt.H[i + 1] - lt.H[i])
    return s, d, heading


def _nz(a: Any) -> Any:
    return np.where(np.abs(a) < 1e-12, 1e-12, a)
