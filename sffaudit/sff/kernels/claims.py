"""Procedure rows for the numba kernels: lane tables, the row matrix, frames and poses.

Kernels take two named structures (typed NamedTuples of arrays, which numba passes whole):

- `LaneArrays` (`lane_args(lanes)`): the resampled lane tables of a `LaneTable`.
- `RowArrays` (`row_args(rows)`, cached as `ProcedureRows.kernel_rows`): the (M, 14) row
  matrix (columns `RX` ... `RT0`), the path lanes (M, P) and their start arc lengths (M, P + 1).

Performance rule learnt here: a call (or an inlined helper with a loop) that takes arrays pays
atomic reference counting per call, several times the cost of one pose, so per-slice work
happens in loops inside one call, never in per-slice calls.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from sffaudit.sff.kernels.geometry import distance, frame_pose, stop_time, wrap_angle

# columns of the row matrix (`row_matrix`)
RX, RY, RYAW, RV, RA, RREACT, RBRAKE, RALONG, RS0, RD0, RE0, RHL, RHW, RT0 = range(14)
N_COLS = 14


class LaneArrays(NamedTuple):
    """Lane tables of a `LaneTable` for the kernels. L lanes, V vertices, P path lanes.

    vstart (L+1,) int64 first vertex of each lane; step (L,) vertex spacing [m]; nseg (L,)
    int64 segments; C, T, N (V, 2) centreline points, unit tangents and unit normals; H (V,)
    headings [rad]; length_m (L,) [m]; chain (L, P) int64 default path from each lane (-1
    padded); n_iter: bisection steps of the frame inverse; present: False for the dummy table
    of `lane_args(None)` (brake-straight)."""

    vstart: np.ndarray
    step: np.ndarray
    nseg: np.ndarray
    C: np.ndarray
    T: np.ndarray
    N: np.ndarray
    H: np.ndarray
    length_m: np.ndarray
    chain: np.ndarray
    n_iter: int
    present: bool


class RowArrays(NamedTuple):
    """Procedure rows for the kernels: rm (M, 14) float64 row matrix (columns `RX` ...
    `RT0`), plane (M, P) int64 path lanes (-1 padded), off (M, P + 1) float64 arc length [m]
    at which each path lane starts (inf padded)."""

    rm: np.ndarray
    plane: np.ndarray
    off: np.ndarray


class RowInputs(NamedTuple):
    """Inputs of `rows_core`, all (M,) float64 unless noted: x, y [m], yaw [rad], v [m/s],
    a [m/s^2], lane (int64, frame lane), along (bool), path_lanes (M, P) int64, reaction_s [s],
    brake [m/s^2], half_len, half_wid [m]."""

    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    a: np.ndarray
    lane: np.ndarray
    along: np.ndarray
    path_lanes: np.ndarray
    reaction_s: np.ndarray
    brake: np.ndarray
    half_len: np.ndarray
    half_wid: np.ndarray


class RowFrames(NamedTuple):
    """Result of `rows_core`: s0, d0 [m], e0 [rad] (M,) lane coordinates and heading error;
    path_off (M, P + 1) [m]; stop_s (M,) elapsed time to standstill [s]; reach_m (M,) radius
    around (x, y) holding every footprint of the claim [m]."""

    s0: np.ndarray
    d0: np.ndarray
    e0: np.ndarray
    path_off: np.ndarray
    stop_s: np.ndarray
    reach_m: np.ndarray


def lane_args(lanes: Any) -> LaneArrays:
    """`LaneArrays` of a `LaneTable`, or one dummy lane (present=False) if None."""
    if lanes is None:
        z2 = np.zeros((2, 2))
        return LaneArrays(
            np.array([0, 2], np.int64), np.ones(1), np.ones(1, np.int64), z2, z2, z2,
            np.zeros(2), np.ones(1), np.full((1, 1), -1, np.int64), 1, False,
        )
    return LaneArrays(
        lanes.vstart, lanes.step_m, lanes.n_seg, lanes.C, lanes.T, lanes.N, lanes.H,
        lanes.length_m, lanes.chain, int(lanes.max_bisect_iters), True,
    )


@njit(cache=True)
def route_lanes(seq: np.ndarray, lane: int, chain: np.ndarray) -> np.ndarray:
    """Path lanes (P,) int64 of a row on `lane` following the route `seq` (S,) int64: the route
    from lane's position in it on (or `lane` then the route, if the route does not contain it),
    cut to P = chain.shape[1] lanes and continued by the default chain of its last lane, -1
    padded. The one rule for the ego's route as a claim path (`procedure.build_rows`, the sff
    fast path, the learned claims, `ego_rho.ego_rows_rho_gather`)."""
    n_path = chain.shape[1]
    start = -1
    for q in range(seq.shape[0]):
        if seq[q] == lane:
            start = q
            break
    route = np.full(n_path, -1, np.int64)
    cnt = 0
    if start < 0:
        route[0] = lane
        cnt = 1
        start = 0
    while cnt < n_path and start < seq.shape[0]:
        route[cnt] = seq[start]
        cnt += 1
        start += 1
    for q in range(cnt, n_path):
        route[q] = chain[route[cnt - 1], q - cnt + 1]
    return route


@njit(cache=True, inline="always")
def _nz(a: float) -> float:
    return 1e-12 if abs(a) < 1e-12 else a


@njit(cache=True)
def to_frame_rows(
    lt: LaneArrays, lane: np.ndarray, x: np.ndarray, y: np.ndarray, rows: np.ndarray,
    out: np.ndarray,
) -> None:
    """World points (x, y)[i] [m] -> (s [m], d [m], H(s) [rad]) into out[0:3, i] in the frame
    of lane[i], for i in `rows` (the exact inverse of `frame_pose`: the segment by bisection
    over the vertex bisector lines, then a quadratic in the segment fraction). One loop over
    rows with the body inline: a per-row call taking the lane arrays would pay reference
    counting."""
    vstart, nseg, C, T, N, H = lt.vstart, lt.nseg, lt.C, lt.T, lt.N, lt.H
    for i in rows:
        ln = lane[i]
        xi, yi = x[i], y[i]
        v0 = vstart[ln]
        ns = nseg[ln]
        lo = 0
        hi = ns - 1
        for _ in range(lt.n_iter):  # largest k with (P - C_k) . T_k >= 0
            mid = (lo + hi + 1) // 2
            j = v0 + mid
            g = (xi - C[j, 0]) * T[j, 0] + (yi - C[j, 1]) * T[j, 1]
            if g >= 0:
                lo = mid
            else:
                hi = mid - 1
            hi = max(hi, lo)
        k = lo
        q = v0 + k
        qx, qy = xi - C[q, 0], yi - C[q, 1]
        ex, ey = C[q + 1, 0] - C[q, 0], C[q + 1, 1] - C[q, 1]
        dnx, dny = N[q + 1, 0] - N[q, 0], N[q + 1, 1] - N[q, 1]
        a2 = -(ex * dny - ey * dnx)
        b1 = (qx * dny - qy * dnx) - (ex * N[q, 1] - ey * N[q, 0])
        c0q = qx * N[q, 1] - qy * N[q, 0]
        disc = max(b1 * b1 - 4.0 * a2 * c0q, 0.0)
        sgn = 1.0 if b1 >= 0 else -1.0
        den = b1 + sgn * math.sqrt(disc)
        if abs(den) < 1e-15:
            den = sgn * 1e-15
        u = -2.0 * c0q / den
        u_pre = c0q / _nz(ex * N[q, 1] - ey * N[q, 0])
        q1x, q1y = xi - C[q + 1, 0], yi - C[q + 1, 1]
        den1 = _nz(ex * N[q + 1, 1] - ey * N[q + 1, 0])
        u_post = 1.0 + (q1x * N[q + 1, 1] - q1y * N[q + 1, 0]) / den1
        if k == 0 and u_pre < 0:
            u = u_pre
        if k == ns - 1 and u_post > 1:
            u = u_post
        uc = min(max(u, 0.0), 1.0)
        nx = N[q, 0] + uc * dnx
        ny = N[q, 1] + uc * dny
        rx, ry = qx - u * ex, qy - u * ey
        out[0, i] = (k + u) * lt.step[ln]
        out[1, i] = (rx * nx + ry * ny) / (nx * nx + ny * ny)
        out[2, i] = H[q] + uc * (H[q + 1] - H[q])


@njit(cache=True, inline="always")
def path_count(plane: np.ndarray, i: int) -> int:
    """Number of valid path lanes (>= 0) of row i in plane (M, P)."""
    n_valid = 0
    for q in range(plane.shape[1]):
        if plane[i, q] >= 0:
            n_valid += 1
    return n_valid


@njit(cache=True, inline="always")
def row_pose(
    rm: np.ndarray, plane: np.ndarray, off: np.ndarray, n_valid: int, i: int, sigma: float,
    blend_m: float, vstart: np.ndarray, step: np.ndarray, nseg: np.ndarray, C: np.ndarray,
    N: np.ndarray, H: np.ndarray,
) -> tuple[float, float, float]:
    """Footprint centre x, y [m] and heading [rad] of procedure row i after arc length sigma
    [m] (`fill_poses`, one pose; n_valid = `path_count(plane, i)`, lane tables as
    `LaneArrays`). Inline, so a kernel looping over pairs pays no call per pose."""
    yaw = rm[i, RYAW]
    if rm[i, RALONG] == 0.0:
        return (rm[i, RX] + sigma * math.cos(yaw), rm[i, RY] + sigma * math.sin(yaw),
                yaw + 0.0 * sigma)
    s_tot = rm[i, RS0] + sigma
    j = 0
    for q in range(1, plane.shape[1]):
        if off[i, q] <= s_tot:
            j += 1
    j = max(min(j, n_valid - 1), 0)
    lane_k = max(plane[i, j], 0)
    w = math.exp(-sigma / blend_m)
    x, y, h = frame_pose(vstart, step, nseg, C, N, H, lane_k, s_tot - off[i, j], rm[i, RD0] * w)
    return x, y, h + rm[i, RE0] * w


@njit(cache=True)
def fill_poses(
    ra: RowArrays, i: int, blend_m: float, tau: np.ndarray, n: int, lt: LaneArrays,
    out: np.ndarray,
) -> None:
    """Footprint centres [m] and headings [rad] of procedure row i at elapsed times tau[:n]
    [s] into out[0:3, :n] (`procedure.poses` for one row). brake-straight: along the current
    heading; brake-along-lane: at P(s0 + sigma, d0 w) with heading H + e0 w, w =
    exp(-sigma / blend_m), sigma the braking profile's arc length (`row_pose`). One call per
    row and slice range, not per slice."""
    rm, plane, off = ra.rm, ra.plane, ra.off
    v, a, r, b = rm[i, RV], rm[i, RA], rm[i, RREACT], rm[i, RBRAKE]
    n_valid = path_count(plane, i)
    prev = -1.0
    for k in range(n):
        sigma = distance(v, a, r, b, tau[k])
        if sigma == prev:  # standing still: the very same pose, bit for bit
            out[0, k], out[1, k], out[2, k] = out[0, k - 1], out[1, k - 1], out[2, k - 1]
            continue
        prev = sigma
        out[0, k], out[1, k], out[2, k] = row_pose(
            rm, plane, off, n_valid, i, sigma, blend_m, lt.vstart, lt.step, lt.nseg, lt.C,
            lt.N, lt.H,
        )


@njit(cache=True)
def _pack_rows(
    x: np.ndarray, y: np.ndarray, yaw: np.ndarray, v: np.ndarray, a: np.ndarray,
    react: np.ndarray, brake: np.ndarray, along: np.ndarray, s0: np.ndarray, d0: np.ndarray,
    e0: np.ndarray, hl: np.ndarray, hw: np.ndarray, t0: np.ndarray,
) -> np.ndarray:
    """(M,) columns -> (M, 14) row matrix, written row by row."""
    m = x.shape[0]
    out = np.empty((m, N_COLS))
    for i in range(m):
        out[i, 0], out[i, 1], out[i, 2], out[i, 3], out[i, 4] = x[i], y[i], yaw[i], v[i], a[i]
        out[i, 5], out[i, 6], out[i, 7] = react[i], brake[i], 1.0 if along[i] else 0.0
        out[i, 8], out[i, 9], out[i, 10] = s0[i], d0[i], e0[i]
        out[i, 11], out[i, 12], out[i, 13] = hl[i], hw[i], t0[i]
    return out


def row_matrix(rows: Any) -> np.ndarray:
    """(M, 14) float64 row matrix of `ProcedureRows` (columns `RX` ... `RT0`)."""
    f64 = [
        np.ascontiguousarray(q, dtype=np.float64)
        for q in (rows.x, rows.y, rows.yaw, rows.v, rows.a, rows.reaction_s, rows.brake_mps2)
    ]
    rest = [
        np.ascontiguousarray(q, dtype=np.float64)
        for q in (rows.s0, rows.d0, rows.e0, rows.half_len, rows.half_wid, rows.t0_s)
    ]
    return _pack_rows(*f64, np.ascontiguousarray(rows.along, dtype=np.bool_), *rest)


def row_args(rows: Any) -> RowArrays:
    """`RowArrays` of `ProcedureRows` (prefer the cached `ProcedureRows.kernel_rows`)."""
    return RowArrays(
        row_matrix(rows),
        np.ascontiguousarray(rows.path_lanes, dtype=np.int64),
        np.ascontiguousarray(rows.path_off, dtype=np.float64),
    )


@njit(cache=True)
def rows_core(r: RowInputs, lt: LaneArrays) -> RowFrames:
    """Lane frames, path offsets, stop times and reach of M procedure rows (the core of
    `procedure.build_rows`): rows with `along` get (s0, d0, e0) from the frame inverse; the
    path offsets are the running sums of the path lanes' lengths (inf past the last lane or
    without lanes); reach = sigma(stop) + 2 |d0| + half diagonal."""
    m = r.x.shape[0]
    n_path = r.path_lanes.shape[1]
    s0 = np.zeros(m)
    d0 = np.zeros(m)
    e0 = np.zeros(m)
    off = np.zeros((m, n_path + 1))
    stop = np.zeros(m)
    reach = np.zeros(m)
    frame = np.zeros((3, m))
    to_frame_rows(lt, r.lane, r.x, r.y, np.flatnonzero(r.along), frame)
    for i in range(m):
        if r.along[i]:
            s0[i], d0[i], e0[i] = frame[0, i], frame[1, i], wrap_angle(r.yaw[i] - frame[2, i])
        acc = 0.0
        for q in range(n_path):
            p = r.path_lanes[i, q]
            acc += lt.length_m[p] if (lt.present and p >= 0) else np.inf
            off[i, q + 1] = acc
        st = stop_time(r.v[i], r.a[i], r.reaction_s[i], r.brake[i])
        stop[i] = st
        sig = distance(r.v[i], r.a[i], r.reaction_s[i], r.brake[i], st)
        reach[i] = sig + 2.0 * abs(d0[i]) + math.hypot(r.half_len[i], r.half_wid[i])
    return RowFrames(s0, d0, e0, off, stop, reach)
