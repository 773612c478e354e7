"""numba kernels of the SFF hot paths (one module on purpose: numba's on-disk cache is
invalidated per source file only, so kernels that inline each other must live in one file).

Scalar geometry, each mirroring one numpy reference operation for operation so the two agree
to rounding: the procedure's longitudinal profile (`profile.distance`), the lane frame forward
and exact inverse (`lanes.frame_pose`, `lanes.to_frame`), footprint poses (`procedure.poses`)
and the exact rectangle overlap (`overlap.rect_overlap_area`). Batched kernels over rows and
row pairs: `build_rows`' core, the per-step broad phase, the exact spacetime potential with
poses evaluated only for each pair's own slices, the smooth pass's slice selection, and the
policy's ego-vs-neighbours kernel. tests/sff/test_fast_equivalence.py pins every kernel to its
reference.

Rows travel as `row_args(rows)` = (row matrix (M, 14), path_lanes, path_off) and lane tables
as `lane_args(lanes)` = (vstart (L+1,), step_m (L,), n_seg (L,), C (V, 2), N (V, 2), H (V,)):
plain arrays, passed whole with an index. Performance rule learnt here: a call (or an inlined
helper with a loop) that takes arrays pays atomic reference counting per call, several times
the cost of one pose, so per-slice work happens in loops inside one call, never per-slice
calls. No fastmath: results must not depend on reassociation.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

_MAXV = 8


@njit(cache=True, inline="always")
def distance(v0: float, a0: float, r: float, b: float, tau: float) -> float:
    """Arc length [m] of the safety procedure after elapsed time tau [s] (profile.distance)."""
    r1 = min(r, v0 / -a0) if a0 < 0 else r
    v1 = v0 + a0 * r1
    tau1 = min(tau, r1)
    tau2 = max(tau - r1, 0.0)
    tau2 = min(tau2, v1 / b)
    return v0 * tau1 + 0.5 * a0 * tau1 * tau1 + v1 * tau2 - 0.5 * b * tau2 * tau2


@njit(cache=True, inline="always")
def stop_time(v0: float, a0: float, r: float, b: float) -> float:
    """Elapsed time [s] until standstill (profile.stop_time)."""
    r1 = min(r, v0 / -a0) if a0 < 0 else r
    v1 = v0 + a0 * r1
    return r1 + v1 / b


@njit(cache=True, inline="always")
def frame_pose(
    vstart: np.ndarray,
    step: np.ndarray,
    nseg: np.ndarray,
    C: np.ndarray,
    N: np.ndarray,
    H: np.ndarray,
    lane: int,
    s: float,
    d: float,
) -> tuple[float, float, float]:
    """Lane coordinates (lane, s, d) -> world x, y [m] and heading H(s) [rad]."""
    h = step[lane]
    f = s / h
    k = int(max(math.floor(f), 0.0))
    k = min(k, nseg[lane] - 1)
    u = f - k
    uc = min(max(u, 0.0), 1.0)
    i = vstart[lane] + k
    nx = N[i, 0] + uc * (N[i + 1, 0] - N[i, 0])
    ny = N[i, 1] + uc * (N[i + 1, 1] - N[i, 1])
    x = C[i, 0] + u * (C[i + 1, 0] - C[i, 0]) + d * nx
    y = C[i, 1] + u * (C[i + 1, 1] - C[i, 1]) + d * ny
    return x, y, H[i] + uc * (H[i + 1] - H[i])


@njit(cache=True, inline="always")
def _nz(a: float) -> float:
    return 1e-12 if abs(a) < 1e-12 else a


@njit(cache=True)
def to_frame_rows(
    vstart: np.ndarray,
    step: np.ndarray,
    nseg: np.ndarray,
    C: np.ndarray,
    T: np.ndarray,
    N: np.ndarray,
    H: np.ndarray,
    n_iter: int,
    lane: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    rows: np.ndarray,
    out: np.ndarray,
) -> None:
    """World points (x, y)[i] -> (s, d, H(s)) into out[0:3, i] in the frame of lane[i], for
    i in `rows` (lanes.to_frame, the exact inverse of `frame_pose`). One loop over rows with
    the body inline: a per-row call taking the lane arrays would pay reference counting."""
    for i in rows:
        ln = lane[i]
        xi, yi = x[i], y[i]
        v0 = vstart[ln]
        ns = nseg[ln]
        lo = 0
        hi = ns - 1
        for _ in range(n_iter):  # largest k with (P - C_k) . T_k >= 0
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
        out[0, i] = (k + u) * step[ln]
        out[1, i] = (rx * nx + ry * ny) / (nx * nx + ny * ny)
        out[2, i] = H[q] + uc * (H[q + 1] - H[q])


@njit(cache=True, inline="always")
def wrap_angle(a: float) -> float:
    """Wrap to [-pi, pi) (Python's float modulo, like numpy's)."""
    return (a + np.pi) % (2 * np.pi) - np.pi


# columns of the row matrix (`nb_kernels.row_matrix`)
RX, RY, RYAW, RV, RA, RREACT, RBRAKE, RALONG, RS0, RD0, RE0, RHL, RHW, RT0 = range(14)


@njit(cache=True)
def fill_poses(
    rm: np.ndarray,
    plane: np.ndarray,
    off: np.ndarray,
    i: int,
    blend_m: float,
    tau: np.ndarray,
    n: int,
    vstart: np.ndarray,
    step: np.ndarray,
    nseg: np.ndarray,
    C: np.ndarray,
    N: np.ndarray,
    H: np.ndarray,
    out: np.ndarray,
) -> None:
    """Footprint centres and headings of procedure row i at elapsed times tau[:n] [s] into
    out[0:3, :n] (procedure.poses). rm (M, 14) row matrix; plane (M, P) path lanes (-1
    padded), off (M, P + 1) their start arc lengths [m]. One call per row and slice range,
    not per slice: a call that takes arrays pays atomic reference counting, several times
    the cost of one pose."""
    v, a, r, b = rm[i, RV], rm[i, RA], rm[i, RREACT], rm[i, RBRAKE]
    yaw = rm[i, RYAW]
    if rm[i, RALONG] == 0.0:
        c, s = math.cos(yaw), math.sin(yaw)
        for k in range(n):
            sigma = distance(v, a, r, b, tau[k])
            out[0, k] = rm[i, RX] + sigma * c
            out[1, k] = rm[i, RY] + sigma * s
            out[2, k] = yaw + 0.0 * sigma
        return
    n_path = plane.shape[1]
    n_valid = 0
    for q in range(n_path):
        if plane[i, q] >= 0:
            n_valid += 1
    s0, d0, e0 = rm[i, RS0], rm[i, RD0], rm[i, RE0]
    prev = -1.0
    for k in range(n):
        sigma = distance(v, a, r, b, tau[k])
        if sigma == prev:  # standing still: the very same pose, bit for bit
            out[0, k], out[1, k], out[2, k] = out[0, k - 1], out[1, k - 1], out[2, k - 1]
            continue
        prev = sigma
        s_tot = s0 + sigma
        j = 0
        for q in range(1, n_path):
            if off[i, q] <= s_tot:
                j += 1
        j = max(min(j, n_valid - 1), 0)
        lane_k = max(plane[i, j], 0)
        w = math.exp(-sigma / blend_m)
        x, y, h = frame_pose(vstart, step, nseg, C, N, H, lane_k, s_tot - off[i, j], d0 * w)
        out[0, k] = x
        out[1, k] = y
        out[2, k] = h + e0 * w


@njit(cache=True, inline="always")
def _clip(
    buf: np.ndarray, src: int, dst: int, cnt: int, axis: int, sign: float, bound: float
) -> int:
    """Sutherland-Hodgman: polygon (buf[src], buf[src + 1])[:cnt] clipped by
    sign * coord <= bound into (buf[dst], buf[dst + 1]); returns the new vertex count (<= 8)."""
    n = 0
    for i in range(cnt):
        nxt = i + 1 if i + 1 < cnt else 0
        xi, yi = buf[src, i], buf[src + 1, i]
        xn, yn = buf[src, nxt], buf[src + 1, nxt]
        val = bound - sign * (xi if axis == 0 else yi)
        valn = bound - sign * (xn if axis == 0 else yn)
        ins = val >= 0
        if ins and n < _MAXV:
            buf[dst, n] = xi
            buf[dst + 1, n] = yi
            n += 1
        if ins != (valn >= 0) and n < _MAXV:
            t = val / (val - valn)
            if axis == 0:
                buf[dst, n] = sign * bound
                buf[dst + 1, n] = yi + t * (yn - yi)
            else:
                buf[dst, n] = xi + t * (xn - xi)
                buf[dst + 1, n] = sign * bound
            n += 1
    return n


@njit(cache=True)
def rect_area(
    ax: float,
    ay: float,
    ayaw: float,
    ahl: float,
    ahw: float,
    bx: float,
    by: float,
    byaw: float,
    bhl: float,
    bhw: float,
    buf: np.ndarray,
) -> float:
    """Exact intersection area [m^2] of two oriented boxes (overlap.rect_overlap_area).
    buf: scratch (4, 8) float64."""
    c, s = math.cos(ayaw), math.sin(ayaw)
    cb, sb = math.cos(byaw), math.sin(byaw)
    for m in range(4):
        lx = ahl if (m == 0 or m == 3) else -ahl
        ly = ahw if m < 2 else -ahw
        rx = ax + c * lx - s * ly - bx
        ry = ay + s * lx + c * ly - by
        buf[0, m] = cb * rx + sb * ry
        buf[1, m] = -sb * rx + cb * ry
    n = _clip(buf, 0, 2, 4, 0, 1.0, bhl)
    n = _clip(buf, 2, 0, n, 0, -1.0, bhl)
    n = _clip(buf, 0, 2, n, 1, 1.0, bhw)
    n = _clip(buf, 2, 0, n, 1, -1.0, bhw)
    if n < 3:
        return 0.0
    area = 0.0
    for i in range(n):
        nxt = i + 1 if i + 1 < n else 0
        area += buf[0, i] * buf[1, nxt] - buf[0, nxt] * buf[1, i]
    return max(0.5 * area, 0.0)


_EPS_T = 1e-9  # as claims._EPS_T


@njit(cache=True)
def _pack_rows(
    x: np.ndarray,
    y: np.ndarray,
    yaw: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    react: np.ndarray,
    brake: np.ndarray,
    along: np.ndarray,
    s0: np.ndarray,
    d0: np.ndarray,
    e0: np.ndarray,
    hl: np.ndarray,
    hw: np.ndarray,
    t0: np.ndarray,
) -> np.ndarray:
    """(M,) columns -> (M, 14) row matrix, written row by row."""
    m = x.shape[0]
    out = np.empty((m, 14))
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


def row_args(rows: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(row matrix, path_lanes, path_off): the row arrays every pair kernel takes first
    (prefer the cached `ProcedureRows.kernel_rows`)."""
    return (
        row_matrix(rows),
        np.ascontiguousarray(rows.path_lanes, dtype=np.int64),
        np.ascontiguousarray(rows.path_off, dtype=np.float64),
    )


