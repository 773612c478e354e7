"""Policy `none`: drive the route at the lane speed limit, ignoring everyone and every light.

Longitudinal: proportional speed tracking to the current lane's speed limit. Lateral: pure
pursuit of a point on the route's centre line.

The per-step work is scalar, so it runs on Python floats from tables built once per road map
(`RouteFollower`); its centre-line point is the same, operation for operation, as
`RoadMap.pose_at` (tested to the bit).
"""

from __future__ import annotations

import math
from bisect import bisect_right

import numpy as np

from sffaudit.log import Decision, RoadMap
from sffaudit.policies.base import Observation

_cos, _sin, _arctan, _arctan2, _hypot = np.cos, np.sin, np.arctan, np.arctan2, np.hypot
_PI = float(np.pi)


class RouteFollower:
    """Route look-ahead and pure pursuit for one `RoadMap`, on tables built once from it."""

    def __init__(self, road_map: RoadMap) -> None:
        rm = road_map
        self.road_map = rm
        self._length = rm.lane_length_m.tolist()
        self._speed_limit = rm.speed_limit_mps.tolist()
        succ, ss = rm.succ.tolist(), rm.succ_start.tolist()
        self._succ = [succ[ss[k] : ss[k + 1]] for k in range(rm.n_lanes)]
        # Per lane: the monotone arc length `RoadMap.pose_at` searches (each lane's s plus a
        # base), s, x and y of its vertices, as short lists (few cache lines per query).
        counts = np.diff(rm.lane_start)
        lane_of_vertex = np.repeat(np.arange(rm.n_lanes), counts)
        bases = np.concatenate([[0.0], np.cumsum(rm.lane_length_m + 1.0)])[:-1]
        s_global = rm.s + bases[lane_of_vertex]
        cut = rm.lane_start.tolist()

        def per_lane(a: np.ndarray) -> list[list[float]]:
            flat = a.tolist()
            return [flat[cut[k] : cut[k + 1]] for k in range(rm.n_lanes)]

        self._sg = per_lane(s_global)
        self._s = per_lane(rm.s)
        self._x = per_lane(rm.points[:, 0])
        self._y = per_lane(rm.points[:, 1])

    def speed_limit(self, lane: int) -> float:
        return self._speed_limit[lane]

    def point_at(self, lane: int, s_m: float) -> tuple[float, float]:
        """Centre-line point [m] at arc length s_m of lane (clipped), as `RoadMap.pose_at`."""
        sg = self._sg[lane]
        n = len(sg)
        if n < 2:  # a one-point lane: leave the corner case to the map itself
            x, y, _ = self.road_map.pose_at(np.array([lane]), np.array([s_m]))
            return float(x[0]), float(y[0])
        s_m = min(max(float(s_m), 0.0), self._length[lane])
        g = sg[0] + s_m
        # = clip(searchsorted(s_global, g, "right") - 1, lo, hi - 1) on the monotone array
        i = bisect_right(sg, g, 1, n - 1) - 1
        xs, ys = self._x[lane], self._y[lane]
        x0, y0 = xs[i], ys[i]
        dx, dy = xs[i + 1] - x0, ys[i + 1] - y0
        seg_len = max(math.sqrt(dx * dx + dy * dy), 1e-12)
        f = (s_m - self._s[lane][i]) / seg_len
        return x0 + dx * f, y0 + dy * f

    def lookahead(
        self, obs: Observation, lane: int, s_m: float, lookahead_m: float
    ) -> tuple[float, float]:
        """Point on the route centre line `lookahead_m` [m] ahead of arc length s_m [m] of
        `lane`. Lane-change steps of the route (to a left/right neighbour) are skipped: the
        point stays on the current lane's continuation."""
        s = s_m + lookahead_m
        length = self._length
        if s > length[lane]:
            lanes = obs.route_lanes.tolist()
            k = 0
            while s > length[lane]:
                nxt = -1
                succ = self._succ[lane]
                for cand in lanes[k + 1 :]:
                    k += 1
                    if cand in succ:
                        nxt = cand
                        break
                if nxt < 0:
                    if not succ:
                        break
                    nxt = succ[0]
                s -= length[lane]
                lane = nxt
        return self.point_at(lane, s)

    def steer(
        self,
        obs: Observation,
        e: int,
        lane: int,
        v: float,
        wb: float,
        max_steer,
        gain_s: float,
        min_m: float,
    ) -> float:
        """Front-wheel angle [rad] for row e on `lane` at speed v [m/s] (wheelbase wb [m],
        limit max_steer [rad]) pursuing the route point gain_s * v + min_m [m] ahead (rear-axle
        geometry)."""
        st = obs.states
        ld = gain_s * v + min_m
        tx, ty = self.lookahead(obs, lane, float(obs.lane_s_m[e]), ld)
        yaw = float(st.yaw[e])
        # numpy's transcendental functions, not math's (they need not agree to the last bit
        # on every machine); the arithmetic between them on Python floats is the same IEEE
        # arithmetic numpy's scalars do (`%` too: both are fmod with the sign fixed up).
        rx = float(st.x[e]) - 0.5 * wb * float(_cos(yaw))
        ry = float(st.y[e]) - 0.5 * wb * float(_sin(yaw))
        alpha = float(_arctan2(ty - ry, tx - rx)) - yaw
        alpha = (alpha + _PI) % (2 * _PI) - _PI
        dist = max(float(_hypot(tx - rx, ty - ry)), 1.0)
        steer = float(_arctan(2.0 * wb * float(_sin(alpha)) / dist))
        return float(min(max(steer, -max_steer), max_steer))


