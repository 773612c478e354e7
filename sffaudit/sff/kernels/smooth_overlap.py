"""The smooth overlap integral of two boxes and its gradient in one pass (numba).

For Q box pairs (A, B) with poses (x, y, yaw) [m, rad] and half sizes (hl, hw) [m]:

    area = integral phi_A phi_B dx dy,   phi(x, y) = S((hl - |x|) / eps) * S((hw - |y|) / eps)

in A's frame, S(z) = smootherstep(z + 1/2) (clamped), by tensor Gauss-Legendre quadrature
(nodes g, weights w, n each) over A's support (grown by eps/2) clipped to the bounding box of
B's grown support: the definition of `sffaudit.sff.smooth` (see there). `overlap_grad` returns
the area and its derivative with respect to the six pose inputs, written out by reverse
accumulation through the same operations (torch's conventions at the kinks: |x|' = sign(x),
0 at 0; a max/min tie splits the derivative evenly; the clamp of the half extent passes it at
0). One loop over pairs and nodes replaces about forty elementwise torch operations on
(Q, n, n) tensors and their backward pass, which dominated the audit's force cost (on the
5000-step town log: 4x less for the whole force). Compiled with the fast-math flags that
allow reassociation and contraction (not nnan / ninf): the node sums vectorise, and results
differ from the plain order by rounding only (1e-14 relative on the town log's forces).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always", error_model="numpy")
def _soft(z: float, eps: float) -> tuple[float, float]:
    """(S(z / eps + 1/2), dS/dz) of the clamped smootherstep."""
    t = min(max(z / eps + 0.5, 0.0), 1.0)
    u = t * (1.0 - t)
    return t * t * t * (10.0 + t * (-15.0 + 6.0 * t)), (30.0 / eps) * u * u


@njit(cache=True, inline="always")
def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@njit(cache=True, inline="always")
def _max_grad(a: float, b: float) -> float:
    """d max(a, b) / d b (torch: 1/2 at a tie)."""
    return 1.0 if b > a else (0.5 if b == a else 0.0)


@njit(cache=True, error_model="numpy", fastmath={"reassoc", "contract", "nsz", "arcp"})
def overlap_grad(
    pose_a: np.ndarray,
    pose_b: np.ndarray,
    half_a: np.ndarray,
    half_b: np.ndarray,
    eps: float,
    g: np.ndarray,
    w: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(area (Q,) [m^2], d area / d (ax, ay, ayaw, bx, by, byaw) (Q, 6)) of Q box pairs:
    pose_a, pose_b (Q, 3) (x [m], y [m], yaw [rad]); half_a, half_b (Q, 2) half length and
    half width [m]; eps [m] the mollifier width; g, w (n,) Gauss-Legendre nodes and weights."""
    q_n = pose_a.shape[0]
    n = g.shape[0]
    area = np.zeros(q_n)
    grad = np.zeros((q_n, 6))
    sax, dsax, px = np.empty(n), np.empty(n), np.empty(n)
    say, dsay, py = np.empty(n), np.empty(n), np.empty(n)
    bar_px, bar_py = np.empty(n), np.empty(n)
    for q in range(q_n):
        ax, ay, ayaw = pose_a[q, 0], pose_a[q, 1], pose_a[q, 2]
        bx, by, byaw = pose_b[q, 0], pose_b[q, 1], pose_b[q, 2]
        ahl, ahw, bhl, bhw = half_a[q, 0], half_a[q, 1], half_b[q, 0], half_b[q, 1]
        ca, sa = math.cos(ayaw), math.sin(ayaw)
        rx, ry = bx - ax, by - ay
        dx = ca * rx + sa * ry  # B's centre in A's frame
        dy = -sa * rx + ca * ry
        dth = byaw - ayaw
        cb, sb = math.cos(dth), math.sin(dth)
        big_l, big_w = bhl + 0.5 * eps, bhw + 0.5 * eps
        gx = abs(cb) * big_l + abs(sb) * big_w
        gy = abs(sb) * big_l + abs(cb) * big_w
        xa_max, ya_max = ahl + 0.5 * eps, ahw + 0.5 * eps
        x0 = max(-xa_max, dx - gx)
        x1 = min(xa_max, dx + gx)
        y0 = max(-ya_max, dy - gy)
        y1 = min(ya_max, dy + gy)
        hx_raw, hy_raw = 0.5 * (x1 - x0), 0.5 * (y1 - y0)
        hx, hy = max(hx_raw, 0.0), max(hy_raw, 0.0)
        cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        for i in range(n):
            px[i] = cx + hx * g[i]
            sax[i], dsax[i] = _soft(ahl - abs(px[i]), eps)
            py[i] = cy + hy * g[i]
            say[i], dsay[i] = _soft(ahw - abs(py[i]), eps)
        total = 0.0
        bar_cb = bar_sb = bar_dx = bar_dy = 0.0
        bar_px[:] = 0.0
        bar_py[:] = 0.0
        for i in range(n):
            if sax[i] == 0.0 and dsax[i] == 0.0:  # every term of this row is 0
                continue
            for j in range(n):
                qx, qy = px[i] - dx, py[j] - dy
                ux = cb * qx + sb * qy
                uy = -sb * qx + cb * qy
                sbx, dsbx = _soft(bhl - abs(ux), eps)
                sby, dsby = _soft(bhw - abs(uy), eps)
                ww = w[i] * w[j]
                phi_a = sax[i] * say[j]
                phi_b = sbx * sby
                total += ww * phi_a * phi_b
                c = hx * hy * ww
                bar_ux = c * phi_a * sby * dsbx * (-_sign(ux))
                bar_uy = c * phi_a * sbx * dsby * (-_sign(uy))
                bar_qx = bar_ux * cb - bar_uy * sb
                bar_qy = bar_ux * sb + bar_uy * cb
                bar_cb += bar_ux * qx + bar_uy * qy
                bar_sb += bar_ux * qy - bar_uy * qx
                bar_px[i] += c * phi_b * say[j] * dsax[i] * (-_sign(px[i])) + bar_qx
                bar_py[j] += c * phi_b * sax[i] * dsay[j] * (-_sign(py[j])) + bar_qy
                bar_dx -= bar_qx
                bar_dy -= bar_qy
        area[q] = hx * hy * total
        bar_hx, bar_hy = hy * total, hx * total
        bar_cx = bar_cy = 0.0
        for i in range(n):
            bar_cx += bar_px[i]
            bar_hx += bar_px[i] * g[i]
            bar_cy += bar_py[i]
            bar_hy += bar_py[i] * g[i]
        if hx_raw < 0.0:
            bar_hx = 0.0
        if hy_raw < 0.0:
            bar_hy = 0.0
        bar_x0 = 0.5 * bar_cx - 0.5 * bar_hx
        bar_x1 = 0.5 * bar_cx + 0.5 * bar_hx
        bar_y0 = 0.5 * bar_cy - 0.5 * bar_hy
        bar_y1 = 0.5 * bar_cy + 0.5 * bar_hy
        # x0 = max(-XA, dx - gx), x1 = min(XA, dx + gx) = -max(-XA, -(dx + gx)); same in y
        k0 = bar_x0 * _max_grad(-xa_max, dx - gx)
        k1 = bar_x1 * _max_grad(-xa_max, -(dx + gx))
        m0 = bar_y0 * _max_grad(-ya_max, dy - gy)
        m1 = bar_y1 * _max_grad(-ya_max, -(dy + gy))
        bar_dx += k0 + k1
        bar_gx = k1 - k0
        bar_dy += m0 + m1
        bar_gy = m1 - m0
        bar_cb += _sign(cb) * (big_l * bar_gx + big_w * bar_gy)
        bar_sb += _sign(sb) * (big_w * bar_gx + big_l * bar_gy)
        bar_dth = -sb * bar_cb + cb * bar_sb
        bar_rx = ca * bar_dx - sa * bar_dy
        bar_ry = sa * bar_dx + ca * bar_dy
        bar_ca = rx * bar_dx + ry * bar_dy
        bar_sa = ry * bar_dx - rx * bar_dy
        grad[q, 0] = -bar_rx
        grad[q, 1] = -bar_ry
        grad[q, 2] = -sa * bar_ca + ca * bar_sa - bar_dth
        grad[q, 3] = bar_rx
        grad[q, 4] = bar_ry
        grad[q, 5] = bar_dth
    return area, grad
