"""Hand-rolled road maps and states for RSS tests (no simulator needed)."""

from __future__ import annotations

import numpy as np

from sffaudit.log import ActorStates, RoadMap


def straight_road() -> RoadMap:
    """Lane 0: y=0 eastbound (right lane), lane 1: y=3.5 eastbound (left of 0), lane 2: y=7
    westbound, lane 3: x=300 northbound (crosses all)."""
    xs = np.linspace(0.0, 1000.0, 11)
    lanes = [
        np.stack([xs, np.zeros_like(xs)], 1),
        np.stack([xs, np.full_like(xs, 3.5)], 1),
        np.stack([xs[::-1], np.full_like(xs, 7.0)], 1),
        np.stack([np.full(5, 300.0), np.linspace(-200.0, 200.0, 5)], 1),
    ]
    counts = [len(p) for p in lanes]
    return RoadMap(
        points=np.concatenate(lanes),
        lane_start=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        width_m=np.full(4, 3.5),
        speed_limit_mps=np.full(4, 15.0),
        left=np.array([1, -1, -1, -1], dtype=np.int32),
        right=np.array([-1, 0, -1, -1], dtype=np.int32),
        succ_start=np.zeros(5, dtype=np.int64),
        succ=np.zeros(0, dtype=np.int32),
        junction=np.full(4, -1, dtype=np.int32),
        turn=np.zeros(4, dtype=np.int8),
        stop_lane=np.zeros(0, dtype=np.int32),
        stop_s=np.zeros(0),
        stop_signal=np.zeros(0, dtype=np.int32),
        signal_junction=np.zeros(0, dtype=np.int32),
        junction_center=np.zeros((0, 2)),
        junction_radius_m=np.zeros(0),
    )


def states(rows: list[dict]) -> ActorStates:
    """rows: dicts with id, x, y, yaw, speed, lane (+ optional length, width, kind, flags)."""
    cols = {f: [] for f in ActorStates.field_names()}
    for r in rows:
        for f in ActorStates.field_names():
            default = {
                "length": 4.6,
                "width": 1.9,
                "kind": 0,
                "flags": 0,
                "accel": 0.0,
                "steer": 0.0,
            }.get(f)
            cols[f].append(r.get(f, default))
    return ActorStates.from_arrays(**cols)
