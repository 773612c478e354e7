"""Hand-built scenes with known answers, written as real MCAP logs.

Two maps: a straight two-lane road (lanes 0 and 1, both eastbound) and a crossroad (lane 0
eastbound through the origin, lane 1 northbound through it, each with a stop line 10 m before
the centre on its own signal group). Actors move at constant speed (or stand); the states are
exact kinematics, the accel column the true acceleration.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from sffaudit.log import (
    SCHEMA_VERSION,
    ActorFlag,
    ActorKind,
    ActorStates,
    Decision,
    Event,
    EventKind,
    LightState,
    RoadMap,
    RunMeta,
    TrafficLights,
)
from sffaudit.log.writer import RunWriter

DT_S = 0.05
SEDAN_SPEC = {
    "kind": 0,
    "name": "sedan",
    "length_m": 4.7,
    "width_m": 1.85,
    "wheelbase_m": 2.8,
    "max_accel_mps2": 3.0,
    "comfort_brake_mps2": 3.0,
    "max_brake_mps2": 8.0,
    "max_steer_rad": 0.61,
}


def _map(
    lanes: list[np.ndarray],
    left: list[int],
    right: list[int],
    stops: list[tuple[int, float, int]],
    n_signals: int,
) -> RoadMap:
    counts = [len(p) for p in lanes]
    n = len(lanes)
    return RoadMap(
        points=np.concatenate(lanes).astype(float),
        lane_start=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        width_m=np.full(n, 3.5),
        speed_limit_mps=np.full(n, 11.1),
        left=np.array(left, dtype=np.int32),
        right=np.array(right, dtype=np.int32),
        succ_start=np.zeros(n + 1, dtype=np.int64),
        succ=np.zeros(0, dtype=np.int32),
        junction=np.full(n, -1, dtype=np.int32),
        turn=np.zeros(n, dtype=np.int8),
        stop_lane=np.array([s[0] for s in stops], dtype=np.int32),
        stop_s=np.array([s[1] for s in stops], dtype=float),
        stop_signal=np.array([s[2] for s in stops], dtype=np.int32),
        signal_junction=np.zeros(n_signals, dtype=np.int32),
        junction_center=np.zeros((1, 2)),
        junction_radius_m=np.array([12.0]),
        name="test",
    )


def straight_road() -> RoadMap:
    """Lane 0 (y = 0) and lane 1 (y = 3.5, its left neighbour), eastbound, x from -200 to 400."""
    xs = np.linspace(-200, 400, 61)
    l0 = np.stack([xs, np.zeros_like(xs)], 1)
    l1 = np.stack([xs, np.full_like(xs, 3.5)], 1)
    return _map([l0, l1], left=[1, -1], right=[-1, 0], stops=[], n_signals=0)


def crossroad() -> RoadMap:
    """Lane 0 eastbound along y = 0 from x = -150; lane 1 northbound along x = 0 from y = -150.
    Stop lines at s = 140 m (10 m before the centre) on signal 0 (lane 0) and 1 (lane 1)."""
    s = np.linspace(-150, 150, 31)
    l0 = np.stack([s, np.zeros_like(s)], 1)
    l1 = np.stack([np.zeros_like(s), s], 1)
    return _map(
        [l0, l1], left=[-1, -1], right=[-1, -1], stops=[(0, 140.0, 0), (1, 140.0, 1)], n_signals=2
    )


Actor = Callable[[float], tuple[float, float, float, float, float]]  # t -> x, y, yaw, v, a


def constant(x0: float, y0: float, yaw: float, v: float) -> Actor:
    c, s = np.cos(yaw), np.sin(yaw)
    return lambda t: (x0 + c * v * t, y0 + s * v * t, yaw, v, 0.0)


def write_scene(
    path: Path,
    road_map: RoadMap,
    actors: Sequence[Actor],
    lanes: Sequence[int],
    n_steps: int,
    *,
    policy: str = "autopilot",
    lights: Callable[[int], Sequence[int]] | None = None,
    events: Callable[[int, ActorStates], list[Event]] | None = None,
    stop_on_contact: bool = True,
) -> Path:
    """Write the scene; actor 0 is the ego. Decisions: the ego's own (constant) control."""
    meta = RunMeta(
        schema_version=SCHEMA_VERSION,
        source="test",
        seed=0,
        dt_s=DT_S,
        steps_planned=n_steps,
        policy=policy,
        policy_params={},
        scenario={"name": "test"},
        ego_id=0,
        vehicle_specs={"0": SEDAN_SPEC},
        package_versions={},
        git_commit="test",
    )
    n = len(actors)
    with RunWriter(path, meta, road_map, force=True) as w:
        for k in range(n_steps):
            t = k * DT_S
            cols = np.array([a(t) for a in actors])
            st = ActorStates.from_arrays(
                id=np.arange(n),
                kind=np.full(n, int(ActorKind.SEDAN)),
                x=cols[:, 0],
                y=cols[:, 1],
                yaw=cols[:, 2],
                speed=cols[:, 3],
                accel=cols[:, 4],
                steer=np.zeros(n),
                length=np.full(n, 4.7),
                width=np.full(n, 1.85),
                lane=np.array(lanes),
                flags=np.array([int(ActorFlag.EGO)] + [0] * (n - 1)),
            )
            tl = None
            if lights is not None:
                states = lights(k)
                tl = TrafficLights(
                    ids=np.arange(len(states), dtype=np.int32),
                    state=np.array(states, dtype=np.int8),
                )
            dec = Decision(
                step=k,
                policy=policy,
                nominal_accel_mps2=float(cols[0, 4]),
                nominal_steer_rad=0.0,
                accel_mps2=float(cols[0, 4]),
                steer_rad=0.0,
                rationale="<b>constant</b> speed & no steer",
            )
            evs = events(k, st) if events is not None else []
            w.write_step(k, t, st, tl, dec, evs)
            if stop_on_contact and any(e.kind == EventKind.COLLISION for e in evs):
                break
    return path


def red_light(k: int) -> list[int]:
    """Signal 0 (eastbound) red throughout, signal 1 (northbound) green."""
    return [int(LightState.RED), int(LightState.GREEN)]
