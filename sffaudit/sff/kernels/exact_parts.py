"""Pieces of the exact potential (`kernels.exact`): the braking phases of a row in closed
form, small root and sort helpers, and the exact integral of two brake-straight rows
(event method, see `kernels.exact`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sffaudit.sff.kernels.claims import RA, RBRAKE, RHL, RHW, RREACT, RT0, RV, RX, RY, RYAW
from sffaudit.sff.kernels.geometry import distance, rect_area
from sffaudit.sff.kernels.pairs import EPS_T

SEG_SLACK_M = 1e-6  # [m] a corner this close to an edge's end counts as on the edge
_G3 = 0.7745966692414834  # sqrt(3/5): 3-point Gauss-Legendre nodes 0, +-_G3


@njit(cache=True, inline="always")
def standing(rm: np.ndarray, i: int) -> bool:
    """True when row i never moves: no speed and an acceleration that cannot start it (its
    arc length `geometry.distance` is 0 at every elapsed time)."""
    return rm[i, RV] <= 0.0 and rm[i, RA] <= 0.0


@njit(cache=True, inline="always")
def phases(rm: np.ndarray, i: int) -> tuple[float, float, float, float]:
    """Row i's absolute end of the reaction phase and standstill time [s], the arc length [m]
    and speed [m/s] at the end of the reaction phase (the formulas of `geometry.distance`).
    A `standing` row is at rest from RT0 on: its reaction time holds no motion, so it opens
    no motion phase (two standing rows take the closed form area * span of the rest phase,
    not the quadrature of a phase in which nothing moves)."""
    v, a, r, b = rm[i, RV], rm[i, RA], rm[i, RREACT], rm[i, RBRAKE]
    r1 = 0.0 if standing(rm, i) else (min(r, v / -a) if a < 0 else r)
    v1 = max(v + a * r1, 0.0)
    s1 = v * r1 + 0.5 * a * r1 * r1
    return rm[i, RT0] + r1, rm[i, RT0] + r1 + v1 / b, s1, v1


@njit(cache=True, inline="always")
def arc_coeffs(
    rm: np.ndarray, i: int, tr: float, ts: float, s1: float, v1: float, ta: float, tm: float
) -> tuple[float, float, float]:
    """(c0, c1, c2): s_i(ta + x) = c0 + c1 x + c2 x^2 [m] on the motion phase holding the
    absolute time tm [s] (ta <= tm, both in one phase)."""
    if tm < tr:
        tau = ta - rm[i, RT0]
        v, a = rm[i, RV], rm[i, RA]
        return v * tau + 0.5 * a * tau * tau, v + a * tau, 0.5 * a
    b = rm[i, RBRAKE]
    u = ta - tr if tm < ts else ts - tr
    c0 = s1 + v1 * u - 0.5 * b * u * u
    if tm < ts:
        return c0, v1 - b * u, -0.5 * b
    return c0, 0.0, 0.0


@njit(cache=True, inline="always")
def push_roots(
    c0: float, c1: float, c2: float, lo: float, hi: float, out: np.ndarray, n: int
) -> int:
    """Append the real roots x in (lo, hi) of c2 x^2 + c1 x + c0 to out[n:]; return the new
    count (the cancellation-free form: q = -(c1 + sign(c1) sqrt(disc)) / 2, roots q / c2 and
    c0 / q)."""
    if c2 == 0.0:
        if c1 != 0.0:
            x = -c0 / c1
            if lo < x < hi:
                out[n] = x
                n += 1
        return n
    disc = c1 * c1 - 4.0 * c2 * c0
    if disc < 0.0:
        return n
    sq = math.sqrt(disc)
    qq = -0.5 * (c1 + (sq if c1 >= 0.0 else -sq))
    if qq == 0.0:
        if lo < 0.0 < hi:
            out[n] = 0.0
            n += 1
        return n
    x1 = qq / c2
    x2 = c0 / qq
    if lo < x1 < hi:
        out[n] = x1
        n += 1
    if lo < x2 < hi:
        out[n] = x2
        n += 1
    return n


@njit(cache=True, inline="always")
def sort_small(buf: np.ndarray, n: int) -> None:
    """Insertion sort of buf[:n] (n is small)."""
    for i in range(1, n):
        x = buf[i]
        j = i - 1
        while j >= 0 and buf[j] > x:
            buf[j + 1] = buf[j]
            j -= 1
        buf[j + 1] = x


@njit(cache=True)
def breakpoints(rm: np.ndarray, a: int, b: int, t0: float, t1: float, brk: np.ndarray) -> int:
    """Sorted phase breakpoints of rows a, b inside (t0, t1), framed by t0 and t1, into brk;
    returns their count (2 ... 6)."""
    tra, tsa, _, _ = phases(rm, a)
    trb, tsb, _, _ = phases(rm, b)
    brk[0] = t0
    n = 1
    for t in (tra, tsa, trb, tsb):
        if t0 + EPS_T < t < t1 - EPS_T:
            brk[n] = t
            n += 1
    brk[n] = t1
    n += 1
    sort_small(brk, n)
    return n


@njit(cache=True)
def straight_pair(
    rm: np.ndarray, a: int, b: int, t0: float, t1: float, brk: np.ndarray, ev: np.ndarray,
    inner: np.ndarray, geo: np.ndarray, buf: np.ndarray,
) -> tuple[float, float, float]:
    """(rho [m^2 s], largest overlap seen at a quadrature node [m^2], its time [s]) of two
    brake-straight rows over [t0, t1), exact (module docstring). geo: scratch (4, 26)."""
    ca, sa = math.cos(rm[a, RYAW]), math.sin(rm[a, RYAW])
    cb, sb = math.cos(rm[b, RYAW]), math.sin(rm[b, RYAW])
    hla, hwa, hlb, hwb = rm[a, RHL], rm[a, RHW], rm[b, RHL], rm[b, RHW]
    # geo[k]: 0-1 normal n, 2 extreme level E, 3-10 the 8 levels, 11-13 g_k's coefficients,
    # 14-15 the edge's tangent t, 16 its half extent, 17 the sign of d in the corner's
    # tangential coordinate, 18-25 the tangential offsets of the corners of the 8 levels
    for k in range(4):
        if k == 0:
            nx, ny, own, l1, w1, ux, uy, tx, ty, ext = cb, sb, hlb, hla, hwa, ca, sa, -sb, cb, hwb
        elif k == 1:
            nx, ny, own, l1, w1, ux, uy, tx, ty, ext = -sb, cb, hwb, hla, hwa, ca, sa, cb, sb, hlb
        elif k == 2:
            nx, ny, own, l1, w1, ux, uy, tx, ty, ext = ca, sa, hla, hlb, hwb, cb, sb, -sa, ca, hwa
        else:
            nx, ny, own, l1, w1, ux, uy, tx, ty, ext = -sa, ca, hwa, hlb, hwb, cb, sb, ca, sa, hla
        p1 = l1 * (nx * ux + ny * uy)
        p2 = w1 * (-nx * uy + ny * ux)
        sgn = 1.0 if k < 2 else -1.0  # a's corners on b's edges (k < 2), or b's on a's
        geo[k, 0], geo[k, 1], geo[k, 2] = nx, ny, own + abs(p1) + abs(p2)
        geo[k, 14], geo[k, 15], geo[k, 16], geo[k, 17] = tx, ty, ext, sgn
        m = 0
        for e0 in (-1.0, 1.0):
            for e1 in (-1.0, 1.0):
                for e2 in (-1.0, 1.0):
                    geo[k, 3 + m] = e0 * own + e1 * p1 + e2 * p2
                    # the corner of that level: offset o = s1 l1 u + s2 w1 u_perp
                    ox = -sgn * (e1 * l1 * ux - e2 * w1 * uy)
                    oy = -sgn * (e1 * l1 * uy + e2 * w1 * ux)
                    geo[k, 18 + m] = tx * ox + ty * oy
                    m += 1
    tra, tsa, s1a, v1a = phases(rm, a)
    trb, tsb, s1b, v1b = phases(rm, b)
    va, aa, ra_, ba = rm[a, RV], rm[a, RA], rm[a, RREACT], rm[a, RBRAKE]
    vb, ab, rb_, bb = rm[b, RV], rm[b, RA], rm[b, RREACT], rm[b, RBRAKE]
    dx0, dy0 = rm[a, RX] - rm[b, RX], rm[a, RY] - rm[b, RY]
    q = geo[:, 11:14]
    nb = breakpoints(rm, a, b, t0, t1, brk)
    acc = 0.0
    best = 0.0
    t_best = math.nan
    for ph in range(nb - 1):
        ta, tb = brk[ph], brk[ph + 1]
        span = tb - ta
        if span <= 0.0:
            continue
        tm = 0.5 * (ta + tb)
        a0, a1, a2 = arc_coeffs(rm, a, tra, tsa, s1a, v1a, ta, tm)
        b0, b1, b2 = arc_coeffs(rm, b, trb, tsb, s1b, v1b, ta, tm)
        cx = (dx0 + a0 * ca - b0 * cb, a1 * ca - b1 * cb, a2 * ca - b2 * cb)
        cy = (dy0 + a0 * sa - b0 * sb, a1 * sa - b1 * sb, a2 * sa - b2 * sb)
        apart = False
        for k in range(4):
            for j in range(3):
                q[k, j] = geo[k, 0] * cx[j] + geo[k, 1] * cy[j]
            g0 = q[k, 0]
            g1 = q[k, 0] + q[k, 1] * span + q[k, 2] * span * span
            lo, hi = min(g0, g1), max(g0, g1)
            if q[k, 2] != 0.0:
                xv = -q[k, 1] / (2.0 * q[k, 2])
                if 0.0 < xv < span:
                    gv = q[k, 0] + q[k, 1] * xv + q[k, 2] * xv * xv
                    lo, hi = min(lo, gv), max(hi, gv)
            if lo >= geo[k, 2] or hi <= -geo[k, 2]:
                apart = True  # one axis separates the boxes over the whole phase
                break
        if apart:
            continue
        if a1 == 0.0 and a2 == 0.0 and b1 == 0.0 and b2 == 0.0:  # both at rest: constant
            area = rect_area(rm[a, RX] + a0 * ca, rm[a, RY] + a0 * sa, rm[a, RYAW], hla, hwa,
                             rm[b, RX] + b0 * cb, rm[b, RY] + b0 * sb, rm[b, RYAW], hlb, hwb,
                             buf)
            acc += area * span
            if area > best:
                best, t_best = area, tm
            continue
        ev[0] = 0.0
        n = 1
        for k in range(4):
            for lev in (geo[k, 2], -geo[k, 2]):
                n = push_roots(q[k, 0] - lev, q[k, 1], q[k, 2], 0.0, span, ev, n)
        ev[n] = span
        n += 1
        sort_small(ev, n)
        for e in range(n - 1):
            u, w = ev[e], ev[e + 1]
            if w <= u:
                continue
            xm = 0.5 * (u + w)
            inside = True
            for k in range(4):
                if abs(q[k, 0] + q[k, 1] * xm + q[k, 2] * xm * xm) >= geo[k, 2]:
                    inside = False
                    break
            if not inside:
                continue
            inner[0] = u
            m = 1
            for k in range(4):
                for lv in range(8):
                    m0 = m
                    m = push_roots(q[k, 0] - geo[k, 3 + lv], q[k, 1], q[k, 2], u, w, inner, m)
                    j = m0
                    while j < m:  # keep crossings of the edge segment, not of its line
                        x = inner[j]
                        dxv = cx[0] + (cx[1] + cx[2] * x) * x
                        dyv = cy[0] + (cy[1] + cy[2] * x) * x
                        coord = geo[k, 17] * (geo[k, 14] * dxv + geo[k, 15] * dyv)
                        if abs(coord + geo[k, 18 + lv]) > geo[k, 16] + SEG_SLACK_M:
                            m -= 1
                            inner[j] = inner[m]
                        else:
                            j += 1
            inner[m] = w
            m += 1
            sort_small(inner, m)
            for j in range(m - 1):
                x1, x2 = inner[j], inner[j + 1]
                half = 0.5 * (x2 - x1)
                if half <= 0.0:
                    continue
                mid = 0.5 * (x1 + x2)
                for node in range(3):
                    x = mid + (node - 1) * _G3 * half
                    t = ta + x
                    sa_ = distance(va, aa, ra_, ba, t - rm[a, RT0])
                    sb_ = distance(vb, ab, rb_, bb, t - rm[b, RT0])
                    area = rect_area(
                        rm[a, RX] + sa_ * ca, rm[a, RY] + sa_ * sa, rm[a, RYAW], hla, hwa,
                        rm[b, RX] + sb_ * cb, rm[b, RY] + sb_ * sb, rm[b, RYAW], hlb, hwb, buf,
                    )
                    acc += (8.0 / 9.0 if node == 1 else 5.0 / 9.0) * half * area
                    if area > best:
                        best, t_best = area, t
    return acc, best, t_best
