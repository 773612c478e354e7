"""Hazard: the vehicle ahead, on the route's lanes or in a short corridor ahead of the body.

A vehicle counts when it is on a lane of the row's path (or changing into one for more than
LC_VISIBLE_S), with the bumper gap measured along the path; otherwise when it is within
CORRIDOR_M ahead in the body frame, overlapping the row's width plus CORRIDOR_MARGIN_M
sideways and heading roughly the same way (cos of the relative heading > CORRIDOR_MIN_COS).
"""

from __future__ import annotations

import math

from simulator.driver.longitudinal import idm_term
from simulator.driver.params import tighter
from simulator.kernels import helper
from simulator.state import REASON_FOLLOW

REACH_MARGIN_M = 10.0  # actors beyond lookahead + this are out of reach
LC_VISIBLE_S = 0.3  # a vehicle changing into a path lane counts there after this time
CORRIDOR_M = 25.0
CORRIDOR_MARGIN_M = 0.3
CORRIDOR_MIN_COS = 0.3
PREFILTER_EPS = 1e-6  # margins of the cheap prefilters, far above rounding error
NO_GAP_M = 1e9


@helper
def vehicle_ahead(r, i, prm, geo, actors, memory, nb, n_path, b):
    """`b` tightened by every vehicle ahead of row i (the r-th row of this call) closer than
    the lookahead, as REASON_FOLLOW (binding row j, bumper gap [m])."""
    # fields are read into locals once: a named-tuple field read inside a loop costs a
    # reference count increment and decrement per iteration
    x, y, yaw, v, L, W = actors.x, actors.y, actors.yaw, actors.speed, actors.length, actors.width
    lane, s, length = actors.lane, actors.s, geo.length
    lc_target, lc_t = memory.lc_target, memory.lc_t
    path_l, path_d, on_path, near = nb.path_lane, nb.path_dist, nb.on_path, nb.near
    cos_yaw, sin_yaw, half_diag = nb.cos_yaw, nb.sin_yaw, nb.half_diag
    vi = v[i]
    amax, bc = actors.max_accel[i], actors.comfort_brake[i]
    T, s0 = prm.idm_headway_s, prm.idm_gap_m
    look = prm.lookahead_m
    ci, si = cos_yaw[i], sin_yaw[i]
    look2 = (look + REACH_MARGIN_M) ** 2
    # the actors within reach, in row order (a branch-free pass, then only those)
    n_near = 0
    for j in range(x.shape[0]):
        dx = x[j] - x[i]
        dy = y[j] - y[i]
        near[n_near] = j
        n_near += (not dx * dx + dy * dy > look2) & (j != i)
    for q in range(n_near):
        j = near[q]
        dx = x[j] - x[i]
        dy = y[j] - y[i]
        lj = lane[j]
        gap = NO_GAP_M
        # on the path: the gap along it
        lt = lc_target[j]
        for k in range(n_path if on_path[lj] == r + 1 or (lt >= 0 and on_path[lt] == r + 1) else 0):
            if lj == path_l[k] or (lc_target[j] == path_l[k] and lc_t[j] > LC_VISIBLE_S):
                dd = path_d[k] + s[j]
                if k == 0 and lj != path_l[0]:
                    dd = path_d[0] + s[j] * length[path_l[0]] / max(length[lj], 1e-9)
                if dd > 0.0:
                    gap = dd - 0.5 * (L[i] + L[j])
                    break
        # else in the corridor ahead
        lon = dx * ci + dy * si
        if gap > 1e8 and 0.0 < lon < CORRIDOR_M:
            lat = -dx * si + dy * ci
            # The exact test below needs cos / sin of the relative heading; skip it where it
            # must fail: |lat| beyond any lateral extent j can have, or headings apart by
            # clearly more than acos(CORRIDOR_MIN_COS).
            maybe = abs(lat) < 0.5 * W[i] + half_diag[j] + CORRIDOR_MARGIN_M + PREFILTER_EPS
            if maybe:
                maybe = cos_yaw[j] * ci + sin_yaw[j] * si >= CORRIDOR_MIN_COS - PREFILTER_EPS
            if maybe:
                cdy = math.cos(yaw[j] - yaw[i])
                sdy = abs(math.sin(yaw[j] - yaw[i]))
                half_j = 0.5 * W[j] * abs(cdy) + 0.5 * L[j] * sdy  # j's lateral half extent
                if abs(lat) < 0.5 * W[i] + half_j + CORRIDOR_MARGIN_M and cdy > CORRIDOR_MIN_COS:
                    gap = lon - 0.5 * L[i] - (0.5 * L[j] * abs(cdy) + 0.5 * W[j] * sdy)
        if gap < look:
            # a standing leader: v * cos is a signed zero, which leaves the term unchanged
            vj_along = 0.0 if v[j] == 0.0 else v[j] * math.cos(yaw[j] - yaw[i])
            term = idm_term(vi, vi - vj_along, gap, amax, bc, T, s0)
            b = tighter(b, term, j, gap, REASON_FOLLOW)
    return b
