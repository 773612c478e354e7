"""The simulator's shared compiled helpers: scalar queries on the lane centre lines.

Every kernel that needs a point on a lane or a projection onto one calls these (the drivers,
the localisation). `geo` is a `lanes.KernelGeometry`; lanes are int indices, arc lengths s and
offsets d in metres (d left positive). Sharing across files is safe: `sffaudit.jit` keys numba's
cache folder by a hash of all sources.

`helper` is the decorator of every simulator kernel that only reads and writes the arrays it is
given and allocates none (these queries, the driver layers, the localisation, the contacts, the
bicycle, the lights): it compiles them without numba's reference counting, as numba compiles its
own non-allocating string helpers (`_nrt=False`). A call of a reference-counted function costs an
atomic increment and decrement for every array in its arguments, and the driver's layers take
named tuples of some fifty arrays once per row and per neighbour; without reference counting a
call costs what a call of the same code with bare arrays does. The caller keeps the arrays alive.
"""

from __future__ import annotations

import math

from numba import njit

helper = njit(cache=True, _nrt=False)


@helper
def point_at(geo, lane, s):
    """Centre-line (x, y) [m] at arc length s [m] of lane (clipped to the lane), and the
    (dx, dy) [m] of the segment it lies on (its heading is atan2(dy, dx))."""
    pts, vs, lane_start, length = geo.pts, geo.vertex_s, geo.lane_start, geo.length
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


@helper
def pose_at(geo, lane, s):
    """Centre-line (x [m], y [m], heading [rad]) at arc length s [m] of lane (clipped)."""
    x, y, dx, dy = point_at(geo, lane, s)
    return x, y, math.atan2(dy, dx)


@helper
def project_local(geo, lane, s_guess, x, y):
    """Project (x, y) [m] on `lane` near arc length s_guess [m] (the 9 segments around it).

    Returns (s [m], d [m] lateral offset, left positive, over [m] distance past the lane end,
    0 if inside)."""
    pts, vs, lane_start, length = geo.pts, geo.vertex_s, geo.lane_start, geo.length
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
