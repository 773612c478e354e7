"""Lateral control of the SFF policy: pure pursuit of a lane centre line along the path.

The reference is the current lane continued along the route path, or, during a lane change, the
target lane (the ego's arc length mapped by the lane-length ratio, as the NPC driver does); pure
pursuit with a lookahead that grows with speed then draws a smooth S onto the target lane.
"""

from __future__ import annotations

import math

import numpy as np

from sffaudit.log import RoadMap


def pursuit_point(
    road_map: RoadMap, lanes: np.ndarray, lane: int, s_m: float
) -> tuple[float, float]:
    """Point at arc length s_m [m] of `lane`, continued along `lanes` (the path after it; the
    first successor where the path ends)."""
    length = road_map.lane_length_m
    path = [int(q) for q in lanes]
    k = path.index(lane) if lane in path else -1
    cur = int(lane)
    s = float(s_m)
    while s > length[cur]:
        nxt = path[k + 1] if 0 <= k < len(path) - 1 else -1
        if nxt < 0:
            succ = road_map.successors(cur)
            if succ.size == 0:
                s = float(length[cur])
                break
            nxt = int(succ[0])
        s -= float(length[cur])
        cur, k = nxt, k + 1
    x, y, _ = road_map.pose_at(np.array([cur]), np.array([s]))
    return float(x[0]), float(y[0])


def pure_pursuit(
    x_m: float,
    y_m: float,
    yaw_rad: float,
    wheelbase_m: float,
    max_steer_rad: float,
    target: tuple[float, float],
) -> float:
    """Front-wheel angle [rad] steering the rear axle onto `target` (x, y) [m]."""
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
) -> tuple[float, float, float, float]:
    """(x, y, heading, s) [m, m, rad, m] of the point on `target` beside arc length s_m of
    `lane` (`lane_change_s`)."""
    s_t = lane_change_s(road_map, lane, s_m, target)
    x, y, h = road_map.pose_at(np.array([target]), np.array([s_t]))
    return float(x[0]), float(y[0]), float(h[0]), s_t