def lane_args(lanes: Any) -> tuple[np.ndarray, ...]:
    """(vstart, step_m, n_seg, C, N, H) of a `LaneTable`, or one dummy lane if None."""
    if lanes is None:
        z2 = np.zeros((2, 2))
        return (np.array([0, 2], np.int64), np.ones(1), np.ones(1, np.int64), z2, z2, np.zeros(2))
    return (lanes.vstart, lanes.step_m, lanes.n_seg, lanes.C, lanes.N, lanes.H)


@njit(cache=True)
def rows_core(
    x: np.ndarray,
    y: np.ndarray,
    yaw: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    lane: np.ndarray,
    along: np.ndarray,
    path_lanes: np.ndarray,
    reaction_s: np.ndarray,
    brake: np.ndarray,
    half_len: np.ndarray,
    half_wid: np.ndarray,
    vstart: np.ndarray,
    step: np.ndarray,
    nseg: np.ndarray,
    C: np.ndarray,
    T: np.ndarray,
    N: np.ndarray,
    H: np.ndarray,
    length_m: np.ndarray,
    n_iter: int,
    has_lanes: bool,
) -> tuple:
    """s0, d0, e0 (M,), path_off (M, P + 1), stop_elapsed (M,) [s], reach (M,) [m] of M rows
    (the numpy core of procedure.build_rows)."""
    m = x.shape[0]
    n_path = path_lanes.shape[1]
    s0 = np.zeros(m)
    d0 = np.zeros(m)
    e0 = np.zeros(m)
    off = np.zeros((m, n_path + 1))
    stop = np.zeros(m)
    reach = np.zeros(m)
    frame = np.zeros((3, m))
    to_frame_rows(vstart, step, nseg, C, T, N, H, n_iter, lane, x, y, np.flatnonzero(along), frame)
    for i in range(m):
        if along[i]:
            s0[i], d0[i], e0[i] = frame[0, i], frame[1, i], wrap_angle(yaw[i] - frame[2, i])
        acc = 0.0
        for q in range(n_path):
            p = path_lanes[i, q]
            acc += length_m[p] if (has_lanes and p >= 0) else np.inf
            off[i, q + 1] = acc
        st = stop_time(v[i], a[i], reaction_s[i], brake[i])
        stop[i] = st
        sig = distance(v[i], a[i], reaction_s[i], brake[i], st)
        reach[i] = sig + 2.0 * abs(d0[i]) + math.hypot(half_len[i], half_wid[i])
    return s0, d0, e0, off, stop, reach


