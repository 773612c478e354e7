"""Policy `sff`: one integrated controller shaped by the Safety Force Field.

Every step:
1. nominal longitudinal command: the route's target speed and the traffic lights
   (`sff_nominal`); no car following: other vehicles enter only through the potential;
2. candidate accelerations (a grid over [-max_brake, max_accel] refined near the nominal and
   around the last command); for each, the exact spacetime potential rho between the ego's
   MARGIN-EXPANDED claimed set (its footprint margin `sff.margin_m`, a reaction time
   `ego_reaction_s` longer than the others' `other_reaction_s`, the candidate held during it) and
   every nearby actor's claimed set (`sffaudit.sff.ego_rho_for_accels`);
3. the admissible candidates keep every zero potential at zero and shrink every positive one;
   the one closest to nominal within the jerk band wins, else the admissible one closest to
   nominal, else the least rise (`sff_select`). The expanded claim makes the constraint bind
   early, so slowing is early and gentle;
4. lateral: pure pursuit of the route's centre line; a lane change the route needs starts only
   when the potential of the ego placed in the target lane is zero (`sff_lateral`);
5. the decision records nominal and final control, the binding actor, the exact rho with it
   (the value the audit recomputes from the log with `self.params`), the terms and a one-line
   rationale. The safety force and the constraint margin of that pair (torch gradient of the
   smooth potential) cost about 150 ms a pair, so they are computed only with
   `with_force=True` (then on steps with rho > 0); otherwise both are recorded as zeros and the
   term `force_computed` is 0 (the audit recomputes them from the log anyway).

Junctions need no extra rule: crossing and oncoming traffic claims along its lanes through the
connectors. Against deadlock a bounded creep rule (documented on `SffTuning`) lets a stopped ego
creep forward slowly when only STOPPED actors block it and its creeping claim stays clear of
them with the audit-size margin.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sffaudit.errors import CheckpointError, ConfigError
from sffaudit.log import ActorKind, ActorStates, Decision, LightState
from sffaudit.policies.base import Observation
from sffaudit.policies.sff_lateral import (
    lane_change_pose,
    pure_pursuit,
    pursuit_point,
)
from sffaudit.policies.sff_nominal import (
    NominalParams,
    can_stop_comfortably,
    nominal_accel,
    route_path,
)
from sffaudit.policies.sff_select import Selection, candidate_grid, select
from sffaudit.sff import (
    LaneTable,
    SffConfig,
    build_lane_table,
    constraint_margin,
    ego_rho_for_accels,
    force,
    procedure_control,
    procedure_rows,
)
from sffaudit.sff.profile import distance, stop_time

DEFAULT_SFF = {"margin_m": 0.6}
# The trained checkpoint that ships with the package (`python -m sffaudit.predictor.reproduce`).
SHIPPED_PREDICTOR = Path(__file__).resolve().parent.parent / "predictor" / "predictor.pt"


@dataclass(frozen=True)
class SffTuning:
    """The policy's own tuning (beside the SFF parameters).

    decay: per-step factor a positive potential must shrink by (target = decay * rho_ref);
    jerk_mps3 [m/s^3]: jerk limit of the command (yields to the constraint); n_coarse: points of
    the coarse candidate grid; with_force: compute the safety force and the constraint margin of
    the binding pair on steps with rho > 0 (torch; zeros otherwise); pursuit_gain_s [s] and
    pursuit_min_m [m]: pure-pursuit lookahead = gain * v + min; lane_change_min_m [m]: minimum
    lookahead during a lane change; lane_change_timeout_s [s]: a change not completed by then is
    abandoned; creep_after_s [s]: a stopped ego blocked only by stopped actors for this long may
    creep; creep_accel_mps2 [m/s^2] and creep_speed_mps [m/s]: how. prune_slack_m [m]: extra
    distance kept when pruning actors whose claims cannot reach the ego's. box_room_m [m] and
    box_slow_mps [m/s]: don't block the box, hold before a junction unless its exit lane has
    the ego's length plus box_room_m free of actors slower than box_slow_mps (box_room_m < 0:
    off). side_escape_mps [m/s]: below this speed an unavoidable overlap with a moving actor
    beside the ego is left by the least rise (accelerating away allowed), not full braking
    (0: off). entry_reaction_s [s] and entry_heading_rad [rad]: gap acceptance before a
    junction, see `_entry_gate_blocked` (0 s: off); runner_horizon_s [s] and runner_brake_mps2
    [m/s^2]: hold before a junction a light runner approaches, see `_runner_coming` (0 s: off);
    gap_margin_s [s] and gap_accel_mps2 [m/s^2]: gap acceptance from the others' next
    connectors, see `_gap_too_short` (< 0: off). Nominal speed and light handling: see
    `NominalParams`.
    """

    decay: float = 0.9
    jerk_mps3: float = 6.0
    n_coarse: int = 9
    with_force: bool = False
    pursuit_gain_s: float = 0.6
    pursuit_min_m: float = 4.0
    lane_change_min_m: float = 12.0
    lane_change_timeout_s: float = 6.0
    creep_after_s: float = 8.0
    creep_accel_mps2: float = 0.5
    creep_speed_mps: float = 1.0
    prune_slack_m: float = 3.0
    speed_gain_per_s: float = 0.8
    curve_brake_frac: float = 0.6
    stop_brake_frac: float = 0.6
    stop_gap_m: float = 1.0
    lookahead_m: float = 80.0
    box_room_m: float = 2.0
    box_slow_mps: float = 2.0
    side_escape_mps: float = 0.0
    entry_reaction_s: float = 2.5
    entry_heading_rad: float = 0.5
    runner_horizon_s: float = 6.0
    runner_brake_mps2: float = 1.0
    gap_margin_s: float = 1.0
    gap_accel_mps2: float = 2.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.decay <= 1.0:
            raise ConfigError(f"sff policy: decay is {self.decay}; give a value in [0, 1].")
        if self.jerk_mps3 <= 0 or self.n_coarse < 2:
            raise ConfigError("sff policy: jerk_mps3 must be > 0 and n_coarse >= 2.")

    def nominal(self) -> NominalParams:
        return NominalParams(self.speed_gain_per_s, self.curve_brake_frac, self.stop_brake_frac,
                             self.stop_gap_m, self.lookahead_m)


class SffPolicy:
    """The SFF driving policy. Parameters (all JSON-able, kept in `self.params`):

    sff: SffConfig fields of the ego-vs-others potential (the ego's expanded margin_m among
    them; default margin_m 0.6 m); ego_reaction_s / other_reaction_s [s]; brake: "max" or
    "comfort", the vehicle_specs brake of every actor's safety procedure; claimed_sets:
    "procedure" (the hand-written safety procedure) or "predictor" (the other actors' claims
    from the learned predictor, `predictor_path`, by default the shipped checkpoint; the ego's
    own claim stays its braking procedure); any `SffTuning` field.
    """

    name = "sff"

    def __init__(self, sff: Mapping[str, Any] | None = None, ego_reaction_s: float = 1.0,
                 other_reaction_s: float = 0.5, brake: str = "max",
                 claimed_sets: str = "procedure", predictor_path: str | None = None,
                 **tuning: Any) -> None:
        if claimed_sets not in ("procedure", "predictor"):
            raise ConfigError(
                f"sff policy: claimed_sets is {claimed_sets!r}; use 'procedure' or 'predictor'."
            )
        if claimed_sets == "predictor" and predictor_path is None:
            predictor_path = str(SHIPPED_PREDICTOR)
        if claimed_sets == "predictor" and not Path(predictor_path).is_file():
            raise CheckpointError(f"{predictor_path}: no such predictor checkpoint file.")
        if brake not in ("max", "comfort"):
            raise ConfigError(f"sff policy: brake is {brake!r}; use 'max' or 'comfort'.")
        unknown = set(tuning) - {f.name for f in dataclasses.fields(SffTuning)}
        if unknown:
            raise ConfigError(f"sff policy: unknown parameters {sorted(unknown)}.")
        sff_fields = {**DEFAULT_SFF, **dict(sff or {})}
        try:
            self.config = SffConfig(**sff_fields)
        except TypeError as exc:
            raise ConfigError(f"sff policy: bad 'sff' parameters ({exc}).") from None
        if self.config.mode != "spacetime":
            raise ConfigError("sff policy: sff.mode must be 'spacetime' (the fast path's mode).")
        for name, value in (("ego_reaction_s", ego_reaction_s),
                            ("other_reaction_s", other_reaction_s)):
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"sff policy: {name} is {value}; give a number >= 0.")
        self.tuning = SffTuning(**tuning)
        self.ego_reaction_s = float(ego_reaction_s)
        self.other_reaction_s = float(other_reaction_s)
        self.brake = brake
        self.params: dict[str, Any] = {
            "sff": dataclasses.asdict(self.config),
            "ego_reaction_s": self.ego_reaction_s,
            "other_reaction_s": self.other_reaction_s,
            "brake": brake,
            "claimed_sets": claimed_sets,
            "predictor_path": predictor_path,
            **dataclasses.asdict(self.tuning),
        }
        self.claimed_sets = claimed_sets
        self.predictor_path = predictor_path
        self._predictor: Any = None
        self._lights: Any = None
        self._lanes: LaneTable | None = None
        self._map_id = -1

    # ------------------------------------------------------------------ setup
    def reset(self, obs: Observation) -> None:
        rm = obs.road_map
        if self._lanes is None or self._map_id != id(rm):
            from simulator.town import LaneGeometry

            self._lanes = build_lane_table(rm, self.config.lane_step_m, self.config.path_lanes)
            self._geom = LaneGeometry.from_road_map(rm)
            self._toward = self._geom.toward
            self._stop_s = np.full(rm.n_lanes, -1.0)
            self._stop_signal = np.zeros(rm.n_lanes, dtype=np.int64)
            self._stop_s[rm.stop_lane] = rm.stop_s
            self._stop_signal[rm.stop_lane] = np.maximum(rm.stop_signal, 0)
            self._map_id = id(rm)
            if self.claimed_sets == "predictor":
                from sffaudit.predictor.claims import PredictorClaims

                self._predictor = PredictorClaims(self.predictor_path, rm, obs.vehicle_specs)
        specs = obs.vehicle_specs
        kinds = [int(k) for k in specs]
        size = max(max(kinds), int(ActorKind.OTHER)) + 1
        key = "max_brake_mps2" if self.brake == "max" else "comfort_brake_mps2"
        self._brake_by_kind = np.full(size, 6.0)  # the audit's default for undescribed kinds
        self._wheelbase_by_kind = np.full(size, 2.8)
        for k in kinds:
            self._brake_by_kind[k] = float(specs[str(k)][key])
            self._wheelbase_by_kind[k] = float(specs[str(k)]["wheelbase_m"])
        self._prev_accel = 0.0
        self._yellow_lane = -1
        self._go_on_yellow = False
        self._lc_target = -1
        self._lc_t = 0.0
        self._blocked_s = 0.0
        self._prev_ids = np.zeros(0, dtype=np.int64)
        self._prev_rho = np.zeros(0)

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
        rm, st, e, tun = obs.road_map, obs.states, obs.ego_index, self.tuning
        self._lights = obs.lights
        spec = obs.vehicle_specs[str(int(st.kind[e]))]
        v = float(st.speed[e])
        lane = int(st.lane[e])
        s_m = float(obs.lane_s_m[e])
        dest_lane = int(obs.destination[0])
        path = route_path(rm, self._toward, np.asarray(obs.route_lanes), lane, s_m, dest_lane,
                          tun.lookahead_m, self.config.path_lanes)
        nominal = self._nominal(obs, path, v, spec)
        a_nom = nominal.accel_mps2
        jerk_step = tun.jerk_mps3 * obs.dt_s
        if v < 0.05:  # at standstill a brake command is only a hold: release it at once
            self._prev_accel = max(self._prev_accel, 0.0)
        grid, i_nom = candidate_grid(a_nom, self._prev_accel, spec["max_brake_mps2"],
                                     spec["max_accel_mps2"], jerk_step, tun.n_coarse)
        creep = self._blocked_s >= tun.creep_after_s and v < tun.creep_speed_mps
        accels = np.concatenate([grid, [float(st.accel[e])]])
        rows, sub = self._near(st, e, accels.max())
        rho_all = self._rho(st.take(rows), accels, obs.t_s, path.lanes)
        rho, rho_ref = rho_all[:-1, 1:], rho_all[-1, 1:]
        ids = st.id[rows[1:]]
        rho_prev = self._rho_prev(ids)
        escape = _escapable(st, e, rows[1:], tun.side_escape_mps)
        sel = select(grid, i_nom, rho, rho_ref, rho_prev, self._prev_accel, jerk_step,
                     tun.decay, self.config.tol, behind=escape)
        index, creeping = sel.index, False
        if creep and a_nom > 0 and grid[index] <= 0.0:
            index, creeping = self._creep_index(obs, rows, grid, rho, sel, path.lanes)
        a = float(grid[index])
        hit = rho[index] > 0.0
        order = np.argsort(ids[hit])
        self._prev_ids, self._prev_rho = ids[hit][order], rho[index][hit][order]
        steer = self._steer(obs, path, v, spec, a, st, e, lane, s_m)
        self._update_blocked(obs, v, a_nom, a, sel, rows, st)
        self._prev_accel = a
        col = sel.binding
        rho_b = float(rho[index, col]) if col >= 0 else 0.0
        row_b = int(rows[col + 1]) if col >= 0 else -1
        return self._decision(obs, nominal, a, steer, index, i_nom, sel, rho, row_b, rho_b,
                              path, sub, creeping)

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
                    v, d_line - self.tuning.stop_gap_m, float(spec["comfort_brake_mps2"]))
        kw = {
            "v_mps": v, "length_m": float(st.length[e]),
            "max_accel_mps2": float(spec["max_accel_mps2"]),
            "comfort_brake_mps2": float(spec["comfort_brake_mps2"]),
            "max_brake_mps2": float(spec["max_brake_mps2"]), "go_on_yellow": self._go_on_yellow,
            "params": self.tuning.nominal(),
        }
        nom = nominal_accel(rm, path, self._stop_s, self._stop_signal, obs.lights.state, **kw)
        hold_m = self._box_hold(obs, path, nom.accel_mps2)
        if math.isfinite(hold_m):
            nom = nominal_accel(rm, path, self._stop_s, self._stop_signal, obs.lights.state,
                                hold_m=hold_m, **kw)
        return nom

    def _box_hold(self, obs: Observation, path: Any, a_nom: float) -> float:
        """Front bumper to the entry of the next junction on the path [m] when the ego must not
        enter it yet, inf when it may (or is already inside, or is held anyway). Must not:
        it could not clear the box (a slow actor on the connector, or no room for the ego plus
        `box_room_m` behind the last slow actor at the start of the exit lane; off when
        box_room_m < 0), or one of the gap rules (`_entry_gate_blocked`, `_runner_coming`,
        `_gap_too_short`) says wait."""
        room = self.tuning.box_room_m
        rm, st, e = obs.road_map, obs.states, obs.ego_index
        if a_nom <= 0.0 and st.speed[e] < 0.2 or rm.junction[path.lanes[0]] >= 0:
            return math.inf
        conn = np.flatnonzero(rm.junction[path.lanes[1:]] >= 0)
        if conn.size == 0:
            return math.inf
        k = int(conn[0]) + 1
        d_entry = float(path.start_m[k]) - 0.5 * float(st.length[e])
        if d_entry > 40.0 or k + 1 >= path.lanes.shape[0]:
            return math.inf
        conn_lane, exit_lane = int(path.lanes[k]), int(path.lanes[k + 1])
        slow = st.speed < self.tuning.box_slow_mps
        slow[e] = False
        rear_s = obs.lane_s_m - 0.5 * st.length
        blocked = slow & (((st.lane == conn_lane) & (obs.lane_s_m > 0.0))
                          | ((st.lane == exit_lane) & (rear_s < float(st.length[e]) + room)))
        box = room >= 0.0 and bool(blocked.any())
        if box or self._entry_gate_blocked(obs, path, a_nom, d_entry) or \
                self._runner_coming(obs, int(rm.junction[conn_lane]), d_entry) or \
                self._gap_too_short(obs, conn_lane, d_entry):
            return d_entry
        return math.inf

    def _gap_too_short(self, obs: Observation, conn: int, d_entry_m: float) -> bool:
        """Gap acceptance from intent: whether a moving actor whose connector (its lane inside
        the junction, else `obs.next_connector`) conflicts with the ego's connector `conn`
        occupies the conflict zone, at constant speed, within gap_margin_s [s] of the time the
        ego would (from its speed, accelerating at gap_accel_mps2). Actors held by a red light
        are left to the runner rule. Only where the ego can still stop comfortably before the
        entry (d_entry_m [m] ahead of its front); off when gap_margin_s < 0."""
        tun, st, e, rm, g = self.tuning, obs.states, obs.ego_index, obs.road_map, self._geom
        spec = obs.vehicle_specs[str(int(st.kind[e]))]
        v_e = float(st.speed[e])
        if tun.gap_margin_s < 0.0 or not can_stop_comfortably(
                v_e, d_entry_m - tun.stop_gap_m, float(spec["comfort_brake_mps2"])):
            return False
        lane = st.lane.astype(np.int64)
        okl = (lane >= 0) & (lane < rm.n_lanes)
        lane = np.where(okl, lane, 0)
        inside = okl & (rm.junction[lane] >= 0)
        cj = np.where(inside, lane, np.asarray(obs.next_connector, dtype=np.int64))
        ok = okl & (cj >= 0) & (cj < rm.n_lanes) & (st.speed > 1.0)
        ok[e] = False
        cj = np.where(ok, cj, 0)
        ok &= g.conflict[conn, cj]
        if not ok.any():
            return False
        sig = self._stop_signal[lane]
        held = ~inside & (self._stop_s[lane] >= 0) & (
            obs.lights.state[sig] == int(LightState.RED))
        ok &= ~held
        front = obs.lane_s_m + 0.5 * st.length
        to_lane_end = np.where(inside, 0.0, rm.lane_length_m[lane] - front)
        s_on = np.where(inside, front, 0.0)
        d_in = to_lane_end + g.zone_in[cj, conn] - s_on
        d_out = to_lane_end + g.zone_out[cj, conn] - s_on + st.length
        ok &= d_out > 0.0
        v = np.maximum(st.speed, 0.5)
        t_in, t_out = np.maximum(d_in, 0.0) / v, d_out / v
        a = tun.gap_accel_mps2
        len_e = float(st.length[e])

        def t_ego(d: np.ndarray) -> np.ndarray:
            return (np.sqrt(v_e * v_e + 2.0 * a * np.maximum(d, 0.0)) - v_e) / a

        e_in = t_ego(d_entry_m + g.zone_in[conn, cj])
        e_out = t_ego(d_entry_m + g.zone_out[conn, cj] + len_e)
        m = tun.gap_margin_s
        clash = ok & (t_in < e_out + m) & (t_out > e_in - m)
        return bool(clash.any())

    def _runner_coming(self, obs: Observation, junction: int, d_entry_m: float) -> bool:
        """Whether an actor approaching `junction` on a red or yellow light, not braking
        (accel > -0.3 m/s^2) though a stop needs more than runner_brake_mps2 (v^2 > 2 * b * its
        distance to the line), would reach its line within runner_horizon_s [s] at its speed:
        a light runner the claims (which assume it brakes) do not foresee. Only where the ego
        can still stop comfortably before the entry; off when runner_horizon_s is 0."""
        tun, st, e, rm = self.tuning, obs.states, obs.ego_index, obs.road_map
        spec = obs.vehicle_specs[str(int(st.kind[e]))]
        if tun.runner_horizon_s <= 0.0 or not can_stop_comfortably(
                float(st.speed[e]), d_entry_m - tun.stop_gap_m,
                float(spec["comfort_brake_mps2"])):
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
        run = ok & (stop_s >= 0) & same & red & (d_line > -0.5) & (v > 2.0) & fast & soon & \
            coasting
        run[e] = False
        return bool(run.any())

    def _entry_gate_blocked(self, obs: Observation, path: Any, a_nom: float,
                            d_entry_m: float) -> bool:
        """Gap acceptance before a junction: whether the ego's claim with the longer reaction
        time `entry_reaction_s` (holding max(a_nom, 0); long enough to cross the junction)
        overlaps the claim of a moving actor crossing or oncoming (heading differs by more than
        `entry_heading_rad`, not on the ego's path). Only where a comfortable stop before the
        entry is still possible; off when entry_reaction_s is 0."""
        tun, st, e = self.tuning, obs.states, obs.ego_index
        spec = obs.vehicle_specs[str(int(st.kind[e]))]
        v = float(st.speed[e])
        if tun.entry_reaction_s <= 0.0 or not can_stop_comfortably(
                v, d_entry_m - tun.stop_gap_m, float(spec["comfort_brake_mps2"])):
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
            sub, self._lanes, self.config, ego_row=0, accels_mps2=np.array([max(a_nom, 0.0)]),
            brake_mps2=self._brake_by_kind[sub.kind.astype(np.int64)], t0_s=obs.t_s,
            reaction_s=react, ego_path=path.lanes,
        )
        return bool(rho.max() > 0.0)

    def _reaction(self, n: int, ego_row: int) -> np.ndarray:
        react = np.full(n, self.other_reaction_s)
        react[ego_row] = self.ego_reaction_s
        return react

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

    def _rho(self, sub: ActorStates, accels: np.ndarray, t0_s: float,
             ego_path: np.ndarray | None) -> np.ndarray:
        """rho (C, M) of the ego (row 0 of `sub`) with every row of `sub` per candidate."""
        if sub.n == 1:
            return np.zeros((accels.shape[0], 1))
        lane = int(sub.lane[0])
        if 0 <= lane < self._lanes.n_lanes:
            chain = self._lanes.chain[lane]
            k = min(ego_path.shape[0], chain.shape[0])
            if ego_path.shape[0] and ego_path[0] == lane and np.array_equal(chain[:k],
                                                                            ego_path[:k]):
                ego_path = None  # the default chain IS the route: same claim, cheaper call
        brake = self._brake_by_kind[sub.kind.astype(np.int64)]
        if self._predictor is not None:  # the others' claims from the learned predictor
            return self._predictor.rho_for_accels(
                sub, self._lanes, self.config, ego_row=0, accels_mps2=accels, brake_mps2=brake,
                t0_s=t0_s, reaction_s=self._reaction(sub.n, 0), ego_path=ego_path,
                lights=self._lights.state, light_ids=self._lights.ids,
            )
        return ego_rho_for_accels(
            sub, self._lanes, self.config, ego_row=0, accels_mps2=accels, brake_mps2=brake,
            t0_s=t0_s, reaction_s=self._reaction(sub.n, 0), ego_path=ego_path,
        )

    def _creep_index(self, obs: Observation, rows: np.ndarray, grid: np.ndarray,
                     rho: np.ndarray, sel: Selection, ego_path: np.ndarray) -> tuple[int, bool]:
        """Bounded creep: the smallest candidate >= creep_accel whose rise comes only from
        stopped actors (never from a moving one) and whose claim, with the audit-size footprint
        margin (SffConfig's default), overlaps nobody's; (index, True) or the selection's own."""
        st = obs.states
        moving = st.speed[rows[1:]] > 0.2
        ok = np.flatnonzero(grid >= self.tuning.creep_accel_mps2 - 1e-9)
        if ok.size == 0:
            return sel.index, False
        i = int(ok[0])
        excess = np.maximum(rho[i] - sel.target - self.config.tol, 0.0)
        if np.any(excess[moving] > 0.0):
            return sel.index, False
        small = dataclasses.replace(self.config, margin_m=min(SffConfig().margin_m,
                                                               self.config.margin_m))
        sub = st.take(rows)
        rho_small = ego_rho_for_accels(
            sub, self._lanes, small, ego_row=0, accels_mps2=grid[i : i + 1],
            brake_mps2=self._brake_by_kind[sub.kind.astype(np.int64)], t0_s=obs.t_s,
            reaction_s=self._reaction(sub.n, 0), ego_path=ego_path,
        )
        if rho_small.max() > 0.0:
            return sel.index, False
        return i, True

    def _update_blocked(self, obs: Observation, v: float, a_nom: float, a: float, sel: Selection,
                        rows: np.ndarray, st: ActorStates) -> None:
        """Time the ego has been stopped while the nominal wanted to go and only stopped
        actors held it (reset by any motion or a moving blocker)."""
        blocker_moving = sel.binding >= 0 and st.speed[rows[sel.binding + 1]] > 0.2
        if v < 0.2 and a_nom > 0.0 and a <= 0.0 and sel.binding >= 0 and not blocker_moving:
            self._blocked_s += obs.dt_s
        elif v >= self.tuning.creep_speed_mps or blocker_moving or a_nom <= 0.0:
            self._blocked_s = 0.0

    def _steer(self, obs: Observation, path: Any, v: float, spec: Mapping[str, Any], a: float,
               st: ActorStates, e: int, lane: int, s_m: float) -> float:
        """Pure pursuit; starts, continues or ends a lane change."""
        rm, tun = obs.road_map, self.tuning
        ld = tun.pursuit_gain_s * v + tun.pursuit_min_m
        if self._lc_target >= 0:
            self._lc_t += obs.dt_s
            if lane == self._lc_target or self._lc_t > tun.lane_change_timeout_s or \
                    self._lc_target not in (int(rm.left[lane]), int(rm.right[lane])):
                self._lc_target = -1
        target = path.lane_change_to
        length = float(rm.lane_length_m[lane])
        if self._lc_target < 0 and target >= 0 and 3.0 < s_m < length - 3.0 and \
                self._lane_change_clear(obs, target, a, st, e, lane, s_m):
            self._lc_target, self._lc_t = target, 0.0
        if self._lc_target >= 0:
            _, _, _, s_t = lane_change_pose(rm, lane, s_m, self._lc_target)
            seq = np.asarray(obs.route_lanes)
            point = pursuit_point(rm, seq, self._lc_target, s_t + max(ld, tun.lane_change_min_m))
        else:
            point = pursuit_point(rm, path.lanes, lane, s_m + ld)
        return pure_pursuit(float(st.x[e]), float(st.y[e]), float(st.yaw[e]),
                            float(spec["wheelbase_m"]), float(spec["max_steer_rad"]), point)

    def _lane_change_clear(self, obs: Observation, target: int, a: float, st: ActorStates, e: int,
                           lane: int, s_m: float) -> bool:
        """Whether the ego placed beside itself in `target`, holding `a`, has rho 0 with all."""
        x, y, h, _ = lane_change_pose(obs.road_map, lane, s_m, target)
        moved = st.replace(
            x=st.x.copy(), y=st.y.copy(), yaw=st.yaw.copy(), lane=st.lane.copy())
        moved.x[e], moved.y[e], moved.yaw[e], moved.lane[e] = x, y, h, target
        rows, _ = self._near(moved, e, a)
        route = np.asarray(obs.route_lanes)
        k = np.flatnonzero(route == target)
        ego_path = route[k[0]:] if k.size else np.array([target])
        rho = self._rho(moved.take(rows), np.array([a, max(a, 0.0)]), obs.t_s, ego_path)
        return bool(rho.max() <= 0.0)

    def _pair_force(self, obs: Observation, a: float, steer: float, row_b: int,
                    ego_path: np.ndarray) -> tuple[tuple[float, float, float, float], float, float]:
        """(force on the ego (px, py, yaw, v), constraint margin [m^2], rho [m^2 s]) of the
        (ego, row_b) pair, the ego holding `a` during its reaction time."""
        st, e = obs.states, obs.ego_index
        pair = st.take(np.array([e, row_b]))
        acc = pair.accel.copy()
        acc[0] = a
        pair = pair.replace(accel=acc)
        kind = pair.kind.astype(np.int64)
        brake, wb = self._brake_by_kind[kind], self._wheelbase_by_kind[kind]
        react = self._reaction(2, 0)
        paths = {0: ego_path}
        rho, ga, _ = force(pair, self._lanes, self.config, np.array([[0, 1]]), brake_mps2=brake,
                           wheelbase_m=wb, t0_s=obs.t_s, reaction_s=react, paths=paths)
        rows, _ = procedure_rows(pair, self._lanes, self.config, brake_mps2=brake, t0_s=obs.t_s,
                                 reaction_s=react, paths=paths)
        proc = procedure_control(rows, self._lanes, wb, self.config.blend_m)
        x_a = np.array([[pair.x[0], pair.y[0], pair.yaw[0], pair.speed[0]]])
        margin = constraint_margin(ga[:1], x_a, np.array([[a, steer]]), proc[:1], wb[:1],
                                   self.config.tol)
        f = tuple(float(-g) for g in ga[0])
        return (f[0], f[1], f[2], f[3]), float(margin[0]), float(rho[0])

    def _decision(self, obs: Observation, nominal: Any, a: float, steer: float, index: int,
                  i_nom: int, sel: Selection, rho: np.ndarray, row_b: int, rho_b: float,
                  path: Any, near: np.ndarray, creeping: bool) -> Decision:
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
            step=obs.step, policy=self.name, nominal_accel_mps2=float(nominal.accel_mps2),
            nominal_steer_rad=steer, accel_mps2=a, steer_rad=steer, binding_actor=actor,
            rho=rho_b, force=force_v, margin=margin, rationale=rationale, terms=terms,
        )


def _escapable(st: ActorStates, e: int, rows: np.ndarray, side_escape_mps: float
               ) -> np.ndarray:
    """(M,) bool: actors `rows` whose unavoidable overlap the ego may leave by accelerating
    (least rise) instead of braking: those whose centre lies behind the ego's rear, and, while
    the ego is slower than side_escape_mps [m/s] (a standing start: braking cannot move it out
    of the way), moving ones beside it (more lateral than longitudinal, not ahead of its front)."""
    dx, dy = st.x[rows] - st.x[e], st.y[rows] - st.y[e]
    c, s = math.cos(st.yaw[e]), math.sin(st.yaw[e])
    lon, lat = dx * c + dy * s, -dx * s + dy * c
    half = 0.5 * st.length[e]
    out = lon < -half
    if st.speed[e] < side_escape_mps:
        out |= (np.abs(lat) > np.abs(lon)) & (lon < half) & (st.speed[rows] > 0.5)
    return out


def _direction(st: ActorStates, e: int, row: int) -> str:
    dx, dy = st.x[row] - st.x[e], st.y[row] - st.y[e]
    c, s = math.cos(st.yaw[e]), math.sin(st.yaw[e])
    lon, lat = c * dx + s * dy, -s * dx + c * dy
    if abs(lon) >= abs(lat):
        return "ahead" if lon > 0 else "behind"
    return "to the left" if lat > 0 else "to the right"


def _rationale(obs: Observation, nominal: Any, a: float, row_b: int, rho_b: float,
               terms: Mapping[str, float], sel: Selection, creeping: bool) -> str:
    st, e = obs.states, obs.ego_index
    a_nom = nominal.accel_mps2
    if nominal.held:
        why = f"holding {nominal.stop_dist_m:.1f} m before the junction: its exit is blocked"
    elif nominal.light >= 0:
        light = LightState(nominal.light).name.lower()
        why = f"stopping for {light} in {nominal.stop_dist_m:.1f} m"
    else:
        why = f"tracking {nominal.v_target_mps:.1f} m/s"
    if row_b < 0:
        if abs(a - a_nom) > 1e-6:
            return f"{why}: {a:+.1f} m/s2 (jerk-limited towards nominal {a_nom:+.1f})"
        return f"{why}: {a:+.1f} m/s2, rho = 0 with everyone"
    kind = int(st.kind[row_b])
    name = ActorKind(kind).name.lower() if kind in ActorKind._value2member_map_ else "actor"
    who = (f"{name} #{int(st.id[row_b])}, {terms['gap_m']:.1f} m {_direction(st, e, row_b)}, "
           f"closing at {terms['closing_mps']:.1f} m/s")
    if creeping:
        return f"creeping at {a:+.1f} m/s2 past stopped {who} (rho = {rho_b:.2f} m2s)"
    verb = "braked" if a < min(a_nom, 0.0) - 1e-6 else ("accelerated" if a > a_nom + 1e-6
                                                        else "held")
    if abs(a - a_nom) <= 1e-6:
        return f"{why}: {a:+.1f} m/s2 as nominal, rho = {rho_b:.2f} m2s with {who}"
    if sel.admissible.sum() == 1 and a <= -float(
            obs.vehicle_specs[str(int(st.kind[e]))]["max_brake_mps2"]) + 1e-6 and rho_b > 0:
        return (f"safety procedure: full brake at {a:+.1f} m/s2 instead of {a_nom:+.1f}, the "
                f"overlap cannot be avoided: rho = {rho_b:.2f} m2s with {who}")
    if not sel.admissible.any():
        return (f"{verb} at {a:+.1f} m/s2 instead of {a_nom:+.1f} (least rise, every candidate "
                f"raises rho): rho = {rho_b:.2f} m2s with {who}")
    return f"{verb} at {a:+.1f} m/s2 instead of {a_nom:+.1f}: rho = {rho_b:.2f} m2s with {who}"
