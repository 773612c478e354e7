"""Synthetic data-contract values for tests and benchmarks: a street grid and lane-following
traffic, built from the contract's own types only (no simulator), deterministic given a seed."""

from __future__ import annotations

import numpy as np

from sffaudit.log.roadmap import RoadMap
from sffaudit.log.types import StateSeries


def grid_town(
    n_roads: int = 4,
    spacing_m: float = 100.0,
    *,
    margin_m: float = 20.0,
    lane_offset_m: float = 1.75,
    mid_vertex: bool = False,
    name: str = "town",
) -> RoadMap:
    """n_roads east-west and n_roads north-south two-way roads `spacing_m` apart (one 3.5 m lane
    per direction, centre lines `lane_offset_m` off the road axis), each lane one straight
    polyline through every crossing that overshoots the grid by `margin_m`; no connectors, no
    lights. Lanes in the order eastbound, westbound, northbound, southbound per road; with
    `mid_vertex` each lane gets a third vertex halfway (multi-segment lanes)."""
    lo, hi = -margin_m, spacing_m * (n_roads - 1) + margin_m
    lanes = []
    for i in range(n_roads):
        c = i * spacing_m
        lanes.append([[lo, c - lane_offset_m], [hi, c - lane_offset_m]])  # eastbound
        lanes.append([[hi, c + lane_offset_m], [lo, c + lane_offset_m]])  # westbound
        lanes.append([[c + lane_offset_m, lo], [c + lane_offset_m, hi]])  # northbound
        lanes.append([[c - lane_offset_m, hi], [c - lane_offset_m, lo]])  # southbound
    pts = np.array(lanes, dtype=np.float64)  # (L, 2, 2)
    if mid_vertex:
        pts = np.concatenate([pts[:, :1], pts.mean(axis=1, keepdims=True), pts[:, 1:]], axis=1)
    n, per_lane = pts.shape[0], pts.shape[1]
    none = np.full(n, -1, np.int32)
    return RoadMap(
        points=pts.reshape(-1, 2),
        lane_start=np.arange(0, per_lane * n + 1, per_lane, dtype=np.int64),
        width_m=np.full(n, 3.5),
        speed_limit_mps=np.full(n, 13.9),
        left=none,
        right=none.copy(),
        succ_start=np.zeros(n + 1, np.int64),
        succ=np.zeros(0, np.int32),
        junction=none.copy(),
        turn=np.zeros(n, np.int8),
        stop_lane=np.zeros(0, np.int32),
        stop_s=np.zeros(0),
        stop_signal=np.zeros(0, np.int32),
        signal_junction=np.zeros(0, np.int32),
        junction_center=np.zeros((0, 2)),
        junction_radius_m=np.zeros(0),
        name=name,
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
