"""The `rss` policy: the autopilot drives, an RSS restrictor overrides it when RSS says
dangerous (the dichotomous add-on architecture of the paper and of CARLA's RssRestrictor).

Restrictor semantics (ad-rss-lib's proper response): when the longitudinal acceleration range
[lon_min, lon_max] has a negative maximum, the ego's acceleration is clipped into that range: it
brakes at least at the range's maximum (-brake_min, or -brake_min_correct), harder only when the
nominal control already brakes harder, never beyond its minimum (-brake_max). CARLA's
`RssRestrictor` brakes at the minimum (-brake_max) instead; in queues and at junctions that
turned every brief dangerous step into a -8 m/s^2 spike (a hard brake every 3-4 steps while the
ego crept up to the safe distance), which RSS does not require. Otherwise the longitudinal
control passes through, except that after a braking step the brake is released at a bounded
jerk (`release_jerk_mps3`, the release of a production RSS controller): on a safe step the
acceleration is min(nominal, previous + jerk * dt) while that cap is negative, then the nominal
again; so it never accelerates while the situation is dangerous, and never brakes harder than
the nominal control or the release asks.
Laterally, when a side's maximum is negative and the ego drifts towards that side, it
countersteers against the drift. Every step the decision records nominal vs final control, the
binding (most critical dangerous) actor, the RSS numbers and the lanes of the ego frame the
check used (`frame_lane_0..`: the audit's replay needs the route, which a log does not show
beyond where the ego drove).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sffaudit.log import ActorKind, Decision
from sffaudit.rss.check import RssChecker, binding_rows
from sffaudit.rss.constellation import NOT_RELEVANT, TYPE_NAMES
from sffaudit.rss.dynamics import (
    RssDynamics,
    ego_vehicle_dynamics,
    other_vehicle_dynamics,
    standing_dynamics_matrix,
)
from sffaudit.rss.frames import WorldCache
from sffaudit.rss.result import RssResult
from sffaudit.rss.world import build_constellations, resolve_ego_lane

COUNTERSTEER_RAD_PER_MPS = 0.05  # steer correction per m/s of lateral drift
MAX_COUNTERSTEER_RAD = 0.1
RELEASE_JERK_MPS3 = 4.0  # brake release rate after a braking step (nuPlan's bound: 4.13)
FRAME_LANE_TERM = "frame_lane_"  # decision terms frame_lane_0.. (lane ids, 0 = the ego's)


class RssPolicy:
    """Autopilot + RSS restrictor. `autopilot`: a Policy (default `AutopilotPolicy()`);
    `dynamics`: the ego's RssDynamics; `other_dynamics`: the assumed dynamics of the others;
    `release_jerk_mps3` [m/s^3] > 0: how fast the brake is released once safe (inf: at once)."""

    name = "rss"

    def __init__(
        self,
        autopilot: Any = None,
        dynamics: RssDynamics | None = None,
        other_dynamics: RssDynamics | None = None,
        release_jerk_mps3: float = RELEASE_JERK_MPS3,
    ) -> None:
        if autopilot is None:
            from sffaudit.policies.autopilot import AutopilotPolicy

            autopilot = AutopilotPolicy()
        self.autopilot = autopilot
        self.dynamics = dynamics or ego_vehicle_dynamics()
        self.other_dynamics = other_dynamics or other_vehicle_dynamics()
        self._checker = RssChecker(self.dynamics, self.other_dynamics)
        if not release_jerk_mps3 > 0.0:
            raise ValueError(f"release_jerk_mps3 must be > 0, got {release_jerk_mps3}.")
        self.release_jerk_mps3 = float(release_jerk_mps3)
        self.params = {"release_jerk_mps3": self.release_jerk_mps3}
        self._cache: WorldCache | None = None
        self._released_from_mps2 = math.inf  # last braking or releasing accel; inf: none

    def reset(self, obs: Any) -> None:
        self.autopilot.reset(obs)
        self._checker.reset()
        self._released_from_mps2 = math.inf

    def decide(self, obs: Any) -> Decision:
        nominal = self.autopilot.decide(obs)
        cache = self._world_cache(obs)
        res, dist_m = rss_step(self._checker, cache, obs)
        release_cap = self._released_from_mps2 + self.release_jerk_mps3 * float(obs.dt_s)
        d = restrict(nominal, res, obs, dist_m, release_cap, frame_lanes(cache, obs))
        # a braking step, or a brake release still under way, caps the next step's
        # acceleration; the release ends at 0 (the throttle is the autopilot's)
        held = d.accel_mps2 < min(nominal.accel_mps2, 0.0)
        self._released_from_mps2 = d.accel_mps2 if held else math.inf
        return d

    def _world_cache(self, obs: Any) -> WorldCache:
        if self._cache is None or self._cache.road_map is not obs.road_map:
            self._cache = WorldCache.of(obs.road_map)
        return self._cache


def rss_step(checker: RssChecker, cache: WorldCache, obs: Any) -> tuple[RssResult, np.ndarray]:
    """World model + check of one observation: the relevant objects' RssResult and their
    centre distances to the ego [m] (the same construction the audit's replay batches)."""
    cons = build_constellations(
        obs.states,
        obs.ego_index,
        obs.road_map,
        obs.route_lanes,
        obs.lights,
        cache=cache,
        only_near=True,
        previous_lanes=obs.previous_lane,
    )
    cons = cons.take(cons.type != NOT_RELEVANT)
    st, e = obs.states, obs.ego_index
    o = cons.object_index
    other = standing_dynamics_matrix(checker.other_dyn, st.speed[o])
    res = checker.check(cons, int(obs.step), other)
    return res, np.hypot(st.x[o] - st.x[e], st.y[o] - st.y[e])


def frame_lanes(cache: WorldCache, obs: Any) -> tuple[int, ...]:
    """The lanes of the ego frame `rss_step` checked `obs` in (the ego's lane first)."""
    st, e = obs.states, obs.ego_index
    lane = resolve_ego_lane(
        obs.road_map, int(st.lane[e]), float(st.x[e]), float(st.y[e]), float(st.yaw[e])
    )
    route = tuple(np.asarray(obs.route_lanes).tolist())
    return cache.frames[cache.frame_id(lane, route)].lanes


def restrict(
    nominal: Decision,
    res: RssResult,
    obs: Any,
    dist_m: np.ndarray,
    release_cap_mps2: float = math.inf,
    frame: tuple[int, ...] = (),
) -> Decision:
    """Apply the RSS proper response to the nominal decision (see the module docstring).

    Dangerous longitudinally (lon_max < 0): accel = clip(nominal, lon_min, lon_max). Safe:
    accel = min(nominal, release_cap_mps2) [m/s^2] while the cap is negative (the jerk-limited
    brake release; inf or >= 0: none).
    The decision's `binding_actor` is the most critical dangerous object, else the closest
    relevant one (`check.binding_rows`); its RSS numbers go into `terms`, with the `frame`
    lanes as terms frame_lane_0.."""
    r = res.response
    accel, steer = nominal.accel_mps2, nominal.steer_rad
    lat_speed_left = 0.0
    row = int(
        binding_rows(
            np.zeros(res.n, np.int64),
            1,
            res.dangerous,
            res.lon_current_m,
            res.lon_safe_m,
            dist_m,
            res.object_id,
        )[0]
    )
    parts = []
    if r.lon_max_mps2 < 0.0:
        accel = min(max(accel, r.lon_min_mps2), r.lon_max_mps2)
        parts.append(f"braking at {accel:.1f} m/s2")
    elif release_cap_mps2 < 0.0 and accel > release_cap_mps2:
        accel = release_cap_mps2
        parts.append(f"releasing the brake at {accel:.1f} m/s2")
    if len(obs.lane_offset_m) > obs.ego_index:  # lateral drift from the lane localisation, if known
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
    terms.update({f"{FRAME_LANE_TERM}{i}": float(lane) for i, lane in enumerate(frame)})
    binding = -1
    margin = 0.0
    if row >= 0:
        margin = res.lon_current_m[row] - res.lon_safe_m[row]
        binding = int(res.object_id[row])
        terms.update(
            lon_safe_m=float(res.lon_safe_m[row]),
            lon_current_m=float(res.lon_current_m[row]),
            lat_safe_m=float(res.lat_safe_m_of(row)),
            lat_current_m=float(res.lat_current_m_of(row)),
            binding_dangerous=float(bool(res.dangerous[row])),
        )
        kind = _kind_name(int(obs.states.kind[obs.states.index_of(binding)]))
        what = ", ".join(parts) if parts else "no override needed yet"
        if res.dangerous[row]:
            rationale = (
                f"RSS: {what}, {kind} #{binding} at {res.lon_current_m[row]:.1f} m < safe "
                f"{res.lon_safe_m[row]:.1f} m ({res.rule(row)}; "
                f"{TYPE_NAMES[int(res.type[row])]})"
            )
        else:
            what = ", ".join(parts) if parts else "autopilot control passed through"
            rationale = (
                f"RSS: safe, {what}; closest {kind} #{binding} at "
                f"{res.lon_current_m[row]:.1f} m, safe {res.lon_safe_m[row]:.1f} m "
                f"({res.rule(row)})"
            )
    else:
        rationale = "RSS: safe, " + (", ".join(parts) or "autopilot control passed through")
    return Decision(
        step=nominal.step,
        policy="rss",
        nominal_accel_mps2=nominal.accel_mps2,
        nominal_steer_rad=nominal.steer_rad,
        accel_mps2=float(accel),
        steer_rad=float(steer),
        binding_actor=binding,
        margin=float(margin),
        rationale=rationale,
        terms=terms,
    )


_KIND_NAMES = {int(k): k.name.lower().replace("_", " ") for k in ActorKind}


def _kind_name(kind: int) -> str:
    """'sedan', 'fire engine', ... of an ActorKind value."""
    name = _KIND_NAMES.get(kind)
    return name if name is not None else ActorKind(kind).name  # raises for unknown kinds


def _lateral_drift(obs: Any) -> float:
    """The ego's lateral speed towards the left of its lane [m/s], from its yaw relative to the
    lane heading at its localisation (the heading of the lane segment holding lane_s_m)."""
    ego = obs.ego_index
    lane = int(obs.states.lane[ego])
    if lane < 0:
        return 0.0
    rm = obs.road_map
    lo, hi = int(rm.lane_start[lane]), int(rm.lane_start[lane + 1])
    i = lo + int(np.searchsorted(rm.s[lo:hi], obs.lane_s_m[ego], side="right")) - 1
    i = min(max(i, lo), hi - 2)
    (x0, y0), (x1, y1) = rm.points[i].tolist(), rm.points[i + 1].tolist()
    rel = float(obs.states.yaw[ego]) - math.atan2(y1 - y0, x1 - x0)
    return float(obs.states.speed[ego]) * math.sin((rel + math.pi) % (2 * math.pi) - math.pi)
