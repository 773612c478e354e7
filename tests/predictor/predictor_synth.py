"""Small hand-built towns and logs for the predictor tests (no simulator needed)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sffaudit.log.roadmap import RoadMap
from sffaudit.log.types import SCHEMA_VERSION, ActorKind, LightState, RunMeta, StateSeries

HALF_LANE_M = 1.75
ARM_M = 100.0


def cross_map() -> RoadMap:
    """A crossroad of four straight two-way arms: lanes 0 east (y=-1.75), 1 west (y=+1.75),
    2 north (x=+1.75), 3 south (x=-1.75), each from -100 m to +100 m; every lane has a stop
    line 8 m before the centre, obeying signal group 0 (east/west) or 1 (north/south)."""
    h, a = HALF_LANE_M, ARM_M
    lanes = [
        np.array([[-a, -h], [0.0, -h], [a, -h]]),
        np.array([[a, h], [0.0, h], [-a, h]]),
        np.array([[h, -a], [h, 0.0], [h, a]]),
        np.array([[-h, a], [-h, 0.0], [-h, -a]]),
    ]
    counts = [len(p) for p in lanes]
    n = len(lanes)
    return RoadMap(
        points=np.concatenate(lanes),
        lane_start=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        width_m=np.full(n, 3.5),
        speed_limit_mps=np.full(n, 12.0),
        left=np.full(n, -1, np.int32),
        right=np.full(n, -1, np.int32),
        succ_start=np.zeros(n + 1, np.int64),
        succ=np.zeros(0, np.int32),
        junction=np.full(n, -1, np.int32),
        turn=np.zeros(n, np.int8),
        stop_lane=np.arange(n, dtype=np.int32),
        stop_s=np.full(n, a - 8.0),
        stop_signal=np.array([0, 0, 1, 1], np.int32),
        signal_junction=np.zeros(2, np.int32),
        junction_center=np.zeros((1, 2)),
        junction_radius_m=np.array([10.0]),
    )


@dataclass
class SynthLog:
    states: StateSeries
    road_map: RoadMap
    lights: np.ndarray
    light_ids: np.ndarray
    meta: RunMeta


def _meta(seed: int, dt_s: float, steps: int, aggression: str) -> RunMeta:
    return RunMeta(
        schema_version=SCHEMA_VERSION, source="test", seed=seed, dt_s=dt_s, steps_planned=steps,
        policy="none", policy_params={}, scenario={"aggression": aggression}, ego_id=0,
        vehicle_specs={}, package_versions={}, git_commit="test",
    )


def series_from_arrays(x, y, yaw, speed, accel, valid, kind, length, width, lane, dt_s):
    """StateSeries from (T, N) arrays; zeros where not valid."""
    t, n = x.shape
    z = lambda a, dt=np.float64: np.where(valid, a, 0).astype(dt)  # noqa: E731
    return StateSeries(
        steps=np.arange(t, dtype=np.int64), t_s=np.arange(t) * dt_s,
        ids=np.arange(n, dtype=np.int64), valid=valid.copy(),
        kind=z(np.broadcast_to(kind, (t, n)), np.int8), x=z(x), y=z(y), yaw=z(yaw),
        speed=z(speed), accel=z(accel), steer=np.zeros((t, n)),
        length=z(np.broadcast_to(length, (t, n))), width=z(np.broadcast_to(width, (t, n))),
        lane=z(np.broadcast_to(lane, (t, n)), np.int32), flags=np.zeros((t, n), np.uint32),
    )


def traffic_log(seed: int = 0, n: int = 12, steps: int = 600, dt_s: float = 0.05,
                aggression: str = "No") -> SynthLog:
    """Vehicles driving along the four lanes: they track a desired speed, and brake to stop at
    their stop line while their light is red (the light of group 0 is red for the first half
    of the run, group 1 for the second). Straight lanes, so yaw is constant per vehicle."""
    rng = np.random.default_rng(seed)
    road = cross_map()
    lane = rng.integers(0, 4, n)
    s = rng.uniform(0.0, 80.0, n)
    v = rng.uniform(3.0, 12.0, n)
    v_des = rng.uniform(6.0, 13.0, n)
    kind = rng.integers(0, 4, n)
    length = np.where(kind == ActorKind.FIRE_ENGINE, 9.0, rng.uniform(4.0, 5.0, n))
    width = np.where(kind == ActorKind.FIRE_ENGINE, 2.5, 1.9)
    group = np.where(lane < 2, 0, 1)
    lights = np.zeros((steps, 2), np.int8)
    half = steps // 2
    lights[:half] = [LightState.RED, LightState.GREEN]
    lights[half:] = [LightState.GREEN, LightState.RED]
    S = np.zeros((steps, n))
    V = np.zeros((steps, n))
    A = np.zeros((steps, n))
    stop_s = road.stop_s[lane]
    for k in range(steps):
        red = lights[k, group] == LightState.RED
        gap = stop_s - s
        a = np.clip(1.0 * (v_des - v), -3.0, 2.0)
        need = (v**2) / (2 * np.maximum(gap - 1.0, 0.5))
        brake = red & (gap > -0.5) & (gap < 45.0)
        a = np.where(brake, -np.minimum(need, 6.0), a)
        A[k], S[k], V[k] = a, s, v
        v_new = np.maximum(v + a * dt_s, 0.0)
        s = s + 0.5 * (v + v_new) * dt_s
        v = v_new
    xs, ys, hs = road.pose_at(np.repeat(lane[None], steps, 0).ravel(), S.ravel())
    X, Y, H = (q.reshape(steps, n) for q in (xs, ys, hs))
    valid = road.lane_length_m[lane] - 1.0 > S
    valid = np.cumprod(valid, axis=0).astype(bool)  # once off the end, gone
    states = series_from_arrays(X, Y, H, V, A, valid, kind, length, width, lane, dt_s)
    return SynthLog(states, road, lights, np.array([0, 1]), _meta(seed, dt_s, steps, aggression))