@njit(cache=True)
def _bp_step(
    grid: np.ndarray,
    t: int,
    x: np.ndarray,
    y: np.ndarray,
    reach: np.ndarray,
    prune_r2: float,
    out_a: np.ndarray,
    out_b: np.ndarray,
    n: int,
) -> int:
    """Pairs of step t appended at out[n:] (count only if out_a is empty); returns the new n."""
    nc = grid.shape[1]
    write = out_a.shape[0] > 0
    for i in range(nc):
        a = grid[t, i]
        if a < 0:
            continue
        xa, ya, ra = x[a], y[a], reach[a]
        for j in range(i + 1, nc):
            b = grid[t, j]
            if b < 0:
                continue
            dx = xa - x[b]
            dy = ya - y[b]
            d2 = dx * dx + dy * dy
            rs = ra + reach[b]
            if d2 < rs * rs and d2 <= prune_r2:
                if write:
                    out_a[n] = a
                    out_b[n] = b
                n += 1
    return n


@njit(cache=True)
def broad_phase(
    grid: np.ndarray, x: np.ndarray, y: np.ndarray, reach: np.ndarray, prune_r2: float
) -> tuple[np.ndarray, np.ndarray]:
    """Row pairs (grid[t, i], grid[t, j]), i < j, both >= 0, with centre distance^2 below both
    (reach_i + reach_j)^2 and prune_r2. grid (T, N) row index or -1. Ordered by (t, i, j).
    Two passes (count, then fill) so the output arrays are allocated once."""
    empty = np.empty(0, np.int64)
    n = 0
    for t in range(grid.shape[0]):
        n = _bp_step(grid, t, x, y, reach, prune_r2, empty, empty, n)
    out_a = np.empty(n, np.int64)
    out_b = np.empty(n, np.int64)
    n = 0
    for t in range(grid.shape[0]):
        n = _bp_step(grid, t, x, y, reach, prune_r2, out_a, out_b, n)
    return out_a, out_b


