"""numba helpers on the flat lane arrays of `LaneGeometry` (scalar, called inside kernels), and
`watch_sources` for the on-disk cache of kernels that call kernels of other modules."""

from __future__ import annotations

import math
import os
from types import ModuleType

import numpy as np
from numba import njit


@njit(cache=True)
def point_at(pts, vs, lane_start, length, lane, s):
    """Centre-line (x, y) at arc length s of lane (clipped to the lane), and the (dx, dy) of
    the segment it lies on (its heading is atan2(dy, dx))."""
    lo = lane_start[lane]
    hi = lane_start[lane + 1] - 2  # last segment start
    if s < 0.0:
        s = 0.0
    if s > length[lane]:
        s = length[lane]
    n_seg = hi - lo + 1
    i = lo + min(int(s / max(length[lane], 1e-9) * n_seg), n_seg - 1)
    while i > lo and vs[i] > s:
        i -= 1
    while i < hi and vs[i + 1] < s:
        i += 1
    seg = max(vs[i + 1] - vs[i], 1e-12)
    f = (s - vs[i]) / seg
    dx = pts[i + 1, 0] - pts[i, 0]
    dy = pts[i + 1, 1] - pts[i, 1]
    return pts[i, 0] + f * dx, pts[i, 1] + f * dy, dx, dy


@njit(cache=True)
def pose_at(pts, vs, lane_start, length, lane, s):
    """Centre-line (x, y, heading) at arc length s of lane (clipped to the lane)."""
    x, y, dx, dy = point_at(pts, vs, lane_start, length, lane, s)
    return x, y, math.atan2(dy, dx)


@njit(cache=True)
def project_local(pts, vs, lane_start, length, lane, s_guess, x, y):
    """Project (x, y) on `lane` near arc length s_guess. Returns (s, d, over) where d is the
    lateral offset (left positive) and over the distance past the lane end (0 if inside)."""
    lo = lane_start[lane]
    hi = lane_start[lane + 1] - 2
    n_seg = hi - lo + 1
    sg = min(max(s_guess, 0.0), length[lane])
    c = lo + min(int(sg / max(length[lane], 1e-9) * n_seg), n_seg - 1)
    best = 1e30
    bs = 0.0
    bd = 0.0
    over = 0.0
    for i in range(max(lo, c - 4), min(hi, c + 4) + 1):
        ax = pts[i, 0]
        ay = pts[i, 1]
        dx = pts[i + 1, 0] - ax
        dy = pts[i + 1, 1] - ay
        l2 = max(dx * dx + dy * dy, 1e-12)
        t = ((x - ax) * dx + (y - ay) * dy) / l2
        o = 0.0
        if i == hi and t > 1.0:
            o = (t - 1.0) * math.sqrt(l2)
        tc = min(max(t, 0.0), 1.0)
        fx = ax + tc * dx
        fy = ay + tc * dy
        dist2 = (x - fx) ** 2 + (y - fy) ** 2
        if dist2 < best:
            best = dist2
            bs = vs[i] + tc * (vs[i + 1] - vs[i])
            bd = (dx * (y - ay) - dy * (x - ax)) / math.sqrt(l2)
            over = o
    return bs, bd, over


@njit(cache=True)
def next_physical(succ_start, succ, cost, lane, dest):
    """The successor of `lane` on the cheapest way to `dest` (first successor if none)."""
    best = -1
    bc = 1e300
    for e in range(succ_start[lane], succ_start[lane + 1]):
        t = succ[e]
        c = 0.0 if t == dest else cost[t, dest]
        if c < bc:
            bc = c
            best = t
    return best


def as_f64(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def watch_sources(dispatcher, *modules: ModuleType) -> None:
    """Let numba's on-disk cache of `dispatcher` go stale when any of `modules` changes.

    numba checks only the file that defines a cached function, so a kernel that calls kernels
    of other modules would otherwise keep running its compiled copy of their old code after
    they are edited. Call right after the definition, before the first call. Relies on numba
    internals (checked with numba 0.6x); where they differ it does nothing."""
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    if cache_file is None or not hasattr(cache_file, "_source_stamp"):
        return
    stamps = []
    for m in modules:
        st = os.stat(m.__file__)
        stamps.append((m.__name__, st.st_mtime, st.st_size))
    cache_file._source_stamp = (cache_file._source_stamp, tuple(stamps))
