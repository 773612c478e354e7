"""Test roads: a hand-built crossroad (two straight roads crossing, split at the junction, plus a
left-turn connector: lane 6, a quarter circle of radius 11.75 m from lane 0 to lane 5), a grid
town of straight two-way roads, and a synthetic lane-following series on it."""

import numpy as np

from sffaudit.log.roadmap import RoadMap
from sffaudit.log.types import StateSeries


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


def grid_town(n_roads: int = 4, spacing_m: float = 100.0) -> RoadMap:
    """n_roads east-west and n_roads north-south two-way roads (one lane per direction, 3.5 m),
    each lane one straight polyline through every crossing, no connectors."""
    span = spacing_m * (n_roads - 1)
    lanes = []
    for i in range(n_roads):
        c = i * spacing_m
        lanes.append([[-20.0, c - 1.75], [span + 20.0, c - 1.75]])  # eastbound
        lanes.append([[span + 20.0, c + 1.75], [-20.0, c + 1.75]])  # westbound
        lanes.append([[c + 1.75, -20.0], [c + 1.75, span + 20.0]])  # northbound
        lanes.append([[c - 1.75, span + 20.0], [c - 1.75, -20.0]])  # southbound
    pts = np.array(lanes, dtype=np.float64).reshape(-1, 2)
    n = len(lanes)
    none = np.full(n, -1, np.int32)
    return RoadMap(
        points=pts, lane_start=np.arange(0, 2 * n + 1, 2, dtype=np.int64),
        width_m=np.full(n, 3.5), speed_limit_mps=np.full(n, 13.9), left=none, right=none,
        succ_start=np.zeros(n + 1, np.int64), succ=np.zeros(0, np.int32), junction=none,
        turn=np.zeros(n, np.int8), stop_lane=np.zeros(0, np.int32), stop_s=np.zeros(0),
        stop_signal=np.zeros(0, np.int32), signal_junction=np.zeros(0, np.int32),
        junction_center=np.zeros((0, 2)), junction_radius_m=np.zeros(0),
    )


def synthetic_series(
    road_map: RoadMap, n_steps: int = 5000, n_actors: int = 51, dt_s: float = 0.05, seed: int = 0
) -> StateSeries:
    """Actors following lanes at 6-12 m/s with slowly varying acceleration, spread evenly over
    the lanes (gaps of tens of metres), wrapping at the lane ends. Shapes (T, N)."""
    rng = np.random.default_rng(seed)
    length = road_map.lane_length_m
    lane = np.arange(n_actors) % road_map.n_lanes
    per_lane = np.bincount(lane, minlength=road_map.n_lanes)
    rank = np.array([np.sum(lane[:i] == lane[i]) for i in range(n_actors)])
    s = (rank + rng.uniform(0, 0.3, n_actors)) * length[lane] / per_lane[lane]
    v = rng.uniform(6.0, 12.0, n_actors)
    xs, ys, yaws, vs, accs = (np.zeros((n_steps, n_actors)) for _ in range(5))
    for k in range(n_steps):  # synthetic data generation, not a hot path
        acc = 0.8 * np.sin(0.05 * k + np.arange(n_actors))
        x, y, h = road_map.pose_at(lane, s % length[lane])
        xs[k], ys[k], yaws[k], vs[k], accs[k] = x, y, h, v, acc
        s = s + v * dt_s
        v = np.clip(v + acc * dt_s, 4.0, 13.0)
    shape = (n_steps, n_actors)
    return StateSeries(
        steps=np.arange(n_steps), t_s=np.arange(n_steps) * dt_s, ids=np.arange(n_actors),
        valid=np.ones(shape, bool), kind=np.zeros(shape, np.int8), x=xs, y=ys, yaw=yaws,
        speed=vs, accel=accs, steer=np.zeros(shape), length=np.full(shape, 4.6),
        width=np.full(shape, 1.9), lane=np.broadcast_to(lane, shape).astype(np.int32),
        flags=np.zeros(shape, np.uint32),
    )
