"""Test roads: a hand-built crossroad (two straight roads crossing, split at the junction, plus a
left-turn connector: lane 6, a quarter circle of radius 11.75 m from lane 0 to lane 5), a grid
town of straight two-way roads, and a synthetic lane-following series on it (the last two are
`sffaudit.log.synthetic`'s, which the speed benchmark uses too)."""

import numpy as np

from sffaudit.log.roadmap import RoadMap
from sffaudit.log.synthetic import grid_town, synthetic_series


def crossroad() -> RoadMap:
    """Lanes 0 -> 1 -> 2 run west to east at y = -1.75; 3 -> 4 -> 5 south to north at x = 1.75;
    1 and 4 are the straight junction connectors, 6 the left turn 0 -> 5."""
    th = np.linspace(-np.pi / 2, 0, 30)
    r = 11.75
    lanes = [
        np.array([[-60, -1.75], [-10, -1.75]]),
        np.array([[-10, -1.75], [10, -1.75]]),
        np.array([[10, -1.75], [60, -1.75]]),
        np.array([[1.75, -60], [1.75, -10]]),
        np.array([[1.75, -10], [1.75, 10]]),
        np.array([[1.75, 10], [1.75, 60]]),
        np.stack([-10 + r * np.cos(th), 10 + r * np.sin(th)], 1),
    ]
    pts = np.concatenate(lanes).astype(float)
    counts = [len(p) for p in lanes]
    succ = [[1, 6], [2], [], [4], [5], [], [5]]
    n = len(lanes)
    none = np.full(n, -1, np.int32)
    return RoadMap(
        points=pts, lane_start=np.concatenate([[0], np.cumsum(counts)]),
        width_m=np.full(n, 3.5), speed_limit_mps=np.full(n, 13.9), left=none, right=none,
        succ_start=np.concatenate([[0], np.cumsum([len(s) for s in succ])]),
        succ=np.array([x for s in succ for x in s], np.int32),
        junction=np.array([-1, 0, -1, -1, 0, -1, 0], np.int32), turn=np.zeros(n, np.int8),
        stop_lane=np.zeros(0, np.int32), stop_s=np.zeros(0), stop_signal=np.zeros(0, np.int32),
        signal_junction=np.zeros(0, np.int32), junction_center=np.zeros((1, 2)),
        junction_radius_m=np.array([15.0]),
    )


def make_states(x, y, yaw, speed, accel, lane, length=4.6, width=1.9):
    from sffaudit.log.types import ActorStates

    n = len(x)
    return ActorStates.from_arrays(
        id=np.arange(n) + 1, kind=np.zeros(n), x=x, y=y, yaw=yaw, speed=speed, accel=accel,
        steer=np.zeros(n), length=np.full(n, length), width=np.full(n, width), lane=lane,
        flags=np.zeros(n),
    )


__all__ = ["crossroad", "grid_town", "make_states", "synthetic_series"]
