"""The `none` and `autopilot` policies as they were before their fast paths, kept as the
reference the fast paths must equal bit for bit (copied verbatim, only renamed). The legacy
autopilot runs the legacy driver kernel of `tests/simulator/_legacy_world.py`."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from sffaudit.log import ActorKind, Decision
from sffaudit.policies.base import Observation
from simulator.config import AggressionLevel, DriverParams
from simulator.drivers import param_vector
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

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "simulator"))
from _legacy_world import legacy_drive as drive  # noqa: E402


def route_lookahead_point(obs: Observation, lookahead_m: float) -> tuple[float, float]:
    """Point on the ego's route centre line `lookahead_m` ahead of its arc length [m].

    Lane-change steps of the route (to a left/right neighbour) are skipped: the point stays
    on the current lane's continuation."""
    rm, e = obs.road_map, obs.ego_index
    lanes = obs.route_lanes
    lane = int(obs.states.lane[e])
    s = float(obs.lane_s_m[e]) + lookahead_m
    k = 0
    while s > rm.lane_length_m[lane]:
        nxt = -1
        succ = rm.successors(lane)
        for cand in lanes[k + 1 :]:
            k += 1
            if cand in succ:
                nxt = int(cand)
                break
        if nxt < 0:
            if succ.size == 0:
                break
            nxt = int(succ[0])
        s -= rm.lane_length_m[lane]
        lane = nxt
    x, y, _ = rm.pose_at(np.array([lane]), np.array([s]))
    return float(x[0]), float(y[0])


def pure_pursuit_steer(obs: Observation, gain_s: float = 0.8, min_m: float = 5.0) -> float:
    """Front-wheel angle [rad] that pursues the route lookahead point (rear-axle geometry)."""
    e = obs.ego_index
    st = obs.states
    spec = obs.vehicle_specs[str(int(st.kind[e]))]
    wb = float(spec["wheelbase_m"])
    v = float(st.speed[e])
    ld = gain_s * v + min_m
    tx, ty = route_lookahead_point(obs, ld)
    yaw = float(st.yaw[e])
    rx, ry = float(st.x[e]) - 0.5 * wb * np.cos(yaw), float(st.y[e]) - 0.5 * wb * np.sin(yaw)
    alpha = np.arctan2(ty - ry, tx - rx) - yaw
    alpha = (alpha + np.pi) % (2 * np.pi) - np.pi
    dist = max(float(np.hypot(tx - rx, ty - ry)), 1.0)
    steer = float(np.arctan(2.0 * wb * np.sin(alpha) / dist))
    return float(np.clip(steer, -spec["max_steer_rad"], spec["max_steer_rad"]))


class LegacyNonePolicy:
    """Route following at the speed limit with no regard for others (the paper's `none`)."""

    name = "none"

    def __init__(self, speed_gain_per_s: float = 1.0) -> None:
        self.speed_gain_per_s = float(speed_gain_per_s)

    def reset(self, obs: Observation) -> None:
        return None

    def decide(self, obs: Observation) -> Decision:
        e = obs.ego_index
        st = obs.states
        spec = obs.vehicle_specs[str(int(st.kind[e]))]
        v_lim = float(obs.road_map.speed_limit_mps[int(st.lane[e])])
        a = self.speed_gain_per_s * (v_lim - float(st.speed[e]))
        a = float(np.clip(a, -spec["max_brake_mps2"], spec["max_accel_mps2"]))
        steer = pure_pursuit_steer(obs)
        return Decision(
            step=obs.step,
            policy=self.name,
            nominal_accel_mps2=a,
            nominal_steer_rad=steer,
            accel_mps2=a,
            steer_rad=steer,
            rationale=f"none: tracking the speed limit {v_lim:.1f} m/s, ignoring others",
            terms={"speed_limit_mps": v_lim},
        )


class LegacyAutopilotPolicy:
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
        self._params = param_vector(
            self.driver, AggressionLevel.named("no"), obs.dt_s, random_lane_changes=False
        )
        self._state = DriverState.empty(obs.states.n)

    def _scene(self, obs: Observation) -> Scene:
        st = obs.states
        specs = obs.vehicle_specs
        kinds = sorted(int(k) for k in specs)
        table = np.array(
            [
                [
                    specs[str(k)][f]
                    for f in (
                        "wheelbase_m",
                        "max_accel_mps2",
                        "comfort_brake_mps2",
                        "max_brake_mps2",
                        "max_steer_rad",
                    )
                ]
                for k in kinds
            ]
        )
        lut = np.zeros(max(kinds) + 1, dtype=np.int64)
        lut[kinds] = np.arange(len(kinds))
        p = table[lut[np.clip(st.kind.astype(np.int64), 0, max(kinds))]]
        return Scene(
            self._geometry,
            st.x,
            st.y,
            st.yaw,
            st.speed,
            st.length,
            st.width,
            np.ascontiguousarray(p[:, 0]),
            np.ascontiguousarray(p[:, 1]),
            np.ascontiguousarray(p[:, 2]),
            np.ascontiguousarray(p[:, 3]),
            np.ascontiguousarray(p[:, 4]),
            np.ones(st.n),
            st.lane.astype(np.int32),
            obs.lane_s_m.astype(np.float64),
            obs.lane_offset_m.astype(np.float64),
            obs.next_connector.astype(np.int32),
            obs.previous_lane.astype(np.int32),
            st.flags.copy(),
            obs.lights.state,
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
            step=obs.step,
            policy=self.name,
            nominal_accel_mps2=a,
            nominal_steer_rad=steer,
            accel_mps2=a,
            steer_rad=steer,
            binding_actor=actor,
            rationale=_legacy_rationale(obs, reason, row, dist),
            terms={"reason_code": float(reason), "binding_distance_m": dist},
        )


def _legacy_rationale(obs: Observation, reason: int, row: int, dist: float) -> str:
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
