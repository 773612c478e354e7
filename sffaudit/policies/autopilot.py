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
from simulator.drivers import drive, param_vector
from simulator.state import (
    REASON_CURVE,
    REASON_FOLLOW,
    REASON_LANE_END,
    REASON_RED,
    REASON_TEXT,
    REASON_YELLOW,
    REASON_YIELD,
    DriverState,
    Scene,
)
from simulator.town import LaneGeometry


class AutopilotPolicy:
    """CARLA-autopilot analogue: IDM + lights + junction yielding + route lane changes."""

    name = "autopilot"

    def __init__(self, driver: DriverParams | None = None) -> None:
        self.driver = driver or DriverParams()
        self._geometry: LaneGeometry | None = None
        self._map_id = -1
        self._state: DriverState | None = None

    def reset(self, obs: Observation) -> None:
        if self._geometry is None or self._map_id != id(obs.road_map):
            self._geometry = LaneGeometry.from_road_map(obs.road_map)
            self._map_id = id(obs.road_map)
        self._params = param_vector(self.driver, AggressionLevel.named("no"), obs.dt_s,
                                    random_lane_changes=False)
        self._state = DriverState.empty(obs.states.n)

    def _scene(self, obs: Observation) -> Scene:
        st = obs.states
        specs = obs.vehicle_specs
        kinds = sorted(int(k) for k in specs)
        table = np.array([[specs[str(k)][f] for f in (
            "wheelbase_m", "max_accel_mps2", "comfort_brake_mps2", "max_brake_mps2",
            "max_steer_rad")] for k in kinds])
        lut = np.zeros(max(kinds) + 1, dtype=np.int64)
        lut[kinds] = np.arange(len(kinds))
        p = table[lut[np.clip(st.kind.astype(np.int64), 0, max(kinds))]]
        return Scene(
            self._geometry, st.x, st.y, st.yaw, st.speed, st.length, st.width,
            np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]),
            np.ascontiguousarray(p[:, 2]), np.ascontiguousarray(p[:, 3]),
            np.ascontiguousarray(p[:, 4]), np.ones(st.n), st.lane.astype(np.int32),
            obs.lane_s_m.astype(np.float64), obs.lane_offset_m.astype(np.float64),
            obs.next_connector.astype(np.int32), obs.previous_lane.astype(np.int32),
            st.flags.copy(), obs.lights.state,
        )

    def decide(self, obs: Observation) -> Decision:
        if self._state is None or self._state.dest_lane.shape[0] != obs.states.n:
            self.reset(obs)
        state = self._state
        e = obs.ego_index
        if obs.route_lanes.size:
            state.dest_lane[e] = int(obs.route_lanes[-1])
        state.dest_s[e] = float(obs.destination[1])
        u = np.ones((obs.states.n, 4))
        out = drive(self._scene(obs), np.array([e], dtype=np.int64), state, self._params, u)
        a, steer = float(out.accel[0]), float(out.steer[0])
        reason, row = int(out.reason[0]), int(out.binding_row[0])
        dist = float(out.binding_dist_m[0])
        actor = int(obs.states.id[row]) if row >= 0 else -1
        return Decision(
            step=obs.step, policy=self.name, nominal_accel_mps2=a, nominal_steer_rad=steer,
            accel_mps2=a, steer_rad=steer, binding_actor=actor,
            rationale=_rationale(obs, reason, row, dist),
            terms={"reason_code": float(reason), "binding_distance_m": dist},
        )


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
