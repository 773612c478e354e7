"""Which row pairs need the exact potential, and from which slice on (numba).

`broad_phase`: per step, the row pairs whose reach discs overlap within the prune radius.
The reach bound
(`first_reachable_slice`): before the first slice at which two footprints could touch, every
slice adds exactly 0 to the potential, so it is skipped without changing a bit.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sffaudit.sff.kernels.claims import (
    RA,
    RALONG,
    RBRAKE,
    RD0,
    RHL,
    RHW,
    RREACT,
    RV,
    RX,
    RY,
    LaneArrays,
)
from sffaudit.sff.kernels.geometry import distance

EPS_T = 1e-9  # slack [s] when comparing slice times with stop times (as claims._EPS_T)
# Slack [m] of the displacement bound below: lane joints and the frame's piecewise-linear
# interpolation move a pose by millimetres more than the smooth bound says; 0.5 m is ample.
REACH_SLACK_M = 0.5


@njit(cache=True)
def _bp_step(
    grid: np.ndarray, t: int, x: np.ndarray, y: np.ndarray, reach: np.ndarray, prune_r2: float,
    out_a: np.ndarray, out_b: np.ndarray, n: int,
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
    """Row pairs (grid[t, i], grid[t, j]), i < j, both >= 0, whose centre distance^2 [m^2] is
    below (reach_i + reach_j)^2 and at most prune_r2. grid (T, N) int64 row index or -1; x, y,
    reach (M,) [m]. Returns (a, b) int64 arrays ordered by (t, i, j). Two passes (count, then
    fill) so the outputs are allocated once."""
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
def max_normal_rate(lt: LaneArrays) -> float:
    """max over lane segments of |N_{i+1} - N_i| / step [1/m]: how fast the interpolated lane
    normal turns (the curvature bound of `displacement_rate`)."""
    kappa = 0.0
    for ln in range(lt.nseg.shape[0]):
        for k in range(lt.nseg[ln]):
            i = lt.vstart[ln] + k
            dn = math.hypot(lt.N[i + 1, 0] - lt.N[i, 0], lt.N[i + 1, 1] - lt.N[i, 1])
            kappa = max(kappa, dn / lt.step[ln])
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
def first_reachable_slice(
    rm: np.ndarray, a: int, b: int, ta: np.ndarray, tb: np.ndarray, n: int, kappa: float,
    blend_m: float,
) -> int:
    """The first slice k < n at which the footprints of rows a and b could overlap (n if none):
    before it, their centres are farther apart than the sum of their circumradii even if both
    moved straight at each other (start distance - g_a sigma_a(k) - g_b sigma_b(k) - slack).
    ta, tb (n,) elapsed times [s] of the two rows. Skipping those slices leaves rho and the
    worst slice exactly as they are: every skipped slice fails the circle test of
    `potential.sum_overlap`, so it adds exactly 0."""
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
