"""Lateral control: pure pursuit (Coulter 1992) of a point on the reference lane centre line.

The lookahead is pursuit_gain_s * v + pursuit_min_m [m] along the route from the rear axle's
projection; during a lane change the point is shifted from the target lane by the remaining
offset, which falls from lc_d0 to 0 along a smoothstep over lane_change_s. The front-wheel
angle atan(2 wheelbase sin(alpha) / dist) steers the rear axle onto the circle through the
point (alpha the bearing of the point from the heading), clipped to max_steer.
"""

from __future__ import annotations

import math

from simulator.driver.route import along_route
from simulator.kernels import helper, point_at

MIN_PURSUIT_DIST_M = 1.0
MIN_LC_SPEED_MPS = 1.0  # the lane-change profile looks ahead at least at this speed


@helper
def lane_change_offset(d0, t_s, ahead_s, duration_s):
    """Lateral offset [m] from the target lane `ahead_s` [s] after t_s [s] into a lane change
    that started d0 [m] off it and lasts duration_s [s] (smoothstep, 0 once done)."""
    tau = min((t_s + ahead_s) / duration_s, 1.0)
    return d0 * (1.0 - tau * tau * (3.0 - 2.0 * tau))


@helper
def pursuit_steer(i, ref, s_ref, prm, geo, actors, memory, nb):
    """Front-wheel angle [rad] for row i pursuing the route ahead of (ref, s_ref [m])."""
    vi, wb, yaw = actors.speed[i], actors.wheelbase[i], actors.yaw[i]
    ci, si = nb.cos_yaw[i], nb.sin_yaw[i]
    ld = max(prm.pursuit_gain_s * vi + prm.pursuit_min_m, prm.pursuit_min_m)
    lr = 0.5 * wb
    rx = actors.x[i] - lr * ci
    ry = actors.y[i] - lr * si
    lane, s = along_route(geo, ref, s_ref + ld, memory.dest_lane[i])
    tx, ty, tdx, tdy = point_at(geo, lane, s)
    if memory.lc_target[i] >= 0:
        th = math.atan2(tdy, tdx)
        ahead_s = ld / max(vi, MIN_LC_SPEED_MPS)
        off = lane_change_offset(memory.lc_d0[i], memory.lc_t[i], ahead_s, prm.lane_change_s)
        tx -= off * math.sin(th)
        ty += off * math.cos(th)
    ax_ = tx - rx
    ay_ = ty - ry
    alpha = math.atan2(ay_, ax_) - yaw
    alpha = (alpha + math.pi) % (2.0 * math.pi) - math.pi
    dist_t = max(math.sqrt(ax_ * ax_ + ay_ * ay_), MIN_PURSUIT_DIST_M)
    delta_s = math.atan(2.0 * wb * math.sin(alpha) / dist_t)
    smax = actors.max_steer[i]
    return min(max(delta_s, -smax), smax)
