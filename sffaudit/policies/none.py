"""Policy `none`: drive the route at the lane speed limit, ignoring everyone and every light.

Longitudinal: proportional speed tracking to the current lane's speed limit. Lateral: pure
pursuit of a point on the route's centre line.
"""

from __future__ import annotations

import numpy as np

from sffaudit.log import Decision
from sffaudit.policies.base import Observation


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


class NonePolicy:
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
            step=obs.step, policy=self.name, nominal_accel_mps2=a, nominal_steer_rad=steer,
            accel_mps2=a, steer_rad=steer,
            rationale=f"none: tracking the speed limit {v_lim:.1f} m/s, ignoring others",
            terms={"speed_limit_mps": v_lim},
        )
