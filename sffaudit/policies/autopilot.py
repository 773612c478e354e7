"""Policy `autopilot`: the NPC driver model with zero aggression, applied to the ego row.

The policy keeps its own driver state for the ego (destination from `obs.route_lanes`, its
lane change in progress, light decisions); the rest of the scene comes from the observation.
Random lane changes are off, so the policy is deterministic.
"""

from __future__ import annotations

import numpy as np

from sffaudit.log import ActorKind, Decision
from sffaudit.policies.base import Observation
from simulator.config import AggressionLevel, DriverParams
from simulator.drivers import drive_one, drive_params
from simulator.lanes import LaneGeometry
from simulator.state import (
    REASON_CURVE,
    REASON_FOLLOW,
    REASON_LANE_END,
    REASON_RED,
    REASON_TEXT,
    REASON_YELLOW,
    REASON_YIELD,
    Actors,
    DriverState,
)

_SPEC_FIELDS = (
    "wheelbase_m",
    "max_accel_mps2",
    "comfort_brake_mps2",
    "max_brake_mps2",
    "max_steer_rad",
)


class AutopilotPolicy:
    """CARLA-autopilot analogue: IDM + lights + junction yielding + route lane changes."""

    name = "autopilot"

    def __init__(self, driver: DriverParams | None = None) -> None:
        self.driver = driver or DriverParams()
        self._geometry: LaneGeometry | None = None
        self._road_map = None
        self._state: DriverState | None = None

    def reset(self, obs: Observation) -> None:
        if self._geometry is None or self._road_map is not obs.road_map:
            self._geometry = LaneGeometry.of(obs.road_map)
            self._road_map = obs.road_map
        self._params = drive_params(
            self.driver, AggressionLevel.named("no"), obs.dt_s, random_lane_changes=False
        )
        n = obs.states.n
        self._state = DriverState.empty(n)
        self._u = np.ones((n, 4))  # no aggression: every draw says "obey"
        self._flags = np.zeros(n, np.uint32)  # the kernel writes the ego's flags: a scratch copy
        self._specs = None
        self._kinds = b""
        self._spec = np.zeros((6, n))

    def _spec_rows(self, obs: Observation) -> np.ndarray:
        """(6, N) wheelbase, max accel, comfort brake, max brake, max steer, speed factor (1) of
        every actor from its kind, the `Actors` rows of the same names; rebuilt only when the
        kinds or the specs change."""
        kinds_now = obs.states.kind.tobytes()
        if obs.vehicle_specs is not self._specs or kinds_now != self._kinds:
            specs = obs.vehicle_specs
            kinds = sorted(int(k) for k in specs)
            table = np.array([[specs[str(k)][f] for f in _SPEC_FIELDS] for k in kinds])
            lut = np.zeros(max(kinds) + 1, dtype=np.int64)
            lut[kinds] = np.arange(len(kinds))
            p = table[lut[np.clip(obs.states.kind.astype(np.int64), 0, max(kinds))]]
            self._spec = np.ascontiguousarray(np.vstack([p.T, np.ones((1, p.shape[0]))]))
            self._specs, self._kinds = specs, kinds_now
        return self._spec

    def decide(self, obs: Observation) -> Decision:
        if self._state is None or self._state.dest_lane.shape[0] != obs.states.n:
            self.reset(obs)
        state = self._state
        st = obs.states
        e = obs.ego_index
        if obs.route_lanes.size:
            state.dest_lane[e] = int(obs.route_lanes[-1])
        state.dest_s[e] = float(obs.destination[1])
        flags = self._flags
        np.copyto(flags, st.flags, casting="unsafe")
        f64, i32 = np.float64, np.int32
        spec = self._spec_rows(obs)
        actors = Actors(
            _c(st.x, f64),
            _c(st.y, f64),
            _c(st.yaw, f64),
            _c(st.speed, f64),
            _c(st.accel, f64),
            _c(st.steer, f64),
            _c(st.length, f64),
            _c(st.width, f64),
            *spec,
            _c(st.lane, i32),
            _c(obs.lane_s_m, f64),
            _c(obs.lane_offset_m, f64),
            _c(obs.next_connector, i32),
            _c(obs.previous_lane, i32),
            flags,
        )
        a, steer, reason, row, dist = drive_one(
            e, self._u, self._params, self._geometry.kernel, actors, state.memory,
            obs.lights.state,
        )
        a, steer, reason, row, dist = float(a), float(steer), int(reason), int(row), float(dist)
        actor = int(st.id[row]) if row >= 0 else -1
        return Decision(
            step=obs.step,
            policy=self.name,
            nominal_accel_mps2=a,
            nominal_steer_rad=steer,
            accel_mps2=a,
            steer_rad=steer,
            binding_actor=actor,
            rationale=_rationale(obs, reason, row, dist),
            terms={"reason_code": float(reason), "binding_distance_m": dist},
        )


def _c(a: np.ndarray, dtype) -> np.ndarray:
    """`a` itself when it already is a contiguous array of `dtype`, else a converted copy."""
    return np.ascontiguousarray(a, dtype=dtype)


def _rationale(obs: Observation, reason: int, row: int, dist: float) -> str:
    who = ""
    if row >= 0:
        kind = int(obs.states.kind[row])
        name = ActorKind(kind).name.lower() if kind in ActorKind._value2member_map_ else "actor"
        who = f"{name} #{int(obs.states.id[row])}"
    if reason == REASON_FOLLOW:
        return f"IDM: following {who} at {dist:.1f} m"
    if reason == REASON_RED:
        return f"stopping for red at stop line, {dist:.1f} m"
    if reason == REASON_YELLOW:
        return f"stopping for yellow at stop line, {dist:.1f} m"
    if reason == REASON_YIELD:
        return f"yielding to {who} in the junction, {dist:.1f} m to wait point"
    if reason == REASON_LANE_END:
        return f"waiting for a gap to change lanes, {dist:.1f} m to lane end"
    if reason == REASON_CURVE:
        return "IDM: slowing for a curve ahead"
    return f"IDM: {REASON_TEXT[reason] if 0 <= reason < len(REASON_TEXT) else 'cruise'}"
