"""The exact spacetime potential of row pairs and the smooth pass's slice selection (numba).

rho_AB = sum over the pair's common slices k of area(A_k cap B_k) * dt [m^2 s]. Poses come from
`claims.fill_poses` (each row at its own elapsed time), overlaps from `geometry.rect_area`
after a bounding-circle test (`overlap.sum_overlap`); the lower row of a pair is clipped by the
higher one, so rho is exactly symmetric. Inputs travel as named structures: `RowArrays` and
`LaneArrays` (`kernels.claims`), `PoseGrid` (here). The policy's ego-versus-neighbours kernels
are in `kernels.ego_rho`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from sffaudit.sff.kernels.claims import RHL, RHW, RT0, LaneArrays, RowArrays, fill_poses
from sffaudit.sff.kernels.geometry import rect_area
from sffaudit.sff.kernels.overlap import sum_overlap
from sffaudit.sff.kernels.pairs import first_reachable_slice, max_normal_rate


class PoseGrid(NamedTuple):
    """Footprints of R rows on a shared slice grid: cx, cy (R, K) centres [m], cyaw (R, K)
    [rad], hl, hw (R,) half length / half width [m]."""

    cx: np.ndarray
    cy: np.ndarray
    cyaw: np.ndarray
    hl: np.ndarray
    hw: np.ndarray


@njit(cache=True)
def pair_rho(
    ra: RowArrays, lt: LaneArrays, ia: np.ndarray, ib: np.ndarray, k0: np.ndarray,
    count: np.ndarray, blend_m: float, dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact spacetime rho (P,) [m^2 s] of row pairs (ia, ib) (P,) with `count` (P,) common
    slices from grid index k0 (P,), and the slice of the largest overlap (-1 if none). Poses
    are evaluated only for each pair's own slices, each row at its own elapsed time, from the
    first slice at which the two could overlap (`pairs.first_reachable_slice`)."""
    rm = ra.rm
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
    kappa = max_normal_rate(lt)
    for q in range(p):
        a = min(ia[q], ib[q])
        b = max(ia[q], ib[q])
        n = count[q]
        for k in range(n):
            t_k = (k0[q] + k) * dt
            ta[k] = t_k - rm[a, RT0]
            tb[k] = t_k - rm[b, RT0]
        k_s = first_reachable_slice(rm, a, b, ta, tb, n, kappa, blend_m)
        if k_s >= n:
            continue  # no slice can overlap: rho 0, no worst slice
        fill_poses(ra, a, blend_m, ta[k_s:], n - k_s, lt, pa)
        fill_poses(ra, b, blend_m, tb[k_s:], n - k_s, lt, pb)
        acc, w = sum_overlap(pa, pb, n - k_s, rm[a, RHL], rm[a, RHW], rm[b, RHL], rm[b, RHW], buf)
        worst[q] = w + k_s if w >= 0 else -1
        rho[q] = acc * dt
    return rho, worst


@njit(cache=True)
def grid_rho(
    g: PoseGrid, ia: np.ndarray, ib: np.ndarray, count: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """`pair_rho` on precomputed poses `g` (`potential.spacetime_kernel`): rho (P,) [m^2 s]
    over the first count[q] slices of the grid, and the slice of the largest overlap."""
    cx, cy, cyaw, hl, hw = g.cx, g.cy, g.cyaw, g.hl, g.hw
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
                    cx[a, k], cy[a, k], cyaw[a, k], hl[a], hw[a],
                    cx[b, k], cy[b, k], cyaw[b, k], hl[b], hw[b], buf,
                )
                acc += area
                if area > 0 and area >= best:
                    best = area
                    worst[q] = k
        rho[q] = acc * dt
    return rho, worst


@njit(cache=True)
def smooth_hits(
    ra: RowArrays, lt: LaneArrays, ia: np.ndarray, ib: np.ndarray, tau: np.ndarray,
    live: np.ndarray, grow: float, blend_m: float,
) -> np.ndarray:
    """(P, K) bool: the live slices (a prefix of each row of `live` (P, K)) where the
    footprints of pair (ia, ib), grown by `grow` [m] per side, overlap with positive area (the
    smooth potential's no-grad selection). tau (P, K) elapsed times [s]."""
    rm = ra.rm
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
        fill_poses(ra, a, blend_m, tq, n, lt, pa)
        fill_poses(ra, b, blend_m, tq, n, lt, pb)
        m = 0
        prev = False
        for k in range(kc):
            if not live[q, k]:
                continue
            if m > 0 and (
                pa[0, m] == pa[0, m - 1] and pa[1, m] == pa[1, m - 1]
                and pa[2, m] == pa[2, m - 1] and pb[0, m] == pb[0, m - 1]
                and pb[1, m] == pb[1, m - 1] and pb[2, m] == pb[2, m - 1]
            ):
                hit[q, k] = prev  # both standing still: the previous live slice's answer
                m += 1
                continue
            prev = False
            if (pa[0, m] - pb[0, m]) ** 2 + (pa[1, m] - pb[1, m]) ** 2 < rad * rad:
                area = rect_area(
                    pa[0, m], pa[1, m], pa[2, m], hla, hwa, pb[0, m], pb[1, m], pb[2, m], hlb,
                    hwb, buf,
                )
                prev = area > 0
            hit[q, k] = prev
            m += 1
    return hit
