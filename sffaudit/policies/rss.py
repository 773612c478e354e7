"""The `rss` policy: the autopilot drives, an RSS restrictor overrides it when RSS says
dangerous (the dichotomous add-on architecture of the paper and of CARLA's RssRestrictor).

Restrictor semantics (CARLA `RssRestrictor`): when the longitudinal acceleration range's
maximum is negative the throttle is cut and the ego brakes at the range's minimum (-brake_max);
otherwise the longitudinal control passes through (it never limits throttle). Laterally, when a
side's maximum is negative and the ego drifts towards that side, it countersteers against the
drift. Every step the decision records nominal vs final control, the binding (most critical
dangerous) actor and the RSS numbers.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sffaudit.log import ActorKind, Decision
from sffaudit.rss.check import RssChecker, RssResult
from sffaudit.rss.constellation import TYPE_NAMES
from sffaudit.rss.dynamics import (
    RssDynamics,
    ego_vehicle_dynamics,
    other_vehicle_dynamics,
    standing_other_dynamics,
)
from sffaudit.rss.world import build_constellations

COUNTERSTEER_RAD_PER_MPS = 0.05  # steer correction per m/s of lateral drift
MAX_COUNTERSTEER_RAD = 0.1


class RssPolicy:
    """Autopilot + RSS restrictor. `autopilot`: a Policy (default `AutopilotPolicy()`);
    `dynamics`: the ego's RssDynamics; `other_dynamics`: the assumed dynamics of the others."""

    name = "rss"

    def __init__(
        self,
        autopilot: Any = None,
        dynamics: RssDynamics | None = None,
        other_dynamics: RssDynamics | None = None,
    ) -> None:
        if autopilot is None:
            from sffaudit.policies.autopilot import AutopilotPolicy

            autopilot = AutopilotPolicy()
        self.autopilot = autopilot
        self.dynamics = dynamics or ego_vehicle_dynamics()
        self.other_dynamics = other_dynamics or other_vehicle_dynamics()
        self._checker = RssChecker(self.dynamics, self.other_dynamics)

    def reset(self, obs: Any) -> None:
        self.autopilot.reset(obs)
        self._checker.reset()

    def decide(self, obs: Any) -> Decision:
        nominal = self.autopilot.decide(obs)
        cons = build_constellations(
            obs.states, obs.ego_index, obs.road_map, obs.route_lanes, obs.lights
        )
        other = standing_other_dynamics(self.other_dynamics, obs.states.speed[cons.object_index])
        res = self._checker.check(cons, int(obs.step), other)
        return restrict(nominal, res, obs, self.dynamics)


def _binding(res: RssResult) -> int:
    """Row of the most critical dangerous object (smallest lon gap minus safe gap), or -1."""
    if not res.dangerous.any():
        return -1
    margin = np.where(res.dangerous, res.lon_current_m - res.lon_safe_m, np.inf)
    return int(np.argmin(margin))


def restrict(nominal: Decision, res: RssResult, obs: Any, dyn: RssDynamics) -> Decision:
    """Apply the RSS proper response to the nominal decision (CARLA RssRestrictor semantics)."""
    r = res.response
    accel, steer = nominal.accel_mps2, nominal.steer_rad
    ego = obs.ego_index
    lat_speed_left = 0.0
    row = _binding(res)
    parts = []
    if r.lon_max_mps2 < 0.0:
        accel = r.lon_min_mps2
        parts.append(f"braking at {accel:.1f} m/s2")
    if len(obs.lane_offset_m) > ego:  # lateral drift from the lane localisation, if known
        lat_speed_left = _lateral_drift(obs)
    if r.lat_left_max_mps2 < 0.0 and lat_speed_left > 0.0:
        steer -= min(MAX_COUNTERSTEER_RAD, COUNTERSTEER_RAD_PER_MPS * lat_speed_left)
        parts.append("countersteering right")
    if r.lat_right_max_mps2 < 0.0 and lat_speed_left < 0.0:
        steer += min(MAX_COUNTERSTEER_RAD, -COUNTERSTEER_RAD_PER_MPS * lat_speed_left)
        parts.append("countersteering left")
    terms: dict[str, float] = {
        "accel_min": r.lon_min_mps2,
        "accel_max": r.lon_max_mps2,
        "lat_left_max": r.lat_left_max_mps2,
        "lat_right_max": r.lat_right_max_mps2,
        "n_dangerous": float(len(r.dangerous_ids)),
    }
    binding = -1
    if row >= 0:
        binding = int(res.object_id[row])
        terms.update(
            lon_safe_m=float(res.lon_safe_m[row]),
            lon_current_m=float(res.lon_current_m[row]),
            lat_safe_m=float(res.lat_safe_m[row]),
            lat_current_m=float(res.lat_current_m[row]),
        )
        idx = obs.states.index_of(binding)
        kind = ActorKind(int(obs.states.kind[idx])).name.lower().replace("_", " ")
        what = ", ".join(parts) if parts else "no override needed yet"
        rationale = (
            f"RSS: {what}, {kind} #{binding} at {res.lon_current_m[row]:.1f} m < safe "
            f"{res.lon_safe_m[row]:.1f} m ({res.rule(row)}; "
            f"{TYPE_NAMES[int(res.type[row])]})"
        )
    else:
        rationale = "RSS: safe, autopilot control passed through"
    return Decision(
        step=nominal.step,
        policy="rss",
        nominal_accel_mps2=nominal.accel_mps2,
        nominal_steer_rad=nominal.steer_rad,
        accel_mps2=float(accel),
        steer_rad=float(steer),
        binding_actor=binding,
        margin=float(terms.get("lon_current_m", 0.0) - terms.get("lon_safe_m", 0.0)),
        rationale=rationale,
        terms=terms,
    )


def _lateral_drift(obs: Any) -> float:
    """The ego's lateral speed towards the left of its lane [m/s], from its yaw relative to the
    lane heading at its localisation."""
    ego = obs.ego_index
    lane = int(obs.states.lane[ego])
    if lane < 0:
        return 0.0
    _, _, heading = obs.road_map.pose_at(np.array([lane]), np.array([obs.lane_s_m[ego]]))
    rel = float(obs.states.yaw[ego] - heading[0])
    return float(obs.states.speed[ego]) * float(np.sin((rel + np.pi) % (2 * np.pi) - np.pi))
