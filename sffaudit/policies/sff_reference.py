"""The numpy reference of the SFF policy's per-step rules: `SffReferencePolicy`.

`SffPolicy` (sff.py) runs the same rules as numba kernels (`sff_kernels`) and the potential
through `sffaudit.sff.ego_rho_for_rows`; this class keeps them as the readable numpy/Python
code they were written as, one method per rule, and must decide exactly as `SffPolicy` does:
tests/policies/test_sff_fast_rules.py drives both through the same runs and compares every
Decision field for equality. Change a rule here and in `sff_kernels` together.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from sffaudit.log import ActorStates, Decision, LightState
from sffaudit.policies.base import Observation
from sffaudit.policies.sff import (
    HOLD_REASONS,
    SffPolicy,
    _binding,
    _rationale,
    held_nominal,
)
from sffaudit.policies.sff_kernels import CROSS_FRONT_M, GAP_START_MPS
from sffaudit.policies.sff_lateral import lane_change_pose, pure_pursuit, pursuit_point
from sffaudit.policies.sff_nominal import can_stop_comfortably, nominal_accel, route_path
from sffaudit.policies.sff_select import Selection, candidate_grid, select
from sffaudit.sff import ego_rho_for_accels
from sffaudit.sff.profile import distance, stop_time


class SffReferencePolicy(SffPolicy):
    """`SffPolicy` with its per-step rules in numpy (same parameters, same decisions)."""

    def _rho_prev(self, ids: np.ndarray) -> np.ndarray:
        """(M,) the potential chosen on the previous step with each actor of `ids` (0 if none)."""
        out = np.zeros(ids.shape[0])
        if self._prev_ids.size:
            pos = np.searchsorted(self._prev_ids, ids)
            pos = np.minimum(pos, self._prev_ids.size - 1)
            found = self._prev_ids[pos] == ids
            out[found] = self._prev_rho[pos[found]]
        return out

    # ------------------------------------------------------------------ decide
    def decide(self, obs: Observation) -> Decision:
        if self._lanes is None or self._map_id != id(obs.road_map):
            self.reset(obs)
        rm, st_obs, e, tun = obs.road_map, obs.states, obs.ego_index, self.tuning
        self._lights = obs.lights
        spec = obs.vehicle_specs[str(int(st_obs.kind[e]))]
        v = float(st_obs.speed[e])
        lane = int(st_obs.lane[e])
        s_m = float(obs.lane_s_m[e])
        dest_lane = int(obs.destination[0])
        path = route_path(
            rm,
            self._toward,
            np.asarray(obs.route_lanes),
            lane,
            s_m,
            dest_lane,
            tun.lookahead_m,
            self.config.path_lanes,
        )
        st, src = self._with_ghosts(obs, path)
        nominal = self._nominal(obs, path, v, spec)
        a_nom = nominal.accel_mps2
        jerk_step = tun.jerk_mps3 * obs.dt_s
        if v < 0.05:  # at standstill a brake command is only a hold: release it at once
            self._prev_accel = max(self._prev_accel, 0.0)
        grid, i_nom = candidate_grid(
            a_nom,
            self._prev_accel,
            spec["max_brake_mps2"],
            spec["max_accel_mps2"],
            jerk_step,
            tun.n_coarse,
        )
        if tun.light_caps_accel and nominal.light >= 0:  # no escape past a red/yellow line
            grid = grid[: i_nom + 1]
        creep = self._blocked_s >= tun.creep_after_s and v < tun.creep_speed_mps
        accels = np.concatenate([grid, [float(st.accel[e])]])
        rows, sub = self._near(st, e, accels.max())
        rho_all = self._rho(st.take(rows), accels, obs.t_s, path.lanes)
        rho, rho_ref = rho_all[:-1, 1:], rho_all[-1, 1:]
        ids = st.id[rows[1:]]
        rho_prev = self._rho_prev(ids)
        escape = _escapable(st, e, rows[1:], tun.side_escape_mps, tun.cross_escape_sin)
        sel = select(
            grid,
            i_nom,
            rho,
            rho_ref,
            rho_prev,
            self._prev_accel,
            jerk_step,
            tun.decay,
            self.config.tol,
            behind=escape,
        )
        index, creeping = sel.index, False
        if creep and a_nom > 0 and grid[index] <= 0.0:
            index, creeping = self._creep_index(obs, st, rows, grid, rho, sel, path.lanes)
        a = float(grid[index])
        hit = rho[index] > 0.0
        order = np.argsort(ids[hit])
        self._prev_ids, self._prev_rho = ids[hit][order], rho[index][hit][order]
        steer = self._steer(obs, path, v, spec, a, st_obs, e, lane, s_m)
        self._update_blocked(obs, v, a_nom, a, sel, rows, st)
        self._prev_accel = a
        cut: dict[str, float] = {}
        row_b, rho_b = _binding(rows, src, rho[index], sel.binding, cut)
        return self._decision(
            obs, nominal, a, steer, index, i_nom, sel, rho, row_b, rho_b, path, sub, creeping, cut
        )

    # ------------------------------------------------------------------ pieces
    def _nominal(self, obs: Observation, path: Any, v: float, spec: Mapping[str, Any]) -> Any:
        """Nominal command, with the yellow-light decision taken once per approach."""
        rm, st, e = obs.road_map, obs.states, obs.ego_index
        stop_lane = next((int(q) for q in path.lanes if self._stop_s[q] >= 0), -1)
        if stop_lane != self._yellow_lane:
            self._yellow_lane, self._go_on_yellow = stop_lane, False
        if stop_lane >= 0 and not self._go_on_yellow:
            light = int(obs.lights.state[self._stop_signal[stop_lane]])
            k = int(np.flatnonzero(path.lanes == stop_lane)[0])
            d_line = float(path.start_m[k]) + self._stop_s[stop_lane] - 0.5 * float(st.length[e])
            if light == int(LightState.YELLOW) and d_line > -0.5:
                self._go_on_yellow = not can_stop_comfortably(
                    v, d_line - self.tuning.stop_gap_m, float(spec["comfort_brake_mps2"])
                )
        kw = {
            "v_mps": v,
            "length_m": float(st.length[e]),
            "max_accel_mps2": float(spec["max_accel_mps2"]),
            "comfort_brake_mps2": float(spec["comfort_brake_mps2"]),
            "max_brake_mps2": float(spec["max_brake_mps2"]),
            "go_on_yellow": self._go_on_yellow,
            "params": self.tuning.nominal(),
        }
        nom = nominal_accel(rm, path, self._stop_s, self._stop_signal, obs.lights.state, **kw)
        hold_m, reason = self._box_hold(obs, path, nom.accel_mps2)
        if math.isfinite(hold_m):
            nom = nominal_accel(
                rm, path, self._stop_s, self._stop_signal, obs.lights.state, hold_m=hold_m, **kw
            )
        return held_nominal(nom, hold_m, reason, v, self.tuning)

    def _box_hold(self, obs: Observation, path: Any, a_nom: float) -> tuple[float, str]:
        """(front bumper to where the ego must hold [m], why), (inf, "") when it need not (see
        `SffPolicy._box_hold`): at the next junction's entry for the box rule, a light runner
        (`_runner_coming`) or the entry gate (`_entry_gate_blocked`); else at the waiting point
        of the gap rule (`_gap_wait`), before the junction or inside it."""
        room = self.tuning.box_room_m
        rm, st, e = obs.road_map, obs.states, obs.ego_index
        if a_nom <= 0.0 and st.speed[e] < 0.2:
            return math.inf, ""
        if rm.junction[path.lanes[0]] >= 0:
            d_in = float(path.start_m[0]) - 0.5 * float(st.length[e])
            return self._gap_wait(obs, int(path.lanes[0]), d_in)
        conn = np.flatnonzero(rm.junction[path.lanes[1:]] >= 0)
        if conn.size == 0:
            return math.inf, ""
        k = int(conn[0]) + 1
        d_entry = float(path.start_m[k]) - 0.5 * float(st.length[e])
        if d_entry > 40.0 or k + 1 >= path.lanes.shape[0]:
            return math.inf, ""
        conn_lane, exit_lane = int(path.lanes[k]), int(path.lanes[k + 1])
        slow = st.speed < self.tuning.box_slow_mps
        slow[e] = False
        rear_s = obs.lane_s_m - 0.5 * st.length
        blocked = slow & (
            ((st.lane == conn_lane) & (obs.lane_s_m > 0.0))
            | ((st.lane == exit_lane) & (rear_s < float(st.length[e]) + room))
        )
        if room >= 0.0 and bool(blocked.any()):
            return d_entry, HOLD_REASONS["box"]
        if self._runner_coming(obs, int(rm.junction[conn_lane]), d_entry):
            return d_entry, HOLD_REASONS["runner"]
        if self._entry_gate_blocked(obs, path, a_nom, d_entry):
            return d_entry, HOLD_REASONS["gate"]
        return self._gap_wait(obs, conn_lane, d_entry)

    def _gap_wait(self, obs: Observation, conn: int, d_entry_m: float) -> tuple[float, str]:
        """(front bumper to the start of the first conflict zone on `conn` whose gap is too
        short (`_gap_clash`), the gap reason) when a stop stop_gap_m before it is still possible
        at the maximum braking; (inf, "") otherwise. d_entry_m: front bumper to the start of `conn`
        (negative inside it)."""
        tun, st, e = self.tuning, obs.states, obs.ego_index
        if tun.gap_margin_s < 0.0:
            return math.inf, ""
        d_wait = d_entry_m + self._gap_clash(obs, conn, d_entry_m)
        brake = float(obs.vehicle_specs[str(int(st.kind[e]))]["max_brake_mps2"])
        if math.isfinite(d_wait) and can_stop_comfortably(
            float(st.speed[e]), d_wait - tun.stop_gap_m, brake
        ):
            return d_wait, HOLD_REASONS["gap"]
        return math.inf, ""

    def _gap_clash(self, obs: Observation, conn: int, d_entry_m: float) -> float:
        """Gap acceptance from intent: whether a moving actor whose connector (its lane inside
        the junction, else `obs.next_connector`) conflicts with the ego's connector `conn`
        occupies the conflict zone within gap_margin_s [s] of the time the ego would (from its
        speed, accelerating at gap_accel_mps2). The actor keeps its speed, or, accelerating
        harder than gap_start_accel_mps2 (>= 0; then counted from GAP_START_MPS: a green
        start), its acceleration up to its connector's speed limit (`_arrival_s`).
        Actors held by a red light are left to the runner rule. d_entry_m [m]: the ego's front
        to the start of `conn` (negative inside it). Returns the arc length on `conn` where the
        first such conflict zone begins, inf if none."""
        tun, st, e, rm, g = self.tuning, obs.states, obs.ego_index, obs.road_map, self._geom
        v_e = float(st.speed[e])
        lane = st.lane.astype(np.int64)
        okl = (lane >= 0) & (lane < rm.n_lanes)
        lane = np.where(okl, lane, 0)
        inside = okl & (rm.junction[lane] >= 0)
        cj = np.where(inside, lane, np.asarray(obs.next_connector, dtype=np.int64))
        start = tun.gap_start_accel_mps2
        accelerating = (st.accel > start) & (start >= 0.0)
        moving_off = (st.speed > GAP_START_MPS) & accelerating
        ok = okl & (cj >= 0) & (cj < rm.n_lanes) & ((st.speed > 1.0) | moving_off)
        ok[e] = False
        cj = np.where(ok, cj, 0)
        ok &= g.conflict[conn, cj]
        if not ok.any():
            return math.inf
        sig = self._stop_signal[lane]
        held = ~inside & (self._stop_s[lane] >= 0) & (obs.lights.state[sig] == int(LightState.RED))
        ok &= ~held
        front = obs.lane_s_m + 0.5 * st.length
        to_lane_end = np.where(inside, 0.0, rm.lane_length_m[lane] - front)
        s_on = np.where(inside, front, 0.0)
        d_in = to_lane_end + g.zone_in[cj, conn] - s_on
        d_out = to_lane_end + g.zone_out[cj, conn] - s_on + st.length
        ok &= d_out > 0.0
        a_o = np.where(moving_off, st.accel, 0.0)
        v_cap = np.maximum(rm.speed_limit_mps[cj], st.speed)
        t_in = _arrival_s(np.maximum(d_in, 0.0), st.speed, a_o, v_cap)
        t_out = _arrival_s(d_out, st.speed, a_o, v_cap)
        a = tun.gap_accel_mps2
        len_e = float(st.length[e])

        def t_ego(d: np.ndarray) -> np.ndarray:
            return (np.sqrt(v_e * v_e + 2.0 * a * np.maximum(d, 0.0)) - v_e) / a

        e_in = t_ego(d_entry_m + g.zone_in[conn, cj])
        e_out = t_ego(d_entry_m + g.zone_out[conn, cj] + len_e)
        m = tun.gap_margin_s
        clash = ok & (t_in < e_out + m) & (t_out > e_in - m)
        return float(g.zone_in[conn, cj][clash].min()) if clash.any() else math.inf

    def _runner_coming(self, obs: Observation, junction: int, d_entry_m: float) -> bool:
        """Whether an actor approaching `junction` on a red or yellow light, not braking
        (accel > -0.3 m/s^2) though a stop needs more than runner_brake_mps2 (v^2 > 2 * b * its
        distance to the line), would reach its line within runner_horizon_s [s] at its speed:
        a light runner the claims (which assume it brakes) do not foresee. Only where the ego
        can still stop comfortably before the entry; off when runner_horizon_s is 0."""
        tun, st, e, rm = self.tuning, obs.states, obs.ego_index, obs.road_map
        spec = obs.vehicle_specs[str(int(st.kind[e]))]
        if tun.runner_horizon_s <= 0.0 or not can_stop_comfortably(
            float(st.speed[e]), d_entry_m - tun.stop_gap_m, float(spec["comfort_brake_mps2"])
        ):
            return False
        lane = st.lane.astype(np.int64)
        ok = (lane >= 0) & (lane < self._stop_s.shape[0])
        lane = np.where(ok, lane, 0)
        stop_s = np.where(ok, self._stop_s[lane], -1.0)
        sig = self._stop_signal[lane]
        light = obs.lights.state[sig]
        same = rm.signal_junction[sig] == junction
        d_line = stop_s - obs.lane_s_m - 0.5 * st.length
        v = np.maximum(st.speed, 0.0)
        red = (light == int(LightState.RED)) | (light == int(LightState.YELLOW))
        fast = v * v > 2.0 * tun.runner_brake_mps2 * np.maximum(d_line, 0.1)
        soon = d_line < v * tun.runner_horizon_s
        coasting = st.accel > -0.3  # not braking for its light
        run = ok & (stop_s >= 0) & same & red & (d_line > -0.5) & (v > 2.0) & fast & soon & coasting
        run[e] = False
        return bool(run.any())

    def _entry_gate_blocked(
        self, obs: Observation, path: Any, a_nom: float, d_entry_m: float
    ) -> bool:
        """Gap acceptance before a junction: whether the ego's claim with the longer reaction
        time `entry_reaction_s` (holding max(a_nom, 0); long enough to cross the junction)
        overlaps the claim of a moving actor crossing or oncoming (heading differs by more than
        `entry_heading_rad`, not on the ego's path). Only where a comfortable stop before the
        entry is still possible; off when entry_reaction_s is 0."""
        tun, st, e = self.tuning, obs.states, obs.ego_index
        spec = obs.vehicle_specs[str(int(st.kind[e]))]
        v = float(st.speed[e])
        if tun.entry_reaction_s <= 0.0 or not can_stop_comfortably(
            v, d_entry_m - tun.stop_gap_m, float(spec["comfort_brake_mps2"])
        ):
            return False
        dyaw = np.abs((st.yaw - st.yaw[e] + math.pi) % (2.0 * math.pi) - math.pi)
        cand = (st.speed > 1.0) & (dyaw > tun.entry_heading_rad) & ~np.isin(st.lane, path.lanes)
        cand[e] = False
        if not cand.any():
            return False
        rows = np.concatenate([[e], np.flatnonzero(cand)])
        sub = st.take(rows)
        react = np.full(sub.n, self.other_reaction_s)
        react[0] = tun.entry_reaction_s
        rho = ego_rho_for_accels(
            sub,
            self._lanes,
            self.config,
            ego_row=0,
            accels_mps2=np.array([max(a_nom, 0.0)]),
            brake_mps2=self._brake_by_kind[sub.kind.astype(np.int64)],
            t0_s=obs.t_s,
            reaction_s=react,
            ego_path=path.lanes,
        )
        return bool(rho.max() > 0.0)

    def _near(self, st: ActorStates, e: int, a_max: float) -> tuple[np.ndarray, np.ndarray]:
        """Rows (ego first) whose claims may reach the ego's under any candidate, and the number
        of actors within the prune radius. Conservative: a pair dropped here has rho 0."""
        brake = self._brake_by_kind[st.kind.astype(np.int64)]
        react = self._reaction(st.n, e)
        acc = st.accel.copy()
        acc[e] = max(a_max, float(st.accel[e]))
        v = np.maximum(st.speed, 0.0)
        sigma = distance(v, acc, react, brake, stop_time(v, acc, react, brake))
        half = np.hypot(0.5 * st.length, 0.5 * st.width) + self.config.margin_m
        reach = sigma + half + self.tuning.prune_slack_m
        dist = np.hypot(st.x - st.x[e], st.y - st.y[e])
        within = dist <= self.config.prune_radius_m
        within[e] = False
        keep = within & (dist < reach + reach[e])
        others = np.flatnonzero(keep)
        return np.concatenate([[e], others]), np.flatnonzero(within)

    def _rho(
        self, sub: ActorStates, accels: np.ndarray, t0_s: float, ego_path: np.ndarray | None
    ) -> np.ndarray:
        """rho (C, M) of the ego (row 0 of `sub`) with every row of `sub` per candidate."""
        if sub.n == 1:
            return np.zeros((accels.shape[0], 1))
        lane = int(sub.lane[0])
        if 0 <= lane < self._lanes.n_lanes:
            chain = self._lanes.chain[lane]
            k = min(ego_path.shape[0], chain.shape[0])
            if (
                ego_path.shape[0]
                and ego_path[0] == lane
                and np.array_equal(chain[:k], ego_path[:k])
            ):
                ego_path = None  # the default chain IS the route: same claim, cheaper call
        brake = self._brake_by_kind[sub.kind.astype(np.int64)]
        if self._predictor is not None:  # the others' claims from the learned predictor
            return self._predictor.rho_for_accels(
                sub,
                self._lanes,
                self.config,
                ego_row=0,
                accels_mps2=accels,
                brake_mps2=brake,
                t0_s=t0_s,
                reaction_s=self._reaction(sub.n, 0),
                ego_path=ego_path,
                lights=self._lights.state,
                light_ids=self._lights.ids,
            )
        return ego_rho_for_accels(
            sub,
            self._lanes,
            self.config,
            ego_row=0,
            accels_mps2=accels,
            brake_mps2=brake,
            t0_s=t0_s,
            reaction_s=self._reaction(sub.n, 0),
            ego_path=ego_path,
        )

    def _steer(
        self,
        obs: Observation,
        path: Any,
        v: float,
        spec: Mapping[str, Any],
        a: float,
        st: ActorStates,
        e: int,
        lane: int,
        s_m: float,
    ) -> float:
        """Pure pursuit; starts, continues or ends a lane change."""
        rm, tun = obs.road_map, self.tuning
        ld = tun.pursuit_gain_s * v + tun.pursuit_min_m
        if self._lc_target >= 0:
            self._lc_t += obs.dt_s
            if (
                lane == self._lc_target
                or self._lc_t > tun.lane_change_timeout_s
                or self._lc_target not in (int(rm.left[lane]), int(rm.right[lane]))
            ):
                self._lc_target = -1
        target = path.lane_change_to
        length = float(rm.lane_length_m[lane])
        if (
            self._lc_target < 0
            and target >= 0
            and 3.0 < s_m < length - 3.0
            and self._lane_change_clear(obs, target, a, st, e, lane, s_m)
        ):
            self._lc_target, self._lc_t = target, 0.0
        if self._lc_target >= 0:
            _, _, _, s_t = lane_change_pose(rm, lane, s_m, self._lc_target)
            seq = np.asarray(obs.route_lanes)
            point = pursuit_point(rm, seq, self._lc_target, s_t + max(ld, tun.lane_change_min_m))
        else:
            point = pursuit_point(rm, path.lanes, lane, s_m + ld)
        return pure_pursuit(
            float(st.x[e]),
            float(st.y[e]),
            float(st.yaw[e]),
            float(spec["wheelbase_m"]),
            float(spec["max_steer_rad"]),
            point,
        )

    def _lane_change_clear(
        self,
        obs: Observation,
        target: int,
        a: float,
        st: ActorStates,
        e: int,
        lane: int,
        s_m: float,
    ) -> bool:
        """Whether the ego placed beside itself in `target`, holding `a`, has rho 0 with all."""
        x, y, h, _ = lane_change_pose(obs.road_map, lane, s_m, target)
        moved = st.replace(x=st.x.copy(), y=st.y.copy(), yaw=st.yaw.copy(), lane=st.lane.copy())
        moved.x[e], moved.y[e], moved.yaw[e], moved.lane[e] = x, y, h, target
        rows, _ = self._near(moved, e, a)
        route = np.asarray(obs.route_lanes)
        k = np.flatnonzero(route == target)
        ego_path = route[k[0] :] if k.size else np.array([target])
        rho = self._rho(moved.take(rows), np.array([a, max(a, 0.0)]), obs.t_s, ego_path)
        return bool(rho.max() <= 0.0)

    def _decision(
        self,
        obs: Observation,
        nominal: Any,
        a: float,
        steer: float,
        index: int,
        i_nom: int,
        sel: Selection,
        rho: np.ndarray,
        row_b: int,
        rho_b: float,
        path: Any,
        near: np.ndarray,
        creeping: bool,
        cut: dict[str, float],
    ) -> Decision:
        st, e = obs.states, obs.ego_index
        terms = {
            "rho_nominal": float(rho[i_nom].max()) if rho.size else 0.0,
            "rise": float(sel.rise[index]),
            "n_admissible": float(sel.admissible.sum()),
            "n_near": float(near.shape[0]),
            "v_target_mps": nominal.v_target_mps,
            "stop_dist_m": nominal.stop_dist_m if math.isfinite(nominal.stop_dist_m) else -1.0,
            "creep": float(creeping),
            "lane_change_to": float(self._lc_target),
            "force_computed": 0.0,
            **cut,
        }
        force_v: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        margin = 0.0
        actor = int(st.id[row_b]) if row_b >= 0 else -1
        if row_b >= 0:
            dx, dy = st.x[row_b] - st.x[e], st.y[row_b] - st.y[e]
            dist = max(math.hypot(dx, dy), 1e-9)
            gap = dist - 0.5 * (st.length[e] + st.length[row_b])
            vx = st.speed[row_b] * math.cos(st.yaw[row_b]) - st.speed[e] * math.cos(st.yaw[e])
            vy = st.speed[row_b] * math.sin(st.yaw[row_b]) - st.speed[e] * math.sin(st.yaw[e])
            terms["gap_m"] = float(gap)
            terms["closing_mps"] = float(-(vx * dx + vy * dy) / dist)
            if self.tuning.with_force and rho_b > 0.0:
                force_v, margin, _ = self._pair_force(obs, a, steer, row_b, path.lanes)
                terms["force_computed"] = 1.0
        rationale = _rationale(obs, nominal, a, row_b, rho_b, terms, sel, creeping)
        return Decision(
            step=obs.step,
            policy=self.name,
            nominal_accel_mps2=float(nominal.accel_mps2),
            nominal_steer_rad=steer,
            accel_mps2=a,
            steer_rad=steer,
            binding_actor=actor,
            rho=rho_b,
            force=force_v,
            margin=margin,
            rationale=rationale,
            terms=terms,
        )


def _arrival_s(
    d_m: np.ndarray, v_mps: np.ndarray, a_mps2: np.ndarray, v_cap_mps: np.ndarray
) -> np.ndarray:
    """(N,) time [s] to cover d_m from v_mps at a_mps2 (>= 0) up to v_cap_mps, then at
    constant speed; at least 0.5 m/s (`sff_kernels.arrival_s`, elementwise)."""
    v = np.maximum(v_mps, 0.5)
    pos = a_mps2 > 0.0
    a = np.where(pos, a_mps2, 1.0)
    t_acc = (v_cap_mps - v_mps) / a
    d_acc = v_mps * t_acc + 0.5 * a * t_acc * t_acc
    t_short = (np.sqrt(v_mps * v_mps + 2.0 * a * np.maximum(d_m, 0.0)) - v_mps) / a
    t_long = t_acc + (d_m - d_acc) / np.maximum(v_cap_mps, 0.5)
    return np.where(pos, np.where(d_m <= d_acc, t_short, t_long), d_m / v)


def _escapable(
    st: ActorStates, e: int, rows: np.ndarray, side_escape_mps: float, cross_escape_sin: float
) -> np.ndarray:
    """(M,) bool: actors `rows` whose unavoidable overlap the ego may leave by accelerating
    (least rise) instead of braking: those whose centre lies behind the ego's rear; while
    the ego is slower than side_escape_mps [m/s] (a standing start: braking cannot move it out
    of the way), moving ones beside it (more lateral than longitudinal, not ahead of its front);
    and (cross_escape_sin > 0) moving ones (> 1 m/s) whose heading line crosses the ego's ahead
    of them at an angle with |sin| > cross_escape_sin, when their corridor (the line widened by
    both half widths) starts on the ego's heading line more than CROSS_FRONT_M behind the ego's
    front bumper: they come at the ego's side."""
    dx, dy = st.x[rows] - st.x[e], st.y[rows] - st.y[e]
    c, s = math.cos(st.yaw[e]), math.sin(st.yaw[e])
    lon, lat = dx * c + dy * s, -dx * s + dy * c
    half = 0.5 * st.length[e]
    out = lon < -half
    if st.speed[e] < side_escape_mps:
        out |= (np.abs(lat) > np.abs(lon)) & (lon < half) & (st.speed[rows] > 0.5)
    if cross_escape_sin > 0.0:
        ux, uy = np.cos(st.yaw[rows]), np.sin(st.yaw[rows])
        cr = c * uy - s * ux
        crossing = (np.abs(cr) > cross_escape_sin) & (st.speed[rows] > 1.0)
        den = np.where(crossing, cr, 1.0)
        t_e, s_r = (dx * uy - dy * ux) / den, (dx * s - dy * c) / den
        reach = 0.5 * (st.width[e] + st.width[rows]) / np.abs(den)
        out |= crossing & (s_r > 0.0) & (t_e - reach < half - CROSS_FRONT_M)
    return out
