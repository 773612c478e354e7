"""`SffPolicy`: the per-step composition of the SFF policy's rules (see the package docstring)."""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from sffaudit.errors import CheckpointError, ConfigError
from sffaudit.log import ActorKind, ActorStates, Decision, VehicleSpec
from sffaudit.paths import shipped_predictor
from sffaudit.policies.base import Observation
from sffaudit.policies.sff.creep import blocked_time, creep_step
from sffaudit.policies.sff.cutin import with_ghosts
from sffaudit.policies.sff.dodge import NO_MEMORY, Dodge, dodge_step, offset_point
from sffaudit.policies.sff.junction import held_nominal
from sffaudit.policies.sff.lane_change import lane_change_clear
from sffaudit.policies.sff.lateral import (
    lane_change_s,
    pure_pursuit,
    pursuit_point,
)
from sffaudit.policies.sff.nominal import Nominal, RoutePath, YellowMemory, nominal_accel
from sffaudit.policies.sff.plan import Plan, hold_choice, plan_step
from sffaudit.policies.sff.potential import EgoPotential
from sffaudit.policies.sff.rationale import (
    NO_FORCE,
    binding_row,
    pair_force,
    pair_terms,
    rationale,
)
from sffaudit.policies.sff.score import GridSpec, Prepared, prepare_step, score_step
from sffaudit.policies.sff.select import SelectResult, StepMemory, grid_inputs, select_step
from sffaudit.policies.sff.tables import MOVING_MPS, Actors, Bodies, Ego, RoadTables
from sffaudit.policies.sff.tuning import SffTuning
from sffaudit.sff import LaneTable, SffConfig, build_lane_table
from sffaudit.sff.fast import state_columns

DEFAULT_SFF = {"margin_m": 0.6}
# The trained checkpoint that ships with the package.


