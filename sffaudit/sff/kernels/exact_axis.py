"""The directional piece bound of the along-lane exact potential (`kernels.exact_lane`): a
piece [u, w] of a pair's window is clear when, on one fixed axis, the projections of the two
footprints provably stay apart (numba).

For a unit axis n = (cos phi, sin phi) fixed in the world, the projected gap of boxes A, B is
G(t) = |n . (c_A(t) - c_B(t))| - e_A(t) - e_B(t), e(t) = hl |cos(theta(t) - phi)| +
hw |sin(theta(t) - phi)| the box's half extent on n. G(t) > 0 proves the boxes disjoint
(separating axis), so area 0. With m_A(u, w) a bound on how far any point of A moves along n
during the piece (and m_B the same), G(t) >= G(u) - m(u, t) and G(t) >= G(w) - m(t, w), both
additive, so G(t) >= (G(u) + G(w) - m_A - m_B) / 2 on [u, w].

The motion along n of a row braking along its lane, whose centre is
P(s, d) = C(s) + d N(s) (`geometry.frame_pose`: C piecewise linear in s with chord C' of
length <= `chord_ratio` and angle chi, N the linearly interpolated unit normal, H the linearly
interpolated heading) at s = s0 + sigma, d = d0 w, w = exp(-sigma / blend_m), heading
theta = H(s) + e0 w, over a piece that covers ds = sigma(w) - sigma(u) of arc length:

- centre along the lane: |n . (C(s_t) - C(s_u))| <= ds * chord_ratio * max |cos(chi - phi)|,
  and |cos(chi - phi)| <= |cos(theta_u - phi)| + |chi - theta_u| with
  |chi - theta_u| <= chord_err + head_rate ds + J + |e0| w_u (chi against H of its segment,
  H along the path, the heading error at u);
- lateral blend: |d_t N_t - d_u N_u| <= |d0| (w_u - w_w) + |d0| w_u normal_rate ds;
- rotation: |e(t) - e(u)| <= half diagonal * |theta_t - theta_u|, |theta_t - theta_u| <=
  head_rate ds + J + |e0| (w_u - w_w) (e is Lipschitz in theta with the half diagonal);
- lane joints: the heading jumps J and the position jumps (centre plus |d0| times the
  normal's jump) of the joints the claim crosses, added in full.

head_rate, normal_rate, chord_err, chord_ratio are the largest over the lanes the claim covers
(`row_bounds`: per-lane tables of `lane_bounds`), not the global maxima, so a row on straight
lanes has them 0, 0, 0, 1 and two cars in neighbouring parallel lanes keep their lateral gap
in the bound whatever their speed. A brake-straight row has all of them 0 (its centre moves
along its fixed heading). The caller adds `exact_lane.PIECE_SLACK_M` on top, for rounding.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from sffaudit.sff.kernels.claims import (
    RA,
    RALONG,
    RBRAKE,
    RD0,
    RE0,
    RHL,
    RHW,
    RREACT,
    RS0,
    RT0,
    RV,
    LaneArrays,
    RowArrays,
    path_count,
    row_pose,
)
from sffaudit.sff.kernels.exact_parts import standing
from sffaudit.sff.kernels.exact_screen import reach_clears
from sffaudit.sff.kernels.geometry import distance, frame_pose, wrap_angle
from sffaudit.sff.kernels.pairs import EPS_T, REACH_SLACK_M

# columns of a row's bound vector (`row_bounds`, (N_BOUNDS,) float64)
(B_HEAD, B_NORMAL, B_CHORD_ERR, B_CHORD, B_JUMP_RAD, B_JUMP_M, B_D0, B_E0, B_HALF_DIAG, B_HL,
 B_HW) = range(11)
N_BOUNDS = 11
WINDOW_SPLIT = 4  # pieces of a window `window_clear` tries when the whole one does not clear


class LaneBounds(NamedTuple):
    """Per-lane geometry bounds of a `LaneArrays` (L lanes): head_rate (L,) [rad/m] max over
    segments of |H_{i+1} - H_i| / step; normal_rate (L,) [1/m] max |N_{i+1} - N_i| / step;
    chord_err (L,) [rad] max over segments and both ends of the angle between the chord
    C_{i+1} - C_i and the heading H at that end; chord_ratio (L,) max |C_{i+1} - C_i| / step;
    ends (L, 2, 5) the frame at s = 0 (ends[:, 0]) and at s = length_m (ends[:, 1]): centre
    x, y [m], normal x, y, heading [rad] (`geometry.frame_pose`), for the joints."""

    head_rate: np.ndarray
    normal_rate: np.ndarray
    chord_err: np.ndarray
    chord_ratio: np.ndarray
    ends: np.ndarray


@njit(cache=True)
def lane_bounds(lt: LaneArrays) -> LaneBounds:
    """`LaneBounds` of the lane tables lt (one pass over the vertices)."""
    n_lanes = lt.nseg.shape[0]
    head = np.zeros(n_lanes)
    normal = np.zeros(n_lanes)
    err = np.zeros(n_lanes)
    ratio = np.zeros(n_lanes)
    ends = np.zeros((n_lanes, 2, 5))
    for ln in range(n_lanes):
        for e in range(2):
            s_e = lt.length_m[ln] if e else 0.0
            x0, y0, h0 = frame_pose(lt.vstart, lt.step, lt.nseg, lt.C, lt.N, lt.H, ln, s_e, 0.0)
            x1, y1, _ = frame_pose(lt.vstart, lt.step, lt.nseg, lt.C, lt.N, lt.H, ln, s_e, 1.0)
            ends[ln, e, 0], ends[ln, e, 1], ends[ln, e, 4] = x0, y0, h0
            ends[ln, e, 2], ends[ln, e, 3] = x1 - x0, y1 - y0
        h = lt.step[ln]
        for k in range(lt.nseg[ln]):
            i = lt.vstart[ln] + k
            ex, ey = lt.C[i + 1, 0] - lt.C[i, 0], lt.C[i + 1, 1] - lt.C[i, 1]
            dh = lt.H[i + 1] - lt.H[i]
            head[ln] = max(head[ln], abs(dh) / h)
            dn = math.hypot(lt.N[i + 1, 0] - lt.N[i, 0], lt.N[i + 1, 1] - lt.N[i, 1])
            normal[ln] = max(normal[ln], dn / h)
            chord = math.hypot(ex, ey)
            ratio[ln] = max(ratio[ln], chord / h)
            if chord > 0.0:
                # chi - H(s) is linear on the segment: its extremes are at the two ends
                off0 = wrap_angle(math.atan2(ey, ex) - lt.H[i])
                err[ln] = max(err[ln], abs(off0), abs(off0 - dh))
    return LaneBounds(head, normal, err, ratio, ends)


@njit(cache=True, inline="always")
def row_bounds(ra: RowArrays, lb: LaneBounds, i: int, out: np.ndarray) -> None:
    """Bound vector of row i over its whole claim (arc length s0 ... s0 + sigma(stop)) into
    out (N_BOUNDS,): the largest `LaneBounds` over the path lanes that `claims.fill_poses`
    can select there, the summed heading [rad] and position [m] jumps at the joints between
    them, |d0| [m], |e0| [rad], the half diagonal, half length and half width [m]. A
    brake-straight row: all rates and jumps 0, chord ratio 1. fill_poses leaves lane j - 1
    at s = off[j] - off[j - 1], its length up to rounding (1e-14 m, far inside the caller's
    slack), so a joint's jumps are those between the two lanes' end frames."""
    rm, plane, off = ra.rm, ra.plane, ra.off
    for c in range(N_BOUNDS):
        out[c] = 0.0
    out[B_CHORD] = 1.0
    out[B_HALF_DIAG] = math.hypot(rm[i, RHL], rm[i, RHW])
    out[B_HL], out[B_HW] = rm[i, RHL], rm[i, RHW]
    if rm[i, RALONG] == 0.0:
        return
    d0 = abs(rm[i, RD0])
    out[B_D0], out[B_E0] = d0, abs(rm[i, RE0])
    n_path = plane.shape[1]
    n_valid = path_count(plane, i)
    s_lo = rm[i, RS0]
    s_hi = s_lo + distance(rm[i, RV], rm[i, RA], rm[i, RREACT], rm[i, RBRAKE], math.inf)
    j_lo, j_hi = 0, 0  # the path entries fill_poses picks at s_lo and s_hi (as it counts)
    for q in range(1, n_path):
        if off[i, q] <= s_lo:
            j_lo += 1
        if off[i, q] <= s_hi:
            j_hi += 1
    j_lo = max(min(j_lo, n_valid - 1), 0)
    j_hi = max(min(j_hi, n_valid - 1), 0)
    out[B_CHORD] = 0.0
    for j in range(j_lo, j_hi + 1):
        ln = max(plane[i, j], 0)
        out[B_HEAD] = max(out[B_HEAD], lb.head_rate[ln])
        out[B_NORMAL] = max(out[B_NORMAL], lb.normal_rate[ln])
        out[B_CHORD_ERR] = max(out[B_CHORD_ERR], lb.chord_err[ln])
        out[B_CHORD] = max(out[B_CHORD], lb.chord_ratio[ln])
        if j > j_lo:  # the joint from the previous path lane (at its end) onto this one
            e0_, e1_ = lb.ends[max(plane[i, j - 1], 0), 1], lb.ends[ln, 0]
            jump_n = math.hypot(e1_[2] - e0_[2], e1_[3] - e0_[3])
            out[B_JUMP_RAD] += abs(wrap_angle(e1_[4] - e0_[4]))
            out[B_JUMP_M] += math.hypot(e1_[0] - e0_[0], e1_[1] - e0_[1]) + d0 * jump_n


@njit(cache=True, inline="always")
def arc(rm: np.ndarray, i: int, t: float) -> float:
    """Arc length [m] row i covers by absolute time t [s]."""
    return distance(rm[i, RV], rm[i, RA], rm[i, RREACT], rm[i, RBRAKE], t - rm[i, RT0])


@njit(cache=True, inline="always")
def axis_motion(
    bd: np.ndarray, i: int, cos_u: float, ds: float, w_u: float, w_w: float
) -> float:
    """Bound [m] on how far any point of a row's footprint moves along an axis over a piece
    (module docstring): bd (2, N_BOUNDS) bound vectors, i the row's entry, cos_u =
    |cos(theta_u - phi)| of its heading at the piece start, ds [m] the arc length it covers,
    w_u >= w_w its blend weights at the piece ends."""
    head, jump = bd[i, B_HEAD], bd[i, B_JUMP_RAD]
    d0, e0 = bd[i, B_D0], bd[i, B_E0]
    cos_max = min(1.0, cos_u + bd[i, B_CHORD_ERR] + head * ds + jump + e0 * w_u)
    rot = head * ds + jump + e0 * (w_u - w_w)
    return (ds * bd[i, B_CHORD] * cos_max + d0 * (w_u - w_w) + d0 * w_u * bd[i, B_NORMAL] * ds
            + bd[i, B_JUMP_M] + bd[i, B_HALF_DIAG] * rot)


@njit(cache=True, inline="always")
def _extent(nx: float, ny: float, c: float, s: float, hl: float, hw: float) -> float:
    """Half extent [m] on the unit axis (nx, ny) of a box with heading (cos, sin) = (c, s) and
    half sizes hl, hw [m]: hl |cos(theta - phi)| + hw |sin(theta - phi)|."""
    return hl * abs(nx * c + ny * s) + hw * abs(nx * s - ny * c)


@njit(cache=True, inline="always")
def axis_clear(
    pu: tuple[float, float, float, float, float, float],
    pw: tuple[float, float, float, float, float, float],
    arcs: tuple[float, float, float, float],
    bd: np.ndarray, blend_m: float, slack_m: float,
) -> bool:
    """True only if the footprints of rows a, b stay apart on the whole piece [u, w] (module
    docstring), tried on the four edge normals of both boxes at either end.

    pu, pw: poses at u and w, (x_a, y_a [m], heading_a [rad], x_b, y_b, heading_b); arcs: arc
    lengths [m] since RT0 of row a at u and w, then of row b at u and w; bd (2, N_BOUNDS) the
    rows' `row_bounds`; slack_m [m] the margin the bound must clear."""
    hla, hwa, hlb, hwb = bd[0, B_HL], bd[0, B_HW], bd[1, B_HL], bd[1, B_HW]
    cau, sau = math.cos(pu[2]), math.sin(pu[2])
    cbu, sbu = math.cos(pu[5]), math.sin(pu[5])
    caw, saw = math.cos(pw[2]), math.sin(pw[2])
    cbw, sbw = math.cos(pw[5]), math.sin(pw[5])
    dxu, dyu, dxw, dyw = pu[0] - pu[3], pu[1] - pu[4], pw[0] - pw[3], pw[1] - pw[4]
    wau, waw = math.exp(-arcs[0] / blend_m), math.exp(-arcs[1] / blend_m)
    wbu, wbw = math.exp(-arcs[2] / blend_m), math.exp(-arcs[3] / blend_m)
    for j in range(8):
        if j < 2:
            nx, ny = cau, sau
        elif j < 4:
            nx, ny = cbu, sbu
        elif j < 6:
            nx, ny = caw, saw
        else:
            nx, ny = cbw, sbw
        if j % 2:
            nx, ny = -ny, nx
        g_u = (abs(nx * dxu + ny * dyu) - _extent(nx, ny, cau, sau, hla, hwa)
               - _extent(nx, ny, cbu, sbu, hlb, hwb))
        g_w = (abs(nx * dxw + ny * dyw) - _extent(nx, ny, caw, saw, hla, hwa)
               - _extent(nx, ny, cbw, sbw, hlb, hwb))
        if g_u + g_w <= 2.0 * slack_m:
            continue
        move = axis_motion(bd, 0, abs(nx * cau + ny * sau), arcs[1] - arcs[0], wau, waw)
        move += axis_motion(bd, 1, abs(nx * cbu + ny * sbu), arcs[3] - arcs[2], wbu, wbw)
        if 0.5 * (g_u + g_w - move) > slack_m:
            return True
    return False


