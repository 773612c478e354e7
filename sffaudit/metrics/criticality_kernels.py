"""First contact of two oriented boxes moving on straight lines (numba): the one kernel behind
every box-based criticality measure of `sffaudit.metrics.criticality`.

Motion model of each box: its heading is frozen, its centre moves along the heading u = (cos
yaw, sin yaw) by the arc length

    s(t) = v t + a t^2 / 2           for t < t_stop,
    s(t) = s(t_stop)                 afterwards,

with t_stop = -v / a when a < 0 < v (braking ends at standstill, it never reverses), t_stop = 0
when v <= 0 and a <= 0 (a standing box stays), and no stop otherwise (v [m/s], a [m/s^2]).

Contact: two rectangles (length l, width w [m]) with frozen headings overlap exactly when their
projections overlap on all four separating axes (the two boxes' long and cross axes). On axis n
the projected centre gap g_n(t) = (p_B(t) - p_A(t)) . n is piecewise quadratic in t (pieces
split at the stop times) and the boxes overlap on it iff |g_n(t)| < R_n, R_n the sum of the two
projected half-extents. The first contact time is the infimum of the times at which all four
hold; it is 0 for boxes that overlap now, else a root of some g_n(t) = +-R_n at which the other
three axes already overlap. The kernel enumerates those roots per piece, so the time is exact
(to floating point), for any relative heading: following, head-on, crossing, oblique.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_EPS_G = 1e-9  # slack [m] when testing the other axes at a candidate root


@njit(cache=True, inline="always")
def _stop_time(v: float, a: float) -> float:
    """Time [s] at which s(t) freezes (inf if never), as in the module docstring."""
    if v <= 0.0 and a <= 0.0:
        return 0.0
    if a < 0.0:
        return -v / a
    return math.inf


@njit(cache=True, inline="always")
def _coeffs(v: float, a: float, t_stop: float, t: float) -> tuple[float, float, float]:
    """(c0, c1, c2) with s(tau) = c0 + c1 tau + c2 tau^2 on the piece that contains t."""
    if t >= t_stop:
        s_stop = v * t_stop + 0.5 * a * t_stop * t_stop if t_stop > 0.0 else 0.0
        return s_stop, 0.0, 0.0
    return 0.0, v, 0.5 * a


@njit(cache=True)
def first_contact(
    xa: float, ya: float, yaw_a: float, va: float, aa: float, la: float, wa: float,
    xb: float, yb: float, yaw_b: float, vb: float, ab: float, lb: float, wb: float,
    horizon_s: float,
) -> float:  # fmt: skip
    """Earliest t in [0, horizon_s] [s] at which box A and box B overlap, inf if none.

    Each box: centre (x, y) [m], heading yaw [rad], speed v [m/s] and acceleration a [m/s^2]
    along the heading (the module's motion model), length l and width w [m]. horizon_s may be
    inf. Touching (a contact of measure zero, e.g. a graze) counts as contact."""
    return _first_contact(
        xa, ya, yaw_a, va, aa, la, wa, xb, yb, yaw_b, vb, ab, lb, wb, horizon_s, np.empty((7, 4))
    )


@njit(cache=True)
def _first_contact(
    xa, ya, yaw_a, va, aa, la, wa, xb, yb, yaw_b, vb, ab, lb, wb, horizon_s, buf
):  # fmt: skip
    """`first_contact` with a (7, 4) scratch buffer (no allocation per call)."""
    ts_a, ts_b = _stop_time(va, aa), _stop_time(vb, ab)
    # Quick reject: neither box can cover the centre gap within the horizon.
    if math.isfinite(horizon_s):
        t_a, t_b = min(horizon_s, ts_a), min(horizon_s, ts_b)
        reach = abs(va * t_a + 0.5 * aa * t_a * t_a) + abs(vb * t_b + 0.5 * ab * t_b * t_b)
        gap = math.hypot(xb - xa, yb - ya) - 0.5 * (math.hypot(la, wa) + math.hypot(lb, wb))
        if gap > reach:
            return math.inf
    ca, sa, cb, sb = math.cos(yaw_a), math.sin(yaw_a), math.cos(yaw_b), math.sin(yaw_b)
    if (aa == 0.0 or ts_a == 0.0) and (ab == 0.0 or ts_b == 0.0):
        return _linear_contact(xa, ya, ca, sa, va if ts_a > 0.0 else 0.0, la, wa,
                               xb, yb, cb, sb, vb if ts_b > 0.0 else 0.0, lb, wb,
                               horizon_s)  # fmt: skip
    g0, pa, pb, rad, q0, q1, q2 = buf[0], buf[1], buf[2], buf[3], buf[4], buf[5], buf[6]
    for k in range(4):  # the four separating axes
        nx, ny = _axis(k, ca, sa, cb, sb)
        g0[k] = (xb - xa) * nx + (yb - ya) * ny
        pa[k] = ca * nx + sa * ny  # u_A . n
        pb[k] = cb * nx + sb * ny  # u_B . n
        rad[k] = _radius(nx, ny, ca, sa, la, wa) + _radius(nx, ny, cb, sb, lb, wb)
    # Pieces [t0, t1]: split at the stop times inside (0, horizon).
    c1 = ts_a if 0.0 < ts_a < horizon_s else horizon_s
    c2 = ts_b if 0.0 < ts_b < horizon_s else horizon_s
    if c2 < c1:
        c1, c2 = c2, c1
    t0 = 0.0
    for piece in range(3):
        t1 = c1 if piece == 0 else (c2 if piece == 1 else horizon_s)
        if piece > 0 and t0 >= horizon_s:
            break
        if t1 < t0:
            continue
        a0, a1, a2 = _coeffs(va, aa, ts_a, t0)
        b0, b1, b2 = _coeffs(vb, ab, ts_b, t0)
        for k in range(4):
            q0[k] = g0[k] + pb[k] * b0 - pa[k] * a0
            q1[k] = pb[k] * b1 - pa[k] * a1
            q2[k] = pb[k] * b2 - pa[k] * a2
        if _all_overlap(q0, q1, q2, rad, t0):  # overlapping at the piece start
            return t0
        best = math.inf
        for k in range(4):
            for side in range(2):
                c = q0[k] - rad[k] if side == 0 else q0[k] + rad[k]
                r1, r2 = _roots(q2[k], q1[k], c)
                if t0 <= r1 <= t1 and r1 < best and _all_overlap(q0, q1, q2, rad, r1):
                    best = r1
                if t0 <= r2 <= t1 and r2 < best and _all_overlap(q0, q1, q2, rad, r2):
                    best = r2
        if best < math.inf:
            return best
        t0 = t1
    return math.inf


@njit(cache=True, inline="always")
def _axis(k, ca, sa, cb, sb):
    """Separating axis k of two boxes with headings (ca, sa) and (cb, sb): 0 A's long axis,
    1 A's cross axis, 2 B's long axis, 3 B's cross axis (unit vectors)."""
    if k == 0:
        return ca, sa
    if k == 1:
        return -sa, ca
    if k == 2:
        return cb, sb
    return -sb, cb


@njit(cache=True, inline="always")
def _radius(nx, ny, c, s, length, width):
    """Half extent [m] along the unit axis (nx, ny) of a box with heading (c, s)."""
    return 0.5 * length * abs(c * nx + s * ny) + 0.5 * width * abs(-s * nx + c * ny)


@njit(cache=True, inline="always")
def _linear_contact(xa, ya, ca, sa, va, la, wa, xb, yb, cb, sb, vb, lb, wb, horizon_s):
    """First contact when both boxes move at constant velocity (the gap on each axis is
    linear in t): the latest entry into the axes' overlap intervals, if before every exit."""
    enter, leave = 0.0, horizon_s
    for k in range(4):
        nx, ny = _axis(k, ca, sa, cb, sb)
        g0 = (xb - xa) * nx + (yb - ya) * ny
        g1 = vb * (cb * nx + sb * ny) - va * (ca * nx + sa * ny)
        r = _radius(nx, ny, ca, sa, la, wa) + _radius(nx, ny, cb, sb, lb, wb)
        if abs(g1) < 1e-12:
            if abs(g0) > r:
                return math.inf
            continue
        t1, t2 = (-r - g0) / g1, (r - g0) / g1
        if t1 > t2:
            t1, t2 = t2, t1
        enter = max(enter, t1)
        leave = min(leave, t2)
        if enter > leave:
            return math.inf
    return enter


@njit(cache=True, inline="always")
def _all_overlap(q0, q1, q2, rad, t: float) -> bool:
    for k in range(4):
        g = q0[k] + (q1[k] + q2[k] * t) * t
        if abs(g) > rad[k] + _EPS_G * (1.0 + rad[k]):
            return False
    return True


@njit(cache=True, inline="always")
def _roots(a: float, b: float, c: float) -> tuple[float, float]:
    """Real roots of a t^2 + b t + c = 0 (nan where absent), numerically stable."""
    if abs(a) < 1e-12:
        if abs(b) < 1e-12:
            return math.nan, math.nan
        return -c / b, math.nan
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return math.nan, math.nan
    sq = math.sqrt(disc)
    q = -0.5 * (b + math.copysign(sq, b))
    r1 = q / a
    r2 = c / q if q != 0.0 else math.nan
    return r1, r2


@njit(cache=True, inline="always")
def _has_nan(a: np.ndarray, b: np.ndarray, i: int) -> bool:
    for j in range(7):  # noqa: SIM110 (numba compiles no any() over a generator)
        if math.isnan(a[i, j]) or math.isnan(b[i, j]):
            return True
    return False


@njit(cache=True)
def first_contact_many(a: np.ndarray, b: np.ndarray, horizon_s: float) -> np.ndarray:
    """`first_contact` over K pair-steps: a, b (K, 7) float64 columns x, y, yaw, v, accel,
    length, width [m, rad, m/s, m/s^2]; rows with a NaN give inf. Returns (K,) [s]."""
    K = a.shape[0]
    out = np.full(K, np.inf)
    buf = np.empty((7, 4))
    for i in range(K):
        if _has_nan(a, b, i):
            continue
        out[i] = _first_contact(
            a[i, 0], a[i, 1], a[i, 2], a[i, 3], a[i, 4], a[i, 5], a[i, 6],
            b[i, 0], b[i, 1], b[i, 2], b[i, 3], b[i, 4], b[i, 5], b[i, 6],
            horizon_s, buf,
        )  # fmt: skip
    return out


@njit(cache=True)
def required_decel_many(
    a: np.ndarray, b: np.ndarray, max_decel_mps2: float, tol_mps2: float
) -> np.ndarray:
    """Smallest constant deceleration d [m/s^2] with which A (columns of `first_contact_many`,
    its own accel replaced by -d, held to standstill) never touches B moving at constant
    velocity (B's accel replaced by 0), for each of K pair-steps; unbounded time horizon.

    0 where A and B do not meet at d = 0; inf where they still meet at max_decel_mps2
    (braking cannot avoid it: B runs into A's stopped box, or they overlap now). Otherwise
    bisection to tol_mps2 on the contact test, which assumes what holds for straight-line
    paths: the decelerations that still meet form an interval [0, d*) (braking harder only
    delays A along its path, so once A no longer meets B it never does again)."""
    K = a.shape[0]
    out = np.full(K, np.nan)
    buf = np.empty((7, 4))
    for i in range(K):
        if _has_nan(a, b, i):
            continue
        ax, ay, ayaw, av, al, aw = a[i, 0], a[i, 1], a[i, 2], a[i, 3], a[i, 5], a[i, 6]
        bx, by, byaw, bv, bl, bw = b[i, 0], b[i, 1], b[i, 2], b[i, 3], b[i, 5], b[i, 6]
        if not math.isfinite(
            _first_contact(
                ax, ay, ayaw, av, 0.0, al, aw, bx, by, byaw, bv, 0.0, bl, bw, math.inf, buf
            )
        ):
            out[i] = 0.0
            continue
        hi = max_decel_mps2
        if math.isfinite(
            _first_contact(
                ax, ay, ayaw, av, -hi, al, aw, bx, by, byaw, bv, 0.0, bl, bw, math.inf, buf
            )
        ):
            out[i] = math.inf
            continue
        lo = 0.0
        while hi - lo > tol_mps2:
            mid = 0.5 * (lo + hi)
            t = _first_contact(ax, ay, ayaw, av, -mid, al, aw, bx, by, byaw, bv, 0.0, bl, bw,
                               math.inf, buf)  # fmt: skip
            if math.isfinite(t):
                lo = mid
            else:
                hi = mid
        out[i] = hi
    return out


MODE_CV, MODE_CA, MODE_THW = 0, 1, 2  # first_contact_vs_all: which measure


@njit(cache=True)
def first_contact_vs_all(
    x, y, yaw, speed, accel, length, width, valid, ego_col: int, mode: int, horizon_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Per step, the smallest first-contact time of column ego_col against every other valid
    column of (T, N) state arrays, and that column (-1 where none is finite). mode MODE_CV:
    both at constant velocity (ttc_cv); MODE_CA: both hold their acceleration (ttc_ca, a NaN
    acceleration counts as 0); MODE_THW: the ego at constant velocity, the other frozen where
    it is (time_headway). Returns ((T,) [s], (T,) int64)."""
    T, N = x.shape
    best = np.full(T, np.inf)
    who = np.full(T, -1, dtype=np.int64)
    buf = np.empty((7, 4))
    e = ego_col
    for t in range(T):
        if not valid[t, e]:
            continue
        ae = 0.0
        if mode == MODE_CA and not math.isnan(accel[t, e]):
            ae = accel[t, e]
        for j in range(N):
            if j == e or not valid[t, j]:
                continue
            vj, aj = speed[t, j], 0.0
            if mode == MODE_CA and not math.isnan(accel[t, j]):
                aj = accel[t, j]
            elif mode == MODE_THW:
                vj = 0.0
            r = _first_contact(
                x[t, e], y[t, e], yaw[t, e], speed[t, e], ae, length[t, e], width[t, e],
                x[t, j], y[t, j], yaw[t, j], vj, aj, length[t, j], width[t, j],
                horizon_s, buf,
            )  # fmt: skip
            if r < best[t]:
                best[t] = r
                who[t] = j
    return best, who
