"""Footprint overlap of two rows summed over their common slices (numba), the inner loop of
the exact potential: `potential.pair_rho` (row pairs of a log) and `ego_rho.ego_rho` (the ego
against its neighbours) both call it."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sffaudit.sff.kernels.geometry import rect_area


@njit(cache=True)
def sum_overlap(
    pa: np.ndarray, pb: np.ndarray, n: int, hla: float, hwa: float, hlb: float, hwb: float,
    buf: np.ndarray,
) -> tuple[float, int]:
    """(sum over slices k < n of the overlap [m^2] of boxes at poses pa[:, k], pb[:, k] (3, K)
    with half sizes (hla, hwa), (hlb, hwb) [m], the slice of the largest positive overlap or
    -1). Bounding-circle test first; buf: scratch (4, 8)."""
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