@njit(cache=True, inline="always")
def node_pair(p: np.ndarray, q: np.ndarray, k: int) -> tuple[float, float, float, float,
                                                                  float, float]:
    """The pose tuple of `axis_clear` at node k of the pose arrays p (row a) and q (row b),
    rows 0-2 (x, y [m], heading [rad])."""
    return p[0, k], p[1, k], p[2, k], q[0, k], q[1, k], q[2, k]


@njit(cache=True, inline="always")
def _fill_node(
    ra: RowArrays, lt: LaneArrays, a: int, b: int, na: int, nb: int, t: float, blend_m: float,
    nodes: np.ndarray, k: int,
) -> None:
    """Poses and arc lengths of rows a, b (na, nb valid path lanes) at absolute time t [s]
    into column k of nodes (8, K): rows 0-2 and 3-5 the poses, 6-7 the arc lengths [m]."""
    rm = ra.rm
    nodes[6, k], nodes[7, k] = arc(rm, a, t), arc(rm, b, t)
    nodes[0, k], nodes[1, k], nodes[2, k] = row_pose(
        rm, ra.plane, ra.off, na, a, nodes[6, k], blend_m, lt.vstart, lt.step, lt.nseg, lt.C,
        lt.N, lt.H,
    )
    nodes[3, k], nodes[4, k], nodes[5, k] = row_pose(
        rm, ra.plane, ra.off, nb, b, nodes[7, k], blend_m, lt.vstart, lt.step, lt.nseg, lt.C,
        lt.N, lt.H,
    )


