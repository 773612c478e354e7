"""The along-lane part of the exact potential (`kernels.exact`): adaptive Gauss-Kronrod
(3-point Gauss embedded in 7-point Kronrod) over the motion phases of two rows, poses from
`claims.fill_poses`, on the pieces the sound screens (`exact_screen`, and the directional bound
of `exact_axis` on spans, coarse and fine pieces) do not clear."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sffaudit.sff.kernels.claims import (
    RA,
    RALONG,
    RBRAKE,
    RE0,
    RHL,
    RHW,
    RREACT,
    RT0,
    RV,
    LaneArrays,
    RowArrays,
    fill_poses,
)
from sffaudit.sff.kernels.exact_axis import LaneBounds, axis_clear, node_pair, row_bounds
from sffaudit.sff.kernels.exact_parts import breakpoints, phases
from sffaudit.sff.kernels.exact_screen import clear_until, fine_gaps, node_gaps, refine, sat_xy
from sffaudit.sff.kernels.geometry import distance, rect_area
from sffaudit.sff.kernels.pairs import EPS_T, REACH_SLACK_M, displacement_rate

DEPTH_CAP = 24  # bisection depth of the along-lane rule
ABS_FLOOR = 1e-12  # [m^2 s] absolute acceptance floor of one along-lane subinterval
MAX_PIECES = 64  # most initial pieces per along-lane phase
# Slack [m] of the piece bound: the poses at the piece ends are exact, only the motion in
# between is bounded (by the padded rate), and lane joints move a pose by millimetres more
# than the smooth bound says (`pairs.REACH_SLACK_M` is the far looser reach-bound slack)
PIECE_SLACK_M = 0.05
COARSE = 8  # coarse pieces per phase, each bounded before its fine pieces are
SPAN_STRIDE = 4  # coarse pieces per span of the screen's first round
# [m] a separating-axis gap above this proves area 0 without clipping (rounding is ~1e-15 m)
SAT_APART_M = 1e-9
EDGE_ITERS = 40  # regula falsi steps locating an edge of the contact
EDGE_TOL_M = 1e-10  # [m] separating-axis gap at which an edge counts as located
EDGE_TOL_S = 1e-12  # [s] bracket width at which an edge counts as located
# the interval ends (weight 0: they only reveal an overlap hiding beyond the outer nodes),
# then the 7 Kronrod nodes; the 3 Gauss nodes are entries 2, 4, 6
_KX = np.array([
    -1.0, -0.96049126870802028342, -0.77459666924148337704, -0.43424374934680255800, 0.0,
    0.43424374934680255800, 0.77459666924148337704, 0.96049126870802028342, 1.0,
])
_KW = np.array([
    0.0, 0.10465622602646726519, 0.26848808986833344073, 0.40139741477596222291,
    0.45091653865847414235, 0.40139741477596222291, 0.26848808986833344073,
    0.10465622602646726519, 0.0,
])


@njit(cache=True)
def lane_areas(
    ra: RowArrays, lt: LaneArrays, a: int, b: int, blend_m: float, tau: np.ndarray, n: int,
    pa: np.ndarray, pb: np.ndarray, out: np.ndarray, buf: np.ndarray,
) -> None:
    """Overlaps [m^2] of rows a and b at elapsed times tau[0, :n] (row a) and tau[1, :n]
    (row b) into out[:n]; poses into pa, pb (3, >= n). Boxes apart by the circle test or by
    more than SAT_APART_M on a separating axis have area exactly 0 (no clipping)."""
    rm = ra.rm
    fill_poses(ra, a, blend_m, tau[0], n, lt, pa)
    fill_poses(ra, b, blend_m, tau[1], n, lt, pb)
    hla, hwa, hlb, hwb = rm[a, RHL], rm[a, RHW], rm[b, RHL], rm[b, RHW]
    rad = math.hypot(hla, hwa) + math.hypot(hlb, hwb)
    for k in range(n):
        dx, dy = pa[0, k] - pb[0, k], pa[1, k] - pb[1, k]
        out[k] = 0.0
        if dx * dx + dy * dy < rad * rad and sat_xy(
            pa[0, k], pa[1, k], pa[2, k], hla, hwa, pb[0, k], pb[1, k], pb[2, k], hlb, hwb
        ) <= SAT_APART_M:
            out[k] = rect_area(pa[0, k], pa[1, k], pa[2, k], hla, hwa,
                               pb[0, k], pb[1, k], pb[2, k], hlb, hwb, buf)


@njit(cache=True, inline="always")
def sat_gap(pa: np.ndarray, pb: np.ndarray, k: int, hla: float, hwa: float, hlb: float,
            hwb: float) -> float:
    """Largest separating-axis gap [m] of the boxes at poses pa[:, k], pb[:, k] (3, K) over
    the four edge normals (`exact_screen.sat_xy`): a lower bound on their Euclidean distance
    (negative if they overlap)."""
    return sat_xy(pa[0, k], pa[1, k], pa[2, k], hla, hwa, pb[0, k], pb[1, k], pb[2, k], hlb,
                  hwb)


@njit(cache=True, inline="always")
def _motion(rm: np.ndarray, i: int, u: float, w: float) -> float:
    """Arc length [m] row i covers between absolute times u <= w [s]."""
    v, a, r, b, t0 = rm[i, RV], rm[i, RA], rm[i, RREACT], rm[i, RBRAKE], rm[i, RT0]
    return distance(v, a, r, b, w - t0) - distance(v, a, r, b, u - t0)


@njit(cache=True)
def piece_gaps(
    ra: RowArrays, lt: LaneArrays, a: int, b: int, blend_m: float, u: float, w: float, n: int,
    tau: np.ndarray, pa: np.ndarray, pb: np.ndarray, out: np.ndarray,
) -> None:
    """`sat_gap` [m] of rows a, b at the n + 1 times u + (w - u) k / n into out[:n + 1]
    (poses into pa, pb (3, >= n + 1); tau (2, >= n + 1) scratch)."""
    rm = ra.rm
    for k in range(n + 1):
        t = u if n == 0 else u + (w - u) * k / n
        tau[0, k], tau[1, k] = t - rm[a, RT0], t - rm[b, RT0]
    fill_poses(ra, a, blend_m, tau[0], n + 1, lt, pa)
    fill_poses(ra, b, blend_m, tau[1], n + 1, lt, pb)
    for k in range(n + 1):
        out[k] = sat_gap(pa, pb, k, rm[a, RHL], rm[a, RHW], rm[b, RHL], rm[b, RHW])


@njit(cache=True)
def contact_edge(
    ra: RowArrays, lt: LaneArrays, a: int, b: int, blend_m: float, tl: float, tr: float,
    tau: np.ndarray, pa: np.ndarray, pb: np.ndarray, gl_out: np.ndarray,
) -> float:
    """A time [s] in [tl, tr] where the separating-axis gap of rows a, b changes sign (the
    edge of the contact; the gap has opposite signs at tl and tr): Illinois regula falsi on
    the gap, to |gap| <= EDGE_TOL_M or a bracket of EDGE_TOL_S. gl_out: scratch (2,)."""
    piece_gaps(ra, lt, a, b, blend_m, tl, tr, 1, tau, pa, pb, gl_out)
    gl, gr = gl_out[0], gl_out[1]
    left_out = gl >= 0.0
    side = 0
    tm = 0.5 * (tl + tr)
    for _ in range(EDGE_ITERS):
        tm = tr - gr * (tr - tl) / (gr - gl) if gr != gl else 0.5 * (tl + tr)
        if not tl < tm < tr:
            tm = 0.5 * (tl + tr)
        piece_gaps(ra, lt, a, b, blend_m, tm, tm, 0, tau, pa, pb, gl_out)
        gm = gl_out[0]
        if abs(gm) <= EDGE_TOL_M:
            break
        if (gm >= 0.0) == left_out:
            tl, gl = tm, gm
            if side == -1:
                gr *= 0.5
            side = -1
        else:
            tr, gr = tm, gm
            if side == 1:
                gl *= 0.5
            side = 1
        if tr - tl <= EDGE_TOL_S:
            break
    return tm


@njit(cache=True, inline="always")
def _plan(span: float, rate: float, size: float, ta: float, t_c: float) -> tuple[int, int, int]:
    """(fine pieces, coarse pieces, first coarse piece not ending by t_c [s]) of a motion
    phase [ta, ta + span) [s]."""
    h0 = span if rate <= 0.0 else max(size / rate, 1e-3)
    n_fine = min(max(int(math.ceil(span / h0)), 1), MAX_PIECES)
    n_coarse = min(n_fine, COARSE)
    c0 = 0
    while c0 < n_coarse and ta + span * (c0 + 1) / n_coarse <= t_c:
        c0 += 1
    return n_fine, n_coarse, c0


@njit(cache=True, inline="always")
def _rest_clear(rm: np.ndarray, a: int, b: int, scr: np.ndarray, k: int, ntau: np.ndarray,
                pt_a: float, pt_b: float) -> bool:
    """True only if the footprints are apart at the elapsed times ntau[:, 0] [s] of the rest
    phase: screen node k (before them) has gap g (refined) and g minus how far any point
    moves from node k to then exceeds PIECE_SLACK_M."""
    move = pt_a * (distance(rm[a, RV], rm[a, RA], rm[a, RREACT], rm[a, RBRAKE], ntau[0, 0])
                   - scr[11, k])
    move += pt_b * (distance(rm[b, RV], rm[b, RA], rm[b, RREACT], rm[b, RBRAKE], ntau[1, 0])
                    - scr[12, k])
    refine(rm, a, b, scr, k)
    return scr[9, k] - move > PIECE_SLACK_M


@njit(cache=True)
def lane_pair(
    ra: RowArrays, lt: LaneArrays, a: int, b: int, t0: float, t1: float, blend_m: float,
    rel_tol: float, kappa: float, lb: LaneBounds, brk: np.ndarray, tau: np.ndarray,
    pa: np.ndarray, pb: np.ndarray, area: np.ndarray, gaps: np.ndarray, ntau: np.ndarray,
    stack: np.ndarray, buf: np.ndarray, scr: np.ndarray, bd: np.ndarray,
) -> tuple[float, float, float]:
    """(rho [m^2 s], largest overlap at a node [m^2], its time [s]) over [t0, t1) when a row
    brakes along a lane: adaptive Gauss-Kronrod (module docstring) on the pieces the screen
    (`exact_screen`) does not clear. Scratch: tau (2, K), pa, pb (6, K) (rows 0-2 piece ends,
    3-5 nodes), area (K,), gaps (4, K) fine piece flags (row 0), gaps (row 1), arc lengths
    [m] (rows 2, 3), K = MAX_PIECES + 1; ntau (2, 9) node times; stack (DEPTH_CAP + 2, 4); scr
    (SCR_ROWS, MAX_NODES) the coarse screen; bd (2, exact_axis.N_BOUNDS) the rows'
    directional bounds (`exact_axis.row_bounds` of lb), for the pieces (`exact_axis`)."""
    rm = ra.rm
    ends_a, ends_b, node_a, node_b = pa[0:3], pb[0:3], pa[3:6], pb[3:6]
    row_bounds(ra, lb, a, bd[0])
    row_bounds(ra, lb, b, bd[1])
    t_c = clear_until(rm, a, b, t0, t1, kappa, blend_m, 2.0 * REACH_SLACK_M)  # [t0, t_c] clear
    if t_c >= t1:
        return 0.0, 0.0, math.nan
    t0a, t0b = rm[a, RT0], rm[b, RT0]
    use_axis = t0 >= max(t0a, t0b) - EPS_T  # the directional bound needs sigma >= 0
    _, tsa, _, v1a = phases(rm, a)
    _, tsb, _, v1b = phases(rm, b)
    ga = displacement_rate(rm, a, kappa, blend_m)
    gb = displacement_rate(rm, b, kappa, blend_m)
    rate = ga * max(rm[a, RV], v1a) + gb * max(rm[b, RV], v1b)
    hla, hwa, hlb, hwb = rm[a, RHL], rm[a, RHW], rm[b, RHL], rm[b, RHW]
    size = min(hla, hwa, hlb, hwb)
    # how far any point of a footprint moves per metre of arc length: the centre's rate plus
    # the half diagonal times the heading's rate (lane curvature + decaying heading error,
    # padded 1.5x; 0 when braking straight)
    rot_a = 0.0 if rm[a, RALONG] == 0.0 else 1.5 * (kappa + abs(rm[a, RE0]) / blend_m)
    rot_b = 0.0 if rm[b, RALONG] == 0.0 else 1.5 * (kappa + abs(rm[b, RE0]) / blend_m)
    pt_a = ga + math.hypot(hla, hwa) * rot_a
    pt_b = gb + math.hypot(hlb, hwb) * rot_b
    scr_a, scr_b = scr[3:6], scr[6:9]
    nb = breakpoints(rm, a, b, t0, t1, brk)
    # the coarse nodes of all motion phases past t_c; every SPAN_STRIDE-th (and each phase's
    # last) is evaluated first, in one call per row
    m = 0
    ns = 0
    for ph in range(nb - 1):
        ta, tb = brk[ph], brk[ph + 1]
        span = tb - ta
        if span <= 0.0 or tb <= t_c or (ta >= tsa - EPS_T and ta >= tsb - EPS_T):
            continue
        _, n_coarse, c0 = _plan(span, rate, size, ta, t_c)
        if c0 < n_coarse:
            for c in range(c0, n_coarse + 1):
                scr[0, m], scr[1, m] = ta + span * c / n_coarse, 0.0
                if (c - c0) % SPAN_STRIDE == 0 or c == n_coarse:
                    scr[2, ns] = m
                    ns += 1
                m += 1
    if ns > 0:
        node_gaps(ra, lt, a, b, blend_m, scr, ns)
    # a span between two evaluated nodes is clear by the piece test on its ends (the motion
    # bound is additive); the inner nodes of the others are evaluated next
    n_in = 0
    for j in range(ns - 1):
        k0, k1 = int(scr[2, j]), int(scr[2, j + 1])
        if k1 - k0 == 1 or scr[0, k1] <= scr[0, k0]:
            continue  # one piece (tested below), or a boundary between two phases
        move = pt_a * (scr[11, k1] - scr[11, k0]) + pt_b * (scr[12, k1] - scr[12, k0])
        if 0.5 * (scr[9, k0] + scr[9, k1] - move) <= PIECE_SLACK_M:
            refine(rm, a, b, scr, k0)
            refine(rm, a, b, scr, k1)
        if 0.5 * (scr[9, k0] + scr[9, k1] - move) > PIECE_SLACK_M or use_axis and axis_clear(
            node_pair(scr_a, scr_b, k0), node_pair(scr_a, scr_b, k1),
            (scr[11, k0], scr[11, k1], scr[12, k0], scr[12, k1]), bd, blend_m, PIECE_SLACK_M,
        ):
            for k in range(k0, k1):
                scr[1, k] = 1.0
        else:
            for k in range(k0 + 1, k1):
                scr[2, ns + n_in] = k
                n_in += 1
    if n_in > 0:
        for j in range(n_in):
            scr[2, j] = scr[2, ns + j]
        node_gaps(ra, lt, a, b, blend_m, scr, n_in)
    acc = 0.0
    best = 0.0
    t_best = math.nan
    m = 0
    for ph in range(nb - 1):
        ta, tb = brk[ph], brk[ph + 1]
        span = tb - ta
        if span <= 0.0 or tb <= t_c:
            continue  # an empty phase, or one the reach bound clears
        if ta >= tsa - EPS_T and ta >= tsb - EPS_T:  # both at rest: one pose each
            ntau[0, 0], ntau[1, 0] = 0.5 * (ta + tb) - t0a, 0.5 * (ta + tb) - t0b
            if m > 0 and _rest_clear(rm, a, b, scr, m - 1, ntau, pt_a, pt_b):
                continue  # apart at the last screen node and (standing) ever after
            lane_areas(ra, lt, a, b, blend_m, ntau, 1, node_a, node_b, area, buf)
            acc += area[0] * span
            if area[0] > best:
                best, t_best = area[0], 0.5 * (ta + tb)
            continue
        n_fine, n_coarse, c0 = _plan(span, rate, size, ta, t_c)
        if c0 >= n_coarse:
            continue
        for c in range(c0, n_coarse):
            k = m + c - c0
            if scr[1, k] != 0.0:
                continue  # inside a clear span
            cu, cw = ta + span * c / n_coarse, ta + span * (c + 1) / n_coarse
            move = pt_a * (scr[11, k + 1] - scr[11, k]) + pt_b * (scr[12, k + 1] - scr[12, k])
            if 0.5 * (scr[9, k] + scr[9, k + 1] - move) > PIECE_SLACK_M:
                continue  # the footprints stay apart over the whole coarse piece
            refine(rm, a, b, scr, k)
            refine(rm, a, b, scr, k + 1)
            if 0.5 * (scr[9, k] + scr[9, k + 1] - move) > PIECE_SLACK_M or use_axis and axis_clear(
                node_pair(scr_a, scr_b, k), node_pair(scr_a, scr_b, k + 1),
                (scr[11, k], scr[11, k + 1], scr[12, k], scr[12, k + 1]), bd, blend_m,
                PIECE_SLACK_M,
            ):
                continue
            nf = max(n_fine // n_coarse, 1)
            fine_gaps(ra, lt, a, b, blend_m, cu, cw, nf, tau, ends_a, ends_b, gaps[1])
            for f in range(nf + 1):  # arc lengths at the fine nodes, for the axis test
                gaps[2, f] = distance(rm[a, RV], rm[a, RA], rm[a, RREACT], rm[a, RBRAKE], tau[0, f])
                gaps[3, f] = distance(rm[b, RV], rm[b, RA], rm[b, RREACT], rm[b, RBRAKE], tau[1, f])
            # which fine pieces are clear, decided before the rule reuses the pose buffers
            for f in range(nf):
                u0, w0 = cu + (cw - cu) * f / nf, cu + (cw - cu) * (f + 1) / nf
                move = pt_a * _motion(rm, a, u0, w0) + pt_b * _motion(rm, b, u0, w0)
                gaps[0, f] = 1.0 if (
                    w0 <= t_c  # the reach bound clears this piece
                    or 0.5 * (gaps[1, f] + gaps[1, f + 1] - move) > PIECE_SLACK_M
                    or use_axis and axis_clear(
                        node_pair(ends_a, ends_b, f), node_pair(ends_a, ends_b, f + 1),
                        (gaps[2, f], gaps[2, f + 1], gaps[3, f], gaps[3, f + 1]), bd, blend_m,
                        PIECE_SLACK_M,
                    )
                ) else 0.0
            for f in range(nf):
                if gaps[0, f] != 0.0:
                    continue  # ... the footprints stay apart over this piece
                u0, w0 = cu + (cw - cu) * f / nf, cu + (cw - cu) * (f + 1) / nf
                acc, best, t_best = _adaptive(
                    ra, lt, a, b, blend_m, rel_tol, u0, w0, acc, best, t_best, tau, ends_a,
                    ends_b, node_a, node_b, ntau, area, stack, buf,
                )
        m += n_coarse + 1 - c0
    return acc, best, t_best


@njit(cache=True)
def _adaptive(
    ra: RowArrays, lt: LaneArrays, a: int, b: int, blend_m: float, rel_tol: float, u0: float,
    w0: float, acc: float, best: float, t_best: float, tau: np.ndarray, ends_a: np.ndarray,
    ends_b: np.ndarray, node_a: np.ndarray, node_b: np.ndarray, ntau: np.ndarray,
    area: np.ndarray, stack: np.ndarray, buf: np.ndarray,
) -> tuple[float, float, float]:
    """The adaptive rule on one piece [u0, w0) [s]: returns the running (rho, best, t_best)."""
    rm = ra.rm
    t0a, t0b = rm[a, RT0], rm[b, RT0]
    gtmp = area[9:11]  # scratch beyond the 9 nodes
    stack[0, 0], stack[0, 1] = u0, w0
    stack[0, 2], stack[0, 3] = 0.0, 0.0
    top = 1
    while top > 0:
        top -= 1
        u, w, depth = stack[top, 0], stack[top, 1], stack[top, 2]
        flags = int(stack[top, 3])  # 1 / 2: the left / right end is a located edge
        mid, half = 0.5 * (u + w), 0.5 * (w - u)
        for j in range(9):
            t = mid + _KX[j] * half
            ntau[0, j], ntau[1, j] = t - t0a, t - t0b
        lane_areas(ra, lt, a, b, blend_m, ntau, 9, node_a, node_b, area, buf)
        j_lo, j_hi = (1 if flags & 1 else 0), (8 if flags & 2 else 9)
        peak, low = area[j_lo], area[j_lo]
        for j in range(j_lo + 1, j_hi):
            peak, low = max(peak, area[j]), min(low, area[j])
        if low == 0.0 and peak > 0.0 and depth < DEPTH_CAP:
            # an edge of the contact lies inside: both rules would integrate the smooth
            # continuation, so locate the edge between neighbouring nodes and split there
            j = j_lo
            while (area[j] == 0.0) == (area[j + 1] == 0.0):
                j += 1
            edge = contact_edge(ra, lt, a, b, blend_m, mid + _KX[j] * half,
                                mid + _KX[j + 1] * half, tau, ends_a, ends_b, gtmp)
            stack[top, 0], stack[top, 1] = edge, w
            stack[top, 2], stack[top, 3] = depth + 1.0, float(1 | (flags & 2))
            stack[top + 1, 0], stack[top + 1, 1] = u, edge
            stack[top + 1, 2], stack[top + 1, 3] = depth + 1.0, float((flags & 1) | 2)
            top += 2
            continue
        kron = 0.0
        for j in range(1, 8):
            kron += _KW[j] * area[j]
        kron *= half
        gauss = half * (5.0 * area[2] + 8.0 * area[4] + 5.0 * area[6]) / 9.0
        tol = max(rel_tol * max(abs(acc), abs(kron)), ABS_FLOOR)
        if abs(kron - gauss) <= tol or depth >= DEPTH_CAP:
            acc += kron
            for j in range(9):
                if area[j] > best:
                    best, t_best = area[j], mid + _KX[j] * half
        else:
            stack[top, 0], stack[top, 1] = mid, w
            stack[top, 2], stack[top, 3] = depth + 1.0, float(flags & 2)
            stack[top + 1, 0], stack[top + 1, 1] = u, mid
            stack[top + 1, 2], stack[top + 1, 3] = depth + 1.0, float(flags & 1)
            top += 2
    return acc, best, t_best
