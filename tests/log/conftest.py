"""Synthetic runs for the log tests: a two-lane road map, run metadata, and a run whose actors
spawn and despawn, with lights, decisions and events."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from sffaudit.log import (
    SCHEMA_VERSION,
    ActorFlag,
    ActorStates,
    Decision,
    Event,
    EventKind,
    RoadMap,
    RunMeta,
    TrafficLights,
)
from sffaudit.log.writer import RunWriter

DT_S = 0.05
SEDAN_SPEC = {
    "kind": 0,
    "name": "sedan",
    "length_m": 4.5,
    "width_m": 1.9,
    "wheelbase_m": 2.7,
    "max_accel_mps2": 3.0,
    "comfort_brake_mps2": 3.0,
    "max_brake_mps2": 8.0,
    "max_steer_rad": 0.6,
}


def make_road_map() -> RoadMap:
    """Two parallel 100 m lanes (0 -> 1 neighbours) and one junction connector;
    two signal groups (one stop line on each lane), as the synthetic runs switch two lights."""
    points = np.array(
        [[0.0, 0.0], [50.0, 0.0], [100.0, 0.0], [0.0, 3.5], [100.0, 3.5], [100.0, 0.0], [110.0, 5]]
    )
    return RoadMap(
        points=points,
        lane_start=np.array([0, 3, 5, 7]),
        width_m=np.array([3.5, 3.5, 3.0]),
        speed_limit_mps=np.array([13.9, 13.9, 8.0]),
        left=np.array([1, -1, -1], dtype=np.int32),
        right=np.array([-1, 0, -1], dtype=np.int32),
        succ_start=np.array([0, 1, 1, 1]),
        succ=np.array([2], dtype=np.int32),
        junction=np.array([-1, -1, 0], dtype=np.int32),
        turn=np.array([0, 0, 2], dtype=np.int8),
        stop_lane=np.array([0, 1], dtype=np.int32),
        stop_s=np.array([98.0, 98.0]),
        stop_signal=np.array([0, 1], dtype=np.int32),
        signal_junction=np.array([0, 0], dtype=np.int32),
        junction_center=np.array([[105.0, 2.0]]),
        junction_radius_m=np.array([12.0]),
        name="two-lane",
    )


def make_meta(steps: int = 100, seed: int = 7) -> RunMeta:
    return RunMeta(
        schema_version=SCHEMA_VERSION,
        source="sffaudit-sim",
        seed=seed,
        dt_s=DT_S,
        steps_planned=steps,
        policy="sff",
        policy_params={"margin_m": 0.5},
        scenario={"name": "test-town", "aggression": "high", "n_npc": 3},
        ego_id=0,
        vehicle_specs={"0": SEDAN_SPEC},
        package_versions={"numpy": np.__version__},
        git_commit="0" * 40,
    )


@dataclass(frozen=True)
class SyntheticRun:
    """A run as the writer receives it, step by step."""

    states: list[ActorStates]
    lights: list[TrafficLights]
    decisions: list[Decision]
    events: list[list[Event]]

    @property
    def n_steps(self) -> int:
        return len(self.states)


def synthetic_run(n_steps: int, n_actors: int, seed: int = 0) -> SyntheticRun:
    """Actor 0 is the ego and always present; actor i > 0 lives for a window of steps, and
    windows differ so the valid mask has holes at both ends. Rows are shuffled per step."""
    rng = np.random.default_rng(seed)
    ids = np.arange(n_actors, dtype=np.int64) * 3 + 5  # non-contiguous ids
    ids[0] = 0
    spawn = rng.integers(0, max(n_steps // 2, 1), n_actors)
    life = rng.integers(max(n_steps // 4, 1), n_steps + 1, n_actors)
    spawn[0], life[0] = 0, n_steps
    states, lights, decisions, events = [], [], [], []
    for k in range(n_steps):
        alive = np.flatnonzero((spawn <= k) & (k < spawn + life))
        alive = rng.permutation(alive)
        m = alive.shape[0]
        flags = np.zeros(m, dtype=np.uint32)
        flags[ids[alive] == 0] = ActorFlag.EGO
        states.append(
            ActorStates.from_arrays(
                id=ids[alive],
                kind=alive % 4,
                x=rng.normal(50, 20, m),
                y=rng.normal(0, 2, m),
                yaw=rng.uniform(-np.pi, np.pi, m),
                speed=rng.uniform(0, 15, m),
                accel=rng.normal(0, 1, m),
                steer=rng.normal(0, 0.1, m),
                length=np.full(m, 4.5) + alive * 0.01,
                width=np.full(m, 1.9),
                lane=np.where(alive % 3 == 0, -1, alive % 3),
                flags=flags,
            )
        )
        lights.append(
            TrafficLights(
                ids=np.array([0, 1], dtype=np.int32),
                state=np.array([k // 7 % 3, (k // 7 + 1) % 3], dtype=np.int8),
            )
        )
        terms = {"v_target_mps": float(k), "gap_m": 10.0 + k}
        if k % 3 == 0:
            terms["only_every_third"] = -1.0
        decisions.append(
            Decision(
                step=k,
                policy="sff",
                nominal_accel_mps2=float(rng.normal()),
                nominal_steer_rad=float(rng.normal()),
                accel_mps2=float(rng.normal()),
                steer_rad=0.0,
                binding_actor=int(ids[alive[-1]]) if k % 2 else -1,
                rho=float(rng.uniform()),
                force=tuple(float(v) for v in rng.normal(size=4)),
                margin=float(rng.normal()),
                rationale=f"step {k}: keep lane",
                terms=terms,
            )
        )
        evs = []
        if k % 10 == 3:
            others = np.sort(ids[alive][ids[alive] != 0])  # an actor alive at step k
            other = int(others[0]) if others.size else -1
            evs.append(Event(k, k * DT_S, EventKind.COLLISION, 0, other, 1.5, -2.0, "a"))
        if k % 25 == 0:
            evs.append(Event(k, k * DT_S, EventKind.ARRIVAL, int(ids[alive][-1])))
        events.append(evs)
    return SyntheticRun(states, lights, decisions, events)


def write_run(path: Path, run: SyntheticRun, *, chunk_size: int = 1 << 20, **kw: object) -> Path:
    with RunWriter(path, make_meta(run.n_steps), make_road_map(), chunk_size=chunk_size, **kw) as w:
        for k in range(run.n_steps):
            w.write_step(k, k * DT_S, run.states[k], run.lights[k], run.decisions[k], run.events[k])
    return path


@pytest.fixture(scope="session")
def small_run() -> SyntheticRun:
    return synthetic_run(120, 9, seed=3)