class NonePolicy:
    """Route following at the speed limit with no regard for others (the paper's `none`)."""

    name = "none"

    def __init__(self, speed_gain_per_s: float = 1.0) -> None:
        self.speed_gain_per_s = float(speed_gain_per_s)
        self._follower: RouteFollower | None = None
        self._specs = None
        self._limits: dict[int, tuple[float, float, float, float]] = {}
        self._rationale: dict[float, str] = {}

    def reset(self, obs: Observation) -> None:
        self._route_follower(obs)

    def _route_follower(self, obs: Observation) -> RouteFollower:
        if self._follower is None or self._follower.road_map is not obs.road_map:
            self._follower = RouteFollower(obs.road_map)
        return self._follower

    def _limits_of(self, obs: Observation, kind: int) -> tuple[float, float, float, float]:
        """(max brake, max accel, wheelbase, max steer) of a vehicle kind, from the specs."""
        if obs.vehicle_specs is not self._specs:
            self._specs, self._limits = obs.vehicle_specs, {}
        lim = self._limits.get(kind)
        if lim is None:
            spec = obs.spec(kind)
            lim = (
                spec.max_brake_mps2,
                spec.max_accel_mps2,
                float(spec.wheelbase_m),
                spec.max_steer_rad,
            )
            self._limits[kind] = lim
        return lim

    def decide(self, obs: Observation) -> Decision:
        follower = self._route_follower(obs)
        e = obs.ego_index
        st = obs.states
        brake, accel, wheelbase, max_steer = self._limits_of(obs, int(st.kind[e]))
        lane = int(st.lane[e])
        v = float(st.speed[e])
        v_lim = follower.speed_limit(lane)
        a = self.speed_gain_per_s * (v_lim - v)
        a = float(min(max(a, -brake), accel))
        steer = follower.steer(obs, e, lane, v, wheelbase, max_steer, 0.8, 5.0)
        rationale = self._rationale.get(v_lim)
        if rationale is None:
            rationale = f"none: tracking the speed limit {v_lim:.1f} m/s, ignoring others"
            self._rationale[v_lim] = rationale
        return Decision(
            step=obs.step,
            policy=self.name,
            nominal_accel_mps2=a,
            nominal_steer_rad=steer,
            accel_mps2=a,
            steer_rad=steer,
            rationale=rationale,
            terms={"speed_limit_mps": v_lim},
        )