class SffPolicy:
    """The SFF driving policy. Parameters (all JSON-able, kept in `self.params`):

    sff: SffConfig fields of the ego-vs-others potential (the ego's expanded margin_m among
    them; default margin_m 0.6 m); ego_reaction_s / other_reaction_s [s]; brake: "max" or
    "comfort", the vehicle_specs brake of every actor's safety procedure; claimed_sets:
    "procedure" (the hand-written safety procedure) or "predictor" (the other actors' claims
    from the learned predictor, `predictor_path`, by default the shipped checkpoint; the ego's
    own claim stays its braking procedure; `predictor_every_s` [s]: how often it infers (0.5:
    the same arrivals and hard brakes as 0.2 on tuning seeds at 0.4 of the inference cost),
    `PredictorClaims`); any `SffTuning` field.
    """

    name = "sff"

    def __init__(
        self,
        sff: Mapping[str, Any] | None = None,
        ego_reaction_s: float = 1.0,
        other_reaction_s: float = 0.5,
        brake: str = "max",
        claimed_sets: str = "procedure",
        predictor_path: str | None = None,
        predictor_every_s: float = 0.5,
        **tuning: Any,
    ) -> None:
        if claimed_sets not in ("procedure", "predictor"):
            raise ConfigError(
                f"sff policy: claimed_sets is {claimed_sets!r}; use 'procedure' or 'predictor'."
            )
        if claimed_sets == "predictor" and predictor_path is None:
            predictor_path = str(shipped_predictor())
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
        for name, value in (
            ("ego_reaction_s", ego_reaction_s),
            ("other_reaction_s", other_reaction_s),
        ):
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
            **({"predictor_every_s": float(predictor_every_s)} if claimed_sets == "predictor"
               else {}),
            **dataclasses.asdict(self.tuning),
        }
        self.claimed_sets = claimed_sets
        self.predictor_path = predictor_path
        self.predictor_every_s = float(predictor_every_s)
        self._rules = self.tuning.rule_params(self.config, ego_reaction_s, other_reaction_s)
        self._predictor: Any = None
        self._lanes: LaneTable | None = None
        self._map_id = -1

    # ------------------------------------------------------------------ setup
    def reset(self, obs: Observation) -> None:
        rm = obs.road_map
        if self._lanes is None or self._map_id != id(rm):
            from simulator.lanes import LaneGeometry

            self._lanes = build_lane_table(rm, self.config.lane_step_m, self.config.path_lanes)
            self._road = RoadTables.build(rm, LaneGeometry.of(rm))
            self._map_id = id(rm)
            if self.claimed_sets == "predictor":
                from sffaudit.predictor.online import PredictorClaims

                self._predictor = PredictorClaims(
                    self.predictor_path, rm, obs.vehicle_specs, self.predictor_every_s
                )
        specs = obs.vehicle_specs
        kinds = [int(k) for k in specs]
        size = max(max(kinds), int(ActorKind.OTHER)) + 1
        key = "max_brake_mps2" if self.brake == "max" else "comfort_brake_mps2"
        self._brake_by_kind = np.full(size, 6.0)  # the audit's default for undescribed kinds
        self._wheelbase_by_kind = np.full(size, 2.8)
        for k in kinds:
            self._brake_by_kind[k] = float(specs[str(k)][key])
            self._wheelbase_by_kind[k] = float(specs[str(k)]["wheelbase_m"])
        self._potential = EgoPotential(
            self._lanes,
            self.config,
            self._brake_by_kind,
            self.ego_reaction_s,
            self.other_reaction_s,
            self._predictor,
        )
        self._memory = StepMemory(np.zeros(0, dtype=np.int64), np.zeros(0), 0.0)
        self._lc_clear = functools.partial(
            lane_change_clear, self._potential, self._rules, self._brake_by_kind
        )
        self._yellow = YellowMemory(-1, False)
        self._ego_key: tuple[int, int] | None = None
        self._lc_target = -1
        self._lc_t = 0.0
        self._blocked_s = 0.0
        self._dodge = NO_MEMORY

    # ------------------------------------------------------------------ decide
    def decide(self, obs: Observation) -> Decision:
        if self._lanes is None or self._map_id != id(obs.road_map):
            self.reset(obs)
        st_obs, e, tun, rules = obs.states, obs.ego_index, self.tuning, self._rules
        ego, spec = self._ego(obs, e)
        self._potential.refresh(st_obs, e, obs.t_s, obs.lights)
        actors = Actors.of(st_obs, obs.lane_s_m, obs.next_connector)
        v = float(st_obs.speed[e])
        lane = int(st_obs.lane[e])
        s_m = float(obs.lane_s_m[e])
        plan = plan_step(
            self._road,
            rules,
            actors,
            ego,
            obs.lights.state,
            np.asarray(obs.route_lanes),
            s_m,
            int(obs.destination[0]),
            tun.lookahead_m,
            self._yellow,
            self._potential.gate_inputs(st_obs, obs.t_s),
            s_m + (tun.pursuit_gain_s * v + tun.pursuit_min_m),
        )
        path, self._yellow = plan.path, plan.yellow
        st, src = with_ghosts(st_obs, plan.ghosts)
        nominal = self._nominal(obs, plan, ego, actors)
        a_nom = nominal.accel_mps2
        jerk_step = tun.jerk_mps3 * obs.dt_s
        prev = self._memory.accel_mps2
        if v < 0.05:  # at standstill a brake command is only a hold: release it at once
            prev = max(prev, 0.0)
            self._memory = self._memory._replace(accel_mps2=prev)
        inputs = grid_inputs(
            a_nom, prev, ego.max_brake_mps2, ego.max_accel_mps2, jerk_step, tun.n_coarse
        )
        gs = GridSpec(*inputs, nominal.light, tun.light_caps_accel)
        creep = self._blocked_s >= tun.creep_after_s and v < tun.creep_speed_mps
        prep, rho_all, sel = self._score(obs, gs, st, e, path)
        grid, near = prep.grid, prep.near
        rows = near.rows
        rho = rho_all[:-1, 1:]
        index, creeping, hit_ids, hit_rho = sel.index, False, sel.hit_ids, sel.hit_rho
        if creep and a_nom > 0 and grid[index] <= 0.0:
            creep_at = (self._potential, obs.t_s, path.lanes, tun.creep_accel_mps2, obs.lights)
            index, creeping, hit_ids, hit_rho = creep_step(st, rows, grid, rho, sel, *creep_at)
        a = float(grid[index])
        dodge, self._dodge = dodge_step(
            obs, st, rows, rho[index], rho[prep.nominal_index], sel.binding, a, a_nom, path.lanes,
            self._potential, tun,
            self._dodge, lambda nb: self._lc_clear(obs, nb, a, st, e, lane, s_m),
        )
        steer = self._steer(obs, plan, v, spec, a, st_obs, e, lane, s_m, dodge)
        binder = None if sel.binding < 0 else bool(st.speed[rows[sel.binding + 1]] > MOVING_MPS)
        self._blocked_s = blocked_time(
            self._blocked_s, obs.dt_s, v, a_nom, a, binder, tun.creep_speed_mps
        )
        self._memory = StepMemory(hit_ids, hit_rho, a)
        terms = {
            "rho_nominal": sel.rho_nominal,
            "rise": float(sel.rise[index]),
            "n_admissible": float(sel.n_admissible),
            "n_near": float(near.n_within),
            **dodge.terms(),
        }
        row_b, rho_b = binding_row(rows, src, rho[index], sel.binding, terms)
        if row_b >= 0:  # the same pair under the nominal candidate (the rationale cites it)
            _, rho_nom = binding_row(rows, src, rho[prep.nominal_index], sel.binding, {})
            terms["rho_binding_nominal"] = rho_nom
        return self._decision(obs, nominal, a, steer, ego, row_b, rho_b, path, creeping, terms)

    # ------------------------------------------------------------------ pieces
    def _score(
        self, obs: Observation, gs: GridSpec, st: ActorStates, e: int, path: RoutePath
    ) -> tuple[Prepared, np.ndarray, SelectResult]:
        """(candidates and rows, rho_all (C + 1, R) [m^2 s], selection) of the ego (row e of
        `st`, ghosts included) on `path`: one kernel call for the hand-written claims
        (`score.score_step`); the learned claims, or a row off the lane table, take the
        potential from `EgoPotential.candidates` between `prepare_step` and `select_step`."""
        bodies, rules, memory = Bodies.of(st), self._rules, self._memory
        if self._predictor is None:
            tables = self._potential.tables
            scored = score_step(
                gs, e, bodies, state_columns(st), tables, path.lanes, obs.t_s, memory, rules
            )
            if not scored.pending:
                return scored.prepared, scored.rho_all, scored.select
        prep = prepare_step(gs, e, bodies, self._potential.tables.brake_by_kind, rules)
        rows = prep.near.rows
        rho_all = self._potential.candidates(st, rows, prep.accels, obs.t_s, path.lanes, obs.lights)
        sel = select_step(
            prep.grid, prep.nominal_index, rho_all, rows, bodies, memory, gs.jerk_step_mps2, rules
        )
        return prep, rho_all, sel

    def _ego(self, obs: Observation, e: int) -> tuple[Ego, VehicleSpec]:
        """The ego's `Ego` and `VehicleSpec` (row e), kept while its kind and specs stay."""
        key = (id(obs.vehicle_specs), int(obs.states.kind[e]))
        if self._ego_key != key:
            spec = obs.spec(key[1])
            self._ego_cache, self._ego_key = (Ego.of(e, spec), spec), key
        ego, spec = self._ego_cache
        return (ego if ego.row == e else ego._replace(row=int(e))), spec

    def _nominal(self, obs: Observation, plan: Plan, ego: Ego, actors: Actors) -> Nominal:
        """The plan's nominal with its junction hold (`held_nominal`); a gate the kernel left
        undecided (a gate row off the lane table) is decided here with the projecting path."""
        nom, hold_m, rule = plan.nominal, plan.hold_m, plan.rule
        if plan.gate_pending:
            blocked = self._potential.gate_blocked(
                obs.states,
                plan.hold.gate_rows,
                max(nom.accel_mps2, 0.0),
                obs.t_s,
                self._rules.entry_reaction_s,
                plan.path.lanes,
                obs.lights,
            )
            hold_m, rule = hold_choice(plan.hold, blocked)
            if math.isfinite(hold_m):
                road, lights, go = self._road, obs.lights.state, plan.yellow.go
                nom = nominal_accel(plan.path, road, lights, actors, ego, go, self._rules, hold_m)
        return held_nominal(nom, hold_m, rule, float(actors.speed[ego.row]), self._rules)

    def _steer(
        self,
        obs: Observation,
        plan: Plan,
        v: float,
        spec: VehicleSpec,
        a: float,
        st: ActorStates,
        e: int,
        lane: int,
        s_m: float,
        dodge: Dodge,
    ) -> float:
        """Pure pursuit (`lateral`); starts, continues or ends a lane change (the route's, or
        a dodge into a free neighbouring lane, `dodge`). Along the path the pursuit point is
        the plan's (`plan.plan_step`, the same lookahead), moved sideways by an in-lane dodge."""
        path = plan.path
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
        if dodge.lane >= 0 and self._lc_target != dodge.lane:  # clear: tested by the rule
            self._lc_target, self._lc_t = dodge.lane, 0.0
        target = path.lane_change_to
        length = float(rm.lane_length_m[lane])
        if (
            self._lc_target < 0
            and target >= 0
            and 3.0 < s_m < length - 3.0
            and self._lc_clear(obs, target, a, st, e, lane, s_m)
        ):
            self._lc_target, self._lc_t = target, 0.0
        if self._lc_target >= 0:
            s_t = lane_change_s(rm, lane, s_m, self._lc_target)
            seq, lane_p = np.asarray(obs.route_lanes), self._lc_target
            s_p = s_t + max(ld, tun.lane_change_min_m)
            point = pursuit_point(self._road, seq, lane_p, s_p)
        else:
            point = offset_point(plan.pursuit_xy, float(st.x[e]), float(st.y[e]), dodge.offset_m)
        return pure_pursuit(
            float(st.x[e]),
            float(st.y[e]),
            float(st.yaw[e]),
            float(spec.wheelbase_m),
            float(spec.max_steer_rad),
            point,
        )

    def _decision(
        self,
        obs: Observation,
        nominal: Nominal,
        a: float,
        steer: float,
        ego: Ego,
        row_b: int,
        rho_b: float,
        path: RoutePath,
        creeping: bool,
        terms: dict[str, float],
    ) -> Decision:
        """The Decision: `terms` arrives with rho_nominal, rise, n_admissible, n_near (and the
        cut-in terms when a ghost binds)."""
        st, e = obs.states, obs.ego_index
        terms["v_target_mps"] = nominal.v_target_mps
        terms["stop_dist_m"] = nominal.stop_dist_m if math.isfinite(nominal.stop_dist_m) else -1.0
        terms["creep"] = float(creeping)
        terms["lane_change_to"] = float(self._lc_target)
        terms["force_computed"] = 0.0
        force_v: tuple[float, float, float, float] = NO_FORCE
        margin = 0.0
        actor = int(st.id[row_b]) if row_b >= 0 else -1
        if row_b >= 0:
            terms.update(pair_terms(st, e, row_b))
            if self.tuning.with_force and rho_b > 0.0:
                force_v, margin, _ = pair_force(
                    obs,
                    self._lanes,
                    self.config,
                    a,
                    steer,
                    row_b,
                    path.lanes,
                    self._brake_by_kind,
                    self._wheelbase_by_kind,
                    self._potential.reaction(2),
                )
                terms["force_computed"] = 1.0
        why = rationale(obs, nominal, a, row_b, rho_b, terms, ego.max_brake_mps2, creeping)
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
            rationale=why,
            terms=terms,
        )


__all__ = ["SelectResult", "SffPolicy", "SffTuning"]
