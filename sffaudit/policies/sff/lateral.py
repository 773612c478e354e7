"""Rule "lateral": pure pursuit of a lane centre line along the path, and the lane-change pose.

The reference is the current lane continued along the route path, or, during a lane change,
the target lane (the ego's arc length mapped by the lane-length ratio, as the NPC driver does);
pure pursuit with a lookahead that grows with speed then draws a smooth S onto the target lane.
Whether a lane change may start is the policy's (the ego placed in the target lane must have
potential 0 with everyone: `SffPolicy._lane_change_clear`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sffaudit.log import RoadMap
from sffaudit.policies.sff.tables import RoadTables


@njit(cache=True)
def lane_pose(road: RoadTables, lane: int, s_m: float) -> tuple[float, float, float]:
    """(x, y [m], heading [rad]) of the centre line at arc length s_m [m] of `lane`, clipped to
    the lane: the point of `RoadMap.pose_at` (its heading with libm's atan2)."""
    ln = road.lane_len_m[lane]
    s = ln if s_m > ln else (0.0 if s_m < 0.0 else s_m)
    lo = road.lane_start[lane]
    hi = road.lane_start[lane + 1] - 1
    g = road.s_global[lo] + s
    i = np.searchsorted(road.s_global, g, side="right") - 1
    i = min(max(i, lo), hi - 1)
    pts = road.points
    sx = pts[i + 1, 0] - pts[i, 0]
    sy = pts[i + 1, 1] - pts[i, 1]
    seg_len = max(math.sqrt(sx * sx + sy * sy), 1e-12)
    f = (s - road.s_vertex[i]) / seg_len
    return pts[i, 0] + sx * f, pts[i, 1] + sy * f, math.atan2(sy, sx)


@njit(cache=True, error_model="numpy")
def pursuit_point(
    road: RoadTables, lanes: np.ndarray, lane: int, s_m: float
) -> tuple[float, float]:
    """(x, y) [m] of the point at arc length s_m [m] of `lane`, continued along `lanes` (the
    path after it; the first successor where the path ends; the end of a dead-end lane)."""
    n_path = lanes.shape[0]
    k = -1
    for q in range(n_path):
        if lanes[q] == lane:
            k = q
            break
    cur = lane
    s = s_m
    while s > road.lane_len_m[cur]:
        nxt = lanes[k + 1] if 0 <= k < n_path - 1 else -1
        if nxt < 0:
            if road.succ_start[cur + 1] == road.succ_start[cur]:
                s = road.lane_len_m[cur]
                break
            nxt = road.succ[road.succ_start[cur]]
        s -= road.lane_len_m[cur]
        cur, k = nxt, k + 1
    x, y, _ = lane_pose(road, cur, s)
    return x, y


def pure_pursuit(
    x_m: float,
    y_m: float,
    yaw_rad: float,
    wheelbase_m: float,
    max_steer_rad: float,
    target: tuple[float, float],
) -> float:
    """Front-wheel angle [rad], within +-max_steer_rad, that steers the rear axle of a car at
    (x_m, y_m) heading yaw_rad onto `target` (x, y) [m] on a circular arc."""
    rx = x_m - 0.5 * wheelbase_m * math.cos(yaw_rad)
    ry = y_m - 0.5 * wheelbase_m * math.sin(yaw_rad)
    alpha = math.atan2(target[1] - ry, target[0] - rx) - yaw_rad
    alpha = (alpha + math.pi) % (2.0 * math.pi) - math.pi
    dist = max(math.hypot(target[0] - rx, target[1] - ry), 1.0)
    steer = math.atan(2.0 * wheelbase_m * math.sin(alpha) / dist)
    return float(min(max(steer, -max_steer_rad), max_steer_rad))


def lane_change_s(road_map: RoadMap, lane: int, s_m: float, target: int) -> float:
    """Arc length [m] on `target` beside arc length s_m of `lane` (lane-length ratio)."""
    length = road_map.lane_length_m
    return s_m * float(length[target]) / max(float(length[lane]), 1e-9)


def lane_change_pose(
    road_map: RoadMap, lane: int, s_m: float, target: int
) -> tuple[float, float, float]:
    """(x, y, heading) [m, m, rad] of the point on `target` beside arc length s_m of `lane`
    (`lane_change_s`), from `RoadMap.pose_at` (numpy's arctan2 for the heading)."""
    s_t = lane_change_s(road_map, lane, s_m, target)
    x, y, h = road_map.pose_at(np.array([target]), np.array([s_t]))
    return float(x[0]), float(y[0]), float(h[0])
