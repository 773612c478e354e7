"""Scalar geometry kernels shared by the SFF audit and the SFF policy (numba).

The one implementation of the safety procedure's longitudinal braking profile (`distance`,
`stop_time`; `sffaudit.sff.profile` is its numpy/torch face with the same formulas), the lane
frame's forward map (`frame_pose`), angle wrapping, and the exact intersection area of two
oriented boxes (`rect_area`, Sutherland-Hodgman clipping). No fastmath: results must not
depend on reassociation.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_MAXV = 8  # most vertices a box clipped by a box can have


@njit(cache=True, inline="always")
def distance(v0: float, a0: float, r: float, b: float, tau: float) -> float:
    """Arc length [m] covered by the safety procedure after elapsed time tau [s].

    The procedure holds acceleration a0 [m/s^2] from speed v0 [m/s] for the reaction time
    r [s] (or until standstill when a0 < 0), then brakes at b > 0 [m/s^2] to a stop and stays.
    With a0 = 0 and tau past the stop: v0 * r + v0^2 / (2 b)."""
    r1 = min(r, v0 / -a0) if a0 < 0 else r
    v1 = v0 + a0 * r1
    tau1 = min(tau, r1)
    tau2 = max(tau - r1, 0.0)
    tau2 = min(tau2, v1 / b)
    return v0 * tau1 + 0.5 * a0 * tau1 * tau1 + v1 * tau2 - 0.5 * b * tau2 * tau2


@njit(cache=True, inline="always")
def stop_time(v0: float, a0: float, r: float, b: float) -> float:
    """Elapsed time [s] until the procedure of `distance` stands still: r1 + v1 / b with
    r1 = the reaction phase [s] and v1 [m/s] the speed at its end."""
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
    """Lane coordinates (lane, s [m], d [m]) -> world x, y [m] and heading H(s) [rad].

    Lane tables as `claims.lane_args`: vstart (L+1,) first vertex of each lane, step (L,)
    vertex spacing [m], nseg (L,) segment counts, C, N (V, 2) centreline points and unit
    normals, H (V,) headings. Beyond either end the last segment is extrapolated."""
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
def wrap_angle(a: float) -> float:
    """Wrap an angle [rad] to [-pi, pi) (Python's float modulo, like numpy's)."""
    return (a + np.pi) % (2 * np.pi) - np.pi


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
    """Exact intersection area [m^2] of two oriented boxes, each given by its centre x, y [m],
    heading yaw [rad] and half length / half width hl, hw [m]. buf: scratch (4, 8) float64.

    Box a is expressed in b's frame and clipped by b's four half-planes; the area is the
    shoelace sum of the clipped polygon."""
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