@njit(cache=True)
def n_common(
    t0: float, stop_a: float, stop_b: float, dt: float, tail_s: float, horizon_s: float
) -> tuple[int, int]:
    """(k0, number of common slices) of a pair at "now" t0 [s] (claims.first_slice, end_time,
    n_slices)."""
    k0 = int(math.ceil(t0 / dt - _EPS_T))
    end = min(max(stop_a, stop_b) + tail_s, t0 + horizon_s)
    k_end = int(math.floor(end / dt + _EPS_T))
    return k0, max(k_end - k0 + 1, 0)


@njit(cache=True)
def pair_rho(
    rm: np.ndarray,
    pl: np.ndarray,
    po: np.ndarray,
    vstart: np.ndarray,
    step: np.ndarray,
    nseg: np.ndarray,
    C: np.ndarray,
    N: np.ndarray,
    H: np.ndarray,
    ia: np.ndarray,
    ib: np.ndarray,
    k0: np.ndarray,
    count: np.ndarray,
    blend_m: float,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact spacetime rho (P,) [m^2 s] of row pairs (ia, ib) with `count` (P,) common slices
    from grid index k0 (P,), and the slice of the largest overlap (-1 if none). Poses are
    evaluated only for each pair's own slices, each row at its own elapsed time, from the
    first slice at which the two could overlap (`_first_reachable_slice`); the lower row is
    clipped by the higher one (exact symmetry), as in spacetime_kernel."""
    p = ia.shape[0]
    rho = np.zeros(p)
    worst = np.full(p, -1, np.int64)
    buf = np.empty((4, 8))
    k_max = 1
    for q in range(p):
        k_max = max(k_max, count[q])
    ta = np.empty(k_max)
    tb = np.empty(k_max)
    pa = np.empty((3, k_max))
    pb = np.empty((3, k_max))
    kappa = _max_normal_rate(vstart, step, nseg, N)
    for q in range(p):
        a = min(ia[q], ib[q])
        b = max(ia[q], ib[q])
        n = count[q]
        for k in range(n):
            t_k = (k0[q] + k) * dt
            ta[k] = t_k - rm[a, RT0]
            tb[k] = t_k - rm[b, RT0]
        k_s = _first_reachable_slice(rm, a, b, ta, tb, n, kappa, blend_m)
        if k_s >= n:
            continue  # no slice can overlap: rho 0, no worst slice
        fill_poses(rm, pl, po, a, blend_m, ta[k_s:], n - k_s, vstart, step, nseg, C, N, H, pa)
        fill_poses(rm, pl, po, b, blend_m, tb[k_s:], n - k_s, vstart, step, nseg, C, N, H, pb)
        acc, w = _sum_overlap(pa, pb, n - k_s, rm[a, RHL], rm[a, RHW], rm[b, RHL], rm[b, RHW], buf)
        worst[q] = w + k_s if w >= 0 else -1
        rho[q] = acc * dt
    return rho, worst


# Slack [m] of the displacement bound below: lane joints and the frame's piecewise-linear
# interpolation move a pose by millimetres more than the smooth bound says; 0.5 m is ample.
REACH_SLACK_M = 0.5


@njit(cache=True)
def _max_normal_rate(
    vstart: np.ndarray, step: np.ndarray, nseg: np.ndarray, N: np.ndarray
) -> float:
    """max over lane segments of |N_{i+1} - N_i| / step [1/m]: how fast the interpolated lane
    normal turns (the curvature bound of `displacement_rate`)."""
    kappa = 0.0
    for ln in range(nseg.shape[0]):
        for k in range(nseg[ln]):
            i = vstart[ln] + k
            dn = math.hypot(N[i + 1, 0] - N[i, 0], N[i + 1, 1] - N[i, 1])
            kappa = max(kappa, dn / step[ln])
    return kappa


@njit(cache=True, inline="always")
def displacement_rate(rm: np.ndarray, i: int, kappa: float, blend_m: float) -> float:
    """Bound g [m/m] on how far row i's footprint centre moves per metre of procedure arc
    length sigma: 1 when braking straight; along a lane the centre is C(s0 + sigma) +
    d0 exp(-sigma / blend_m) N(s0 + sigma), so |dp/dsigma| <= |C'| + |d| |N'| + |d'| <=
    1 + |d0| (kappa + 1 / blend_m), C' a unit (chord <= arc) and kappa >= |N'|. Padded by 1.5x."""
    if rm[i, RALONG] == 0.0:
        return 1.0
    return 1.5 * (1.0 + abs(rm[i, RD0]) * (kappa + 1.0 / blend_m))


@njit(cache=True)
def _first_reachable_slice(
    rm: np.ndarray,
    a: int,
    b: int,
    ta: np.ndarray,
    tb: np.ndarray,
    n: int,
    kappa: float,
    blend_m: float,
) -> int:
    """The first slice k < n at which the footprints of rows a and b could overlap (n if none):
    before it, their centres are farther apart than the sum of their circumradii even if both
    moved straight at each other (start distance - g_a sigma_a(k) - g_b sigma_b(k) - slack).
    Skipping those slices leaves rho and the worst slice exactly as they are: every skipped
    slice fails `_sum_overlap`'s circle test, so it adds exactly 0."""
    rad = math.hypot(rm[a, RHL], rm[a, RHW]) + math.hypot(rm[b, RHL], rm[b, RHW])
    d0 = math.hypot(rm[a, RX] - rm[b, RX], rm[a, RY] - rm[b, RY]) - rad - 2.0 * REACH_SLACK_M
    if d0 <= 0.0:
        return 0
    ga = displacement_rate(rm, a, kappa, blend_m)
    gb = displacement_rate(rm, b, kappa, blend_m)
    va, aa, ra, ba = rm[a, RV], rm[a, RA], rm[a, RREACT], rm[a, RBRAKE]
    vb, ab, rb, bb = rm[b, RV], rm[b, RA], rm[b, RREACT], rm[b, RBRAKE]
    for k in range(n):
        reach = ga * distance(va, aa, ra, ba, ta[k]) + gb * distance(vb, ab, rb, bb, tb[k])
        if reach >= d0:
            return k
    return n


@njit(cache=True)
def _sum_overlap(
    pa: np.ndarray,
    pb: np.ndarray,
    n: int,
    hla: float,
    hwa: float,
    hlb: float,
    hwb: float,
    buf: np.ndarray,
) -> tuple[float, int]:
    """Sum over slices k < n of the overlap of boxes at poses pa[:, k], pb[:, k] (bounding
    circle test first) and the slice of the largest positive overlap (-1 if none)."""
    rad = math.hypot(hla, hwa) + math.hypot(hlb, hwb)
    rad2 = rad * rad
    acc = 0.0
    best = 0.0
    worst = -1
    area = 0.0
    for k in range(n):
        if k > 0 and (
            pa[0, k] == pa[0, k - 1]
            and pa[1, k] == pa[1, k - 1]
            and pa[2, k] == pa[2, k - 1]
            and pb[0, k] == pb[0, k - 1]
            and pb[1, k] == pb[1, k - 1]
            and pb[2, k] == pb[2, k - 1]
        ):
            acc += area  # both standing still: the previous slice's overlap, bit for bit
            if area > 0 and area >= best:
                worst = k
            continue
        area = 0.0
        dx = pa[0, k] - pb[0, k]
        dy = pa[1, k] - pb[1, k]
        if dx * dx + dy * dy < rad2:
            area = rect_area(
                pa[0, k], pa[1, k], pa[2, k], hla, hwa, pb[0, k], pb[1, k], pb[2, k], hlb, hwb, buf
            )
            acc += area
            if area > 0 and area >= best:
                best = area
                worst = k
    return acc, worst


@njit(cache=True)
def grid_rho(
    cx: np.ndarray,
    cy: np.ndarray,
    cyaw: np.ndarray,
    hl: np.ndarray,
    hw: np.ndarray,
    ia: np.ndarray,
    ib: np.ndarray,
    count: np.ndarray,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """`pair_rho` on precomputed poses cx, cy, cyaw (R, K) (potential.spacetime_kernel)."""
    p = ia.shape[0]
    rho = np.zeros(p)
    worst = np.full(p, -1, np.int64)
    buf = np.empty((4, 8))
    for q in range(p):
        a = min(ia[q], ib[q])
        b = max(ia[q], ib[q])
        rad = math.hypot(hl[a], hw[a]) + math.hypot(hl[b], hw[b])
        rad2 = rad * rad
        acc = 0.0
        best = 0.0
        for k in range(min(count[q], cx.shape[1])):
            dx = cx[a, k] - cx[b, k]
            dy = cy[a, k] - cy[b, k]
            if dx * dx + dy * dy < rad2:
                area = rect_area(
                    cx[a, k],
                    cy[a, k],
                    cyaw[a, k],
                    hl[a],
                    hw[a],
                    cx[b, k],
                    cy[b, k],
                    cyaw[b, k],
                    hl[b],
                    hw[b],
                    buf,
                )
                acc += area
                if area > 0 and area >= best:
                    best = area
                    worst[q] = k
        rho[q] = acc * dt
    return rho, worst


@njit(cache=True)
def smooth_hits(
    rm: np.ndarray,
    pl: np.ndarray,
    po: np.ndarray,
    vstart: np.ndarray,
    step: np.ndarray,
    nseg: np.ndarray,
    C: np.ndarray,
    N: np.ndarray,
    H: np.ndarray,
    ia: np.ndarray,
    ib: np.ndarray,
    tau: np.ndarray,
    live: np.ndarray,
    grow: float,
    blend_m: float,
) -> np.ndarray:
    """(P, K) bool: live slices (a prefix of each row of `live`) where the eps/2-grown
    footprints of the pair overlap with positive area (smooth.smooth_pair_potential's no-grad
    selection). tau (P, K) elapsed times [s]."""
    p, kc = live.shape
    hit = np.zeros((p, kc), np.bool_)
    buf = np.empty((4, 8))
    pa = np.empty((3, kc))
    pb = np.empty((3, kc))
    tq = np.empty(kc)
    for q in range(p):
        a, b = ia[q], ib[q]
        hla, hwa = rm[a, RHL] + grow, rm[a, RHW] + grow
        hlb, hwb = rm[b, RHL] + grow, rm[b, RHW] + grow
        rad = math.hypot(hla, hwa) + math.hypot(hlb, hwb)
        n = 0
        for k in range(kc):
            if live[q, k]:
                tq[n] = tau[q, k]
                n += 1
        fill_poses(rm, pl, po, a, blend_m, tq, n, vstart, step, nseg, C, N, H, pa)
        fill_poses(rm, pl, po, b, blend_m, tq, n, vstart, step, nseg, C, N, H, pb)
        m = 0
        for k in range(kc):
            if not live[q, k]:
                continue
            if (pa[0, m] - pb[0, m]) ** 2 + (pa[1, m] - pb[1, m]) ** 2 < rad * rad:
                hit[q, k] = (
                    rect_area(
                        pa[0, m],
                        pa[1, m],
                        pa[2, m],
                        hla,
                        hwa,
                        pb[0, m],
                        pb[1, m],
                        pb[2, m],
                        hlb,
                        hwb,
                        buf,
                    )
                    > 0
                )
            m += 1
    return hit


@njit(cache=True)
def ego_rho(
    rm: np.ndarray,
    pl: np.ndarray,
    po: np.ndarray,
    vstart: np.ndarray,
    step: np.ndarray,
    nseg: np.ndarray,
    C: np.ndarray,
    N: np.ndarray,
    H: np.ndarray,
    reach: np.ndarray,
    stop_t: np.ndarray,
    ego: int,
    accels: np.ndarray,
    t0: float,
    dt: float,
    tail_s: float,
    horizon_s: float,
    blend_m: float,
) -> np.ndarray:
    """rho (C, M) [m^2 s] between row `ego` holding accels[c] [m/s^2] during its reaction and
    every other row (0 for the ego's own column and rows whose reach discs miss). rm is
    modified in place (the ego row's acceleration). reach (M,) [m], stop_t (M,) absolute
    standstill times [s] of the rows as built (the ego's are recomputed per candidate)."""
    m = rm.shape[0]
    nc = accels.shape[0]
    out = np.zeros((nc, m))
    k0 = int(math.ceil(t0 / dt - _EPS_T))
    k_max = max(int(math.floor(horizon_s / dt)) + 2, 1)
    taus = np.empty(k_max)
    for k in range(k_max):
        taus[k] = (k0 + k) * dt - t0
    pe = np.empty((3, k_max))
    p_other = np.empty((m, 3, k_max))  # the others' poses do not depend on the candidate
    done = np.zeros(m, np.int64)
    buf = np.empty((4, 8))
    v, r, b = rm[ego, 3], rm[ego, 5], rm[ego, 6]
    hl, hw = rm[ego, RHL], rm[ego, RHW]
    for c in range(nc):
        a = accels[c]
        rm[ego, 4] = a
        st = stop_time(v, a, r, b)
        stop_e = t0 + st
        reach_e = distance(v, a, r, b, st) + 2.0 * abs(rm[ego, 9]) + math.hypot(hl, hw)
        filled = 0
        for j in range(m):
            if j == ego:
                continue
            dx = rm[j, 0] - rm[ego, 0]
            dy = rm[j, 1] - rm[ego, 1]
            rs = reach[j] + reach_e
            if not (dx * dx + dy * dy < rs * rs):
                continue
            end = min(max(stop_e, stop_t[j]) + tail_s, t0 + horizon_s)
            n = max(int(math.floor(end / dt + _EPS_T)) - k0 + 1, 0)
            n = min(n, k_max)
            if n > filled:
                fill_poses(rm, pl, po, ego, blend_m, taus, n, vstart, step, nseg, C, N, H, pe)
                filled = n
            if n > done[j]:
                fill_poses(rm, pl, po, j, blend_m, taus, n, vstart, step, nseg, C, N, H, p_other[j])
                done[j] = n
            # the lower row (the other actor) is clipped by the higher one, as the reference
            acc, _ = _sum_overlap(p_other[j], pe, n, rm[j, RHL], rm[j, RHW], hl, hw, buf)
            out[c, j] = acc * dt
    return out


@njit(cache=True)
def ego_rows_rho(
    x: np.ndarray,
    y: np.ndarray,
    yaw: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    length: np.ndarray,
    width: np.ndarray,
    lane: np.ndarray,
    react: np.ndarray,
    brake: np.ndarray,
    ego_plane: np.ndarray,
    has_route: bool,
    chain: np.ndarray,
    vstart: np.ndarray,
    step: np.ndarray,
    nseg: np.ndarray,
    C: np.ndarray,
    T: np.ndarray,
    N: np.ndarray,
    H: np.ndarray,
    length_m: np.ndarray,
    n_iter: int,
    has_lanes: bool,
    along_lane: bool,
    accels: np.ndarray,
    t0: float,
    margin_m: float,
    dt: float,
    tail_s: float,
    horizon_s: float,
    blend_m: float,
) -> np.ndarray:
    """`procedure.build_rows` + `ego_rho` in one call for M selected rows, the ego last:
    inputs (M,) already gathered (lane: frame lane, -1 if none, already projected); ego_plane
    (P,) the ego's route path lanes (used if has_route); chain (L, P) default paths. Returns
    rho (C, M) [m^2 s] (the ego's own column 0)."""
    m = x.shape[0]
    n_path = chain.shape[1] if has_lanes else 1
    ego = m - 1
    vv = np.maximum(v, 0.0)
    along = np.zeros(m, np.bool_)
    ln = np.zeros(m, np.int64)
    pl = np.full((m, n_path), -1, np.int64)
    if along_lane and has_lanes:
        for i in range(m):
            if lane[i] >= 0:
                along[i] = True
                ln[i] = lane[i]
                for q in range(n_path):
                    pl[i, q] = chain[lane[i], q]
        if has_route and along[ego]:
            for q in range(n_path):
                pl[ego, q] = ego_plane[q]
    hl = 0.5 * length + margin_m
    hw = 0.5 * width + margin_m
    s0, d0, e0, po, stop, reach = rows_core(
        x,
        y,
        yaw,
        vv,
        a,
        ln,
        along,
        pl,
        react,
        brake,
        hl,
        hw,
        vstart,
        step,
        nseg,
        C,
        T,
        N,
        H,
        length_m,
        n_iter,
        has_lanes,
    )
    rm = np.empty((m, 14))
    for i in range(m):
        rm[i, 0], rm[i, 1], rm[i, 2], rm[i, 3], rm[i, 4] = x[i], y[i], yaw[i], vv[i], a[i]
        rm[i, 5], rm[i, 6], rm[i, 7] = react[i], brake[i], 1.0 if along[i] else 0.0
        rm[i, 8], rm[i, 9], rm[i, 10] = s0[i], d0[i], e0[i]
        rm[i, 11], rm[i, 12], rm[i, 13] = hl[i], hw[i], t0
    stop_t = t0 + stop
    return ego_rho(
        rm,
        pl,
        po,
        vstart,
        step,
        nseg,
        C,
        N,
        H,
        reach,
        stop_t,
        ego,
        accels,
        t0,
        dt,
        tail_s,
        horizon_s,
        blend_m,
    )


@njit(cache=True)
def ego_rows_rho_gather(
    rows: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    yaw: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    length: np.ndarray,
    width: np.ndarray,
    lane: np.ndarray,
    kind: np.ndarray,
    brake_by_kind: np.ndarray,
    ego_reaction_s: float,
    other_reaction_s: float,
    ego_seq: np.ndarray,
    has_route: bool,
    chain: np.ndarray,
    vstart: np.ndarray,
    step: np.ndarray,
    nseg: np.ndarray,
    C: np.ndarray,
    T: np.ndarray,
    N: np.ndarray,
    H: np.ndarray,
    length_m: np.ndarray,
    n_iter: int,
    along_lane: bool,
    accels: np.ndarray,
    t0: float,
    prune_r2: float,
    margin_m: float,
    dt: float,
    tail_s: float,
    horizon_s: float,
    blend_m: float,
) -> tuple[np.ndarray, bool]:
    """`fast.ego_rho_for_accels` of the rows `rows` (R,) of full state columns (N,), the ego
    rows[0], without gathering them in Python: the ego's reaction ego_reaction_s, everyone
    else's other_reaction_s, brakes brake_by_kind[kind]; ego_seq: the ego's route lanes (used
    if has_route). Returns (rho (C, R) [m^2 s], ok); ok is False (and rho zeros) when a row
    the potential needs has no lane in the table: the caller then projects it with
    `ego_rho_for_accels` (rare)."""
    r = rows.shape[0]
    c = accels.shape[0]
    out = np.zeros((c, r))
    e = rows[0]
    near = np.empty(r, np.int64)  # positions in rows within the prune radius, ego excluded
    k = 0
    for j in range(1, r):
        dx, dy = x[rows[j]] - x[e], y[rows[j]] - y[e]
        if dx * dx + dy * dy <= prune_r2:
            near[k] = j
            k += 1
    if k == 0 or c == 0:
        return out, True
    m = k + 1
    sel = np.empty(m, np.int64)
    for j in range(k):
        sel[j] = rows[near[j]]
    sel[k] = e
    ln = np.empty(m, np.int64)
    for j in range(m):
        ln[j] = lane[sel[j]]
        if along_lane and (ln[j] < 0 or ln[j] >= nseg.shape[0]):
            return out, False
    n_path = chain.shape[1]
    route = np.full(n_path, -1, np.int64)
    if has_route and along_lane:  # procedure._route_path
        start = -1
        for q in range(ego_seq.shape[0]):
            if ego_seq[q] == ln[k]:
                start = q
                break
        seq = (
            ego_seq[start:].astype(np.int64)
            if start >= 0
            else np.concatenate((np.array([ln[k]], np.int64), ego_seq.astype(np.int64)))
        )
        cnt = min(seq.shape[0], n_path)
        for q in range(cnt):
            route[q] = seq[q]
        for q in range(cnt, n_path):
            route[q] = chain[route[cnt - 1], q - cnt + 1]
    gx, gy, gyaw, gv = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    ga, gl, gw = np.empty(m), np.empty(m), np.empty(m)
    react, brake = np.empty(m), np.empty(m)
    for j in range(m):
        i = sel[j]
        gx[j], gy[j], gyaw[j], gv[j], ga[j] = x[i], y[i], yaw[i], v[i], a[i]
        gl[j], gw[j] = length[i], width[i]
        react[j] = other_reaction_s if j < k else ego_reaction_s
        brake[j] = brake_by_kind[np.int64(kind[i])]
    rho = ego_rows_rho(
        gx,
        gy,
        gyaw,
        gv,
        ga,
        gl,
        gw,
        ln,
        react,
        brake,
        route,
        has_route,
        chain,
        vstart,
        step,
        nseg,
        C,
        T,
        N,
        H,
        length_m,
        n_iter,
        True,
        along_lane,
        accels,
        t0,
        margin_m,
        dt,
        tail_s,
        horizon_s,
        blend_m,
    )
    for j in range(k):
        for q in range(c):
            out[q, near[j]] = rho[q, j]
    return out, True