@njit(cache=True, inline="always")
def _pieces_clear(
    nodes: np.ndarray, n_piece: int, bd: np.ndarray, blend_m: float, slack_m: float
) -> bool:
    """True only if `axis_clear` clears each piece between consecutive columns 0 ... n_piece
    of nodes (`_fill_node`)."""
    for k in range(n_piece):
        pu = (nodes[0, k], nodes[1, k], nodes[2, k], nodes[3, k], nodes[4, k], nodes[5, k])
        pw = (nodes[0, k + 1], nodes[1, k + 1], nodes[2, k + 1], nodes[3, k + 1],
              nodes[4, k + 1], nodes[5, k + 1])
        arcs = (nodes[6, k], nodes[6, k + 1], nodes[7, k], nodes[7, k + 1])
        if not axis_clear(pu, pw, arcs, bd, blend_m, slack_m):
            return False
    return True


@njit(cache=True)
def window_clear(
    ra: RowArrays, lt: LaneArrays, lb: LaneBounds, ia: np.ndarray, ib: np.ndarray,
    t0_s: np.ndarray, t_end_s: np.ndarray, blend_m: float, kappa: float, slack_m: float,
) -> np.ndarray:
    """(P,) bool: True only where the pair (ia, ib) (P,) of rows, one of which brakes along a
    lane, has area 0 at every instant of [t0_s, t_end_s) (P,) [s]: the reach bound clears the
    window (`exact_screen.reach_clears`, slack 2 * `pairs.REACH_SLACK_M`, curvature bound
    kappa [1/m]), or `axis_clear` clears the one piece from t0 to t_end, or each of
    WINDOW_SPLIT equal pieces (the heading terms of the bound grow with the square of a
    piece's arc length). One loop over the pairs with every pose inline (`claims.row_pose`),
    so a pair costs a few poses and no kernel call. Brake-straight pairs and windows starting
    before a row's RT0: False."""
    rm, plane = ra.rm, ra.plane
    out = np.zeros(ia.shape[0], np.bool_)
    bd = np.empty((2, N_BOUNDS))
    nodes = np.empty((8, WINDOW_SPLIT + 1))
    for q in range(ia.shape[0]):
        a, b = min(ia[q], ib[q]), max(ia[q], ib[q])
        t0, t1 = t0_s[q], t_end_s[q]
        if (not t1 > t0 or (rm[a, RALONG] == 0.0 and rm[b, RALONG] == 0.0)
                or t0 < rm[a, RT0] - EPS_T or t0 < rm[b, RT0] - EPS_T):
            continue
        if reach_clears(rm, a, b, t0, t1, kappa, blend_m, 2.0 * REACH_SLACK_M):
            out[q] = True
            continue
        row_bounds(ra, lb, a, bd[0])
        row_bounds(ra, lb, b, bd[1])
        na, nb = path_count(plane, a), path_count(plane, b)
        _fill_node(ra, lt, a, b, na, nb, t0, blend_m, nodes, 0)
        _fill_node(ra, lt, a, b, na, nb, t1, blend_m, nodes, WINDOW_SPLIT)
        for r in range(8):
            nodes[r, 1] = nodes[r, WINDOW_SPLIT]
        if _pieces_clear(nodes, 1, bd, blend_m, slack_m):
            out[q] = True
            continue
        if standing(rm, a) and standing(rm, b):
            continue  # nothing moves: each quarter's test is the whole window's
        for k in range(1, WINDOW_SPLIT):
            _fill_node(ra, lt, a, b, na, nb, t0 + (t1 - t0) * k / WINDOW_SPLIT, blend_m,
                       nodes, k)
        out[q] = _pieces_clear(nodes, WINDOW_SPLIT, bd, blend_m, slack_m)
    return out
