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

Crossing and oncoming traffic claims along its lanes through the connectors; a few rules on
top (documented on `SffTuning`) cover what claims that assume braking cannot foresee:
- junction holds (`_box_hold`): a blocked exit, a light runner or the entry gate hold the ego
  at the entry; a too-short gap to traffic with the way (timed from its speed, and from its
  acceleration when it moves off on green) makes the ego enter on green and wait before the
  conflict zone, as a left-turner does, instead of losing the phase at the line;
- cut-in ghosts (`sff_cutin`): an actor that signals a lane change onto the ego's path also
  claims the lane it moves into, so the ego yields before the actor swings across;
- escapes: an unavoidable overlap with an actor behind the ego, or (crossing escape) with one
  coming at its side while its front is already in that actor's corridor, is left by the
  least rise (accelerating out of the way), never by driving across a red or yellow line;
- against deadlock a bounded creep rule lets a stopped ego creep forward slowly when only
  STOPPED actors block it and its creeping claim stays clear of them with the audit-size
  margin.

Speed: the per-step rules run as numba kernels over the observation's arrays (`sff_kernels`),
the potential as one kernel call over the rows near the ego (`sffaudit.sff.ego_rho_for_rows`);
`SffReferencePolicy` (sff_reference.py) keeps the same rules in numpy and decides identically.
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
from sffaudit.policies import sff_kernels as kernels
from sffaudit.policies.base import Observation
from sffaudit.policies.sff_cutin import cut_in_ghosts
from sffaudit.policies.sff_lateral import lane_change_pose, lane_change_s, pure_pursuit
from sffaudit.policies.sff_nominal import Nominal, NominalParams, RoutePath
from sffaudit.policies.sff_select import Selection, candidate_grid
from sffaudit.sff import (
    LaneTable,
    SffConfig,
    build_lane_table,
    constraint_margin,
    ego_rho_for_accels,
    ego_rho_for_rows,
    force,
    procedure_control,
    procedure_rows,
)

DEFAULT_SFF = {"margin_m": 0.6}
# Deceleration [m/s^2] that shapes the approach to a gap-rule waiting point (`held_nominal`).
WAIT_APPROACH_MPS2 = 1.0
# What a junction hold says after "holding X m" in a rationale, by rule (`SffPolicy._box_hold`).
HOLD_REASONS = {
    "box": "before the junction: its exit is blocked",
    "runner": "before the junction: a light runner is coming",
    "gate": "before the junction: crossing traffic claims the way",
    "gap": "before a conflict zone: yielding to traffic that reaches it first",
}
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
    (0: off). cross_escape_sin: the same for a moving actor whose heading crosses the ego's at
    an angle with |sin| above this while the ego's front is already in its corridor (it comes
    at the ego's side, braking leaves the ego in its way; 0: off). light_caps_accel: while the
    nominal stops for a red or yellow light no candidate exceeds it (the potential may ask for
    more braking, never for running the light: a car closing from behind is not escaped
    across the stop line). entry_reaction_s [s] and
    entry_heading_rad [rad]: gap acceptance before a junction, see
    `SffReferencePolicy._entry_gate_blocked` (0 s: off); runner_horizon_s [s] and
    runner_brake_mps2 [m/s^2]: hold before a junction a light runner approaches, see
    `SffReferencePolicy._runner_coming` (0 s: off); gap_margin_s [s] and gap_accel_mps2
    [m/s^2]: gap acceptance from the others' next connectors, see
    `SffReferencePolicy._gap_clash` (< 0: off); gap_start_accel_mps2 [m/s^2]: the gap rule
    times an actor accelerating harder than this with its acceleration, and counts it from a
    standing start (< 0: every actor at constant speed, from 1 m/s). cut_in_cue_rad [rad]:
    ghosts of actors signalling a lane change onto the ego's path, see `sff_cutin` (< 0: off).
    Nominal speed and light handling: see `NominalParams`.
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
    gap_start_accel_mps2: float = 0.3
    cut_in_cue_rad: float = 0.01
    cross_escape_sin: float = 0.3
    light_caps_accel: bool = True

    def __post_init__(self) -> None:
        if not 0.0 <= self.decay <= 1.0:
            raise ConfigError(f"sff policy: decay is {self.decay}; give a value in [0, 1].")
        if self.jerk_mps3 <= 0 or self.n_coarse < 2:
            raise ConfigError("sff policy: jerk_mps3 must be > 0 and n_coarse >= 2.")

    def nominal(self) -> NominalParams:
        return NominalParams(
            self.speed_gain_per_s,
            self.curve_brake_frac,
            self.stop_brake_frac,
            self.stop_gap_m,
            self.lookahead_m,
        )


@dataclass(frozen=True)
class _MapTables:
    """Per-map arrays the kernels take, built once per road map (L lanes, P vertices): lane
    graph (succ_start (L+1,), succ, left, right), lane_len_m (L,), toward (L, L) (LaneGeometry),
    speed limits vlim (L,) and vlim_sq (L,) squared by Python as `nominal_accel` does, junction
    (L,), signal_junction (G,), conflict / zone_in / zone_out (L, L) (LaneGeometry), and the
    centre lines as `RoadMap.pose_at` reads them (lane_start, points, s_vertex, s_global)."""

    succ_start: np.ndarray
    succ: np.ndarray
    left: np.ndarray
    right: np.ndarray
    lane_len_m: np.ndarray
    toward: np.ndarray
    vlim: np.ndarray
    vlim_sq: np.ndarray
    junction: np.ndarray
    signal_junction: np.ndarray
    conflict: np.ndarray
    zone_in: np.ndarray
    zone_out: np.ndarray
    lane_start: np.ndarray
    points: np.ndarray
    s_vertex: np.ndarray
    s_global: np.ndarray

    @classmethod
    def build(cls, rm: Any, geom: Any) -> _MapTables:
        c = np.ascontiguousarray
        vlim = c(rm.speed_limit_mps, dtype=np.float64)
        return cls(
            succ_start=c(rm.succ_start), succ=c(rm.succ), left=c(rm.left), right=c(rm.right),
            lane_len_m=c(rm.lane_length_m), toward=c(geom.toward), vlim=vlim,
            vlim_sq=np.array([float(v) ** 2 for v in vlim]), junction=c(rm.junction),
            signal_junction=c(rm.signal_junction), conflict=c(geom.conflict),
            zone_in=c(geom.zone_in), zone_out=c(geom.zone_out), lane_start=c(rm.lane_start),
            points=c(rm.points), s_vertex=c(rm.s),
            s_global=c(rm._s_global),  # what pose_at searches
        )  # fmt: skip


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

    def __init__(
        self,
        sff: Mapping[str, Any] | None = None,
        ego_reaction_s: float = 1.0,
        other_reaction_s: float = 0.5,
        brake: str = "max",
        claimed_sets: str = "procedure",
        predictor_path: str | None = None,
        **tuning: Any,
    ) -> None:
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
            self._geom = LaneGeometry.of(rm)
            self._toward = self._geom.toward
            self._stop_s = np.full(rm.n_lanes, -1.0)
            self._stop_signal = np.zeros(rm.n_lanes, dtype=np.int64)
            self._stop_s[rm.stop_lane] = rm.stop_s
            self._stop_signal[rm.stop_lane] = np.maximum(rm.stop_signal, 0)
            self._map_id = id(rm)
            self._tables = _MapTables.build(rm, self._geom)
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

    # ------------------------------------------------------------------ decide
    def decide(self, obs: Observation) -> Decision:
        if self._lanes is None or self._map_id != id(obs.road_map):
            self.reset(obs)
        st_obs, e, tun, tab = obs.states, obs.ego_index, self.tuning, self._tables
        self._lights = obs.lights
        spec = obs.vehicle_specs[str(int(st_obs.kind[e]))]
        v = float(st_obs.speed[e])
        lane = int(st_obs.lane[e])
        s_m = float(obs.lane_s_m[e])
        lanes, starts, lc = kernels.route_path(
            tab.succ_start, tab.succ, tab.left, tab.right, tab.lane_len_m, tab.toward,
            np.asarray(obs.route_lanes), lane, s_m, int(obs.destination[0]), tun.lookahead_m,
            self.config.path_lanes,
        )  # fmt: skip
        path = RoutePath(lanes, starts, lc)
        st, src = self._with_ghosts(obs, path)
        nominal = self._nominal(obs, path, v, spec)
        a_nom = nominal.accel_mps2
        jerk_step = tun.jerk_mps3 * obs.dt_s
        if v < 0.05:  # at standstill a brake command is only a hold: release it at once
            self._prev_accel = max(self._prev_accel, 0.0)
        grid, i_nom = self._candidates(a_nom, spec, jerk_step)
        if tun.light_caps_accel and nominal.light >= 0:  # no escape past a red/yellow line
            grid = grid[: i_nom + 1]
        creep = self._blocked_s >= tun.creep_after_s and v < tun.creep_speed_mps
        accels = np.append(grid, st.accel[e])
        rows, n_near = self._near(st, e, float(accels.max()))
        rho_all = self._rho(st, rows, accels, obs.t_s, path.lanes)
        rho = rho_all[:-1, 1:]
        index, adm, rise, target, binding, smoothed, hit_ids, hit_rho, rho_nom, n_adm = (
            kernels.select_step(
                grid, i_nom, rho_all, rows, e, st.id, st.x, st.y, st.yaw, st.speed, st.length,
                st.width, self._prev_ids, self._prev_rho, self._prev_accel, jerk_step, tun.decay,
                self.config.tol, tun.side_escape_mps, tun.cross_escape_sin,
            )
        )  # fmt: skip
        sel = Selection(index, adm, rise, target, binding, smoothed)
        creeping = False
        if creep and a_nom > 0 and grid[index] <= 0.0:
            index, creeping = self._creep_index(obs, st, rows, grid, rho, sel, path.lanes)
            if creeping:  # the positive pairs of the creeping candidate instead
                ids = st.id[rows[1:]]
                hit = rho[index] > 0.0
                order = np.argsort(ids[hit])
                hit_ids, hit_rho = ids[hit][order], rho[index][hit][order]
        a = float(grid[index])
        self._prev_ids, self._prev_rho = hit_ids, hit_rho
        steer = self._steer(obs, path, v, spec, a, st_obs, e, lane, s_m)
        self._update_blocked(obs, v, a_nom, a, sel, rows, st)
        self._prev_accel = a
        terms = {
            "rho_nominal": rho_nom,
            "rise": float(sel.rise[index]),
            "n_admissible": float(n_adm),
            "n_near": float(n_near),
        }
        row_b, rho_b = _binding(rows, src, rho[index], sel.binding, terms)
        return self._decision(obs, nominal, a, steer, sel, row_b, rho_b, path, creeping, terms)

    def _with_ghosts(
        self, obs: Observation, path: RoutePath
    ) -> tuple[ActorStates, np.ndarray | None]:
        """The observation's states with the cut-in ghosts appended (`sff_cutin`), and the
        real row of every row (None: no ghost, every row is its own)."""
        st = obs.states
        if self.tuning.cut_in_cue_rad < 0.0:
            return st, None
        return cut_in_ghosts(
            st, obs.ego_index, obs.road_map, obs.lane_s_m, path.lanes, self.tuning.cut_in_cue_rad
        )

    # ------------------------------------------------------------------ pieces
    def _nominal(
        self, obs: Observation, path: RoutePath, v: float, spec: Mapping[str, Any]
    ) -> Nominal:
        """Nominal command, with the yellow-light decision taken once per approach and the
        junction hold (`_box_hold`)."""
        st, e, tun, tab = obs.states, obs.ego_index, self.tuning, self._tables
        length = float(st.length[e])
        comfort = float(spec["comfort_brake_mps2"])
        lights = obs.lights.state
        self._yellow_lane, self._go_on_yellow = kernels.yellow_update(
            path.lanes, path.start_m, self._stop_s, self._stop_signal, lights,
            self._yellow_lane, self._go_on_yellow, v, length, tun.stop_gap_m, comfort,
        )  # fmt: skip
        args = (
            path.lanes, path.start_m, tab.vlim, tab.vlim_sq, self._stop_s, self._stop_signal,
            lights, v, length, float(spec["max_accel_mps2"]), comfort,
            float(spec["max_brake_mps2"]), self._go_on_yellow, tun.speed_gain_per_s,
            tun.curve_brake_frac, tun.stop_brake_frac, tun.stop_gap_m,
        )  # fmt: skip
        nom = kernels.nominal_accel(*args, math.inf)
        hold_m, reason = self._box_hold(obs, path, nom[0])
        if math.isfinite(hold_m):
            nom = kernels.nominal_accel(*args, hold_m)
        return held_nominal(Nominal(*nom), hold_m, reason, v, tun)

    def _box_hold(
        self, obs: Observation, path: RoutePath, a_nom: float
    ) -> tuple[float, str]:
        """(front bumper to where the ego must hold [m], why: the rest of the rationale after
        "holding X m"), (inf, "") when it need not. At the entry of the next junction on the
        path (before it is inside) when: it could not clear the box (a slow actor on the
        connector, or no room for the ego plus `box_room_m` behind the last slow actor at the
        start of the exit lane; off when box_room_m < 0), a light runner approaches (see
        `SffTuning`, runner_*), or the entry gate: the ego's claim with the longer reaction time
        entry_reaction_s (holding max(a_nom, 0); long enough to cross the junction) overlaps
        the claim of a moving actor crossing or oncoming (heading differs by more than
        entry_heading_rad, not on the ego's path); these two only where a comfortable stop
        before the entry is still possible. Else, before the junction or inside it, at the
        start of the first conflict zone on the ego's connector whose gap is too short
        (gap_*): the ego enters on green and waits there, as a left-turner does, if it can
        still stop there (at its maximum braking: a clash is worth a firm stop).
        `SffReferencePolicy` spells every rule out in numpy; `sff_kernels.junction_hold` runs
        them."""
        st, e, tun, tab = obs.states, obs.ego_index, self.tuning, self._tables
        spec = obs.vehicle_specs[str(int(st.kind[e]))]
        comfort_mps2 = float(spec["comfort_brake_mps2"])
        d_entry, rule, gate, d_wait = kernels.junction_hold(
            path.lanes, path.start_m, a_nom, e, st.speed, st.accel, st.yaw, st.length, st.lane,
            obs.lane_s_m, obs.next_connector, obs.lights.state, tab.junction,
            tab.signal_junction, tab.lane_len_m, self._stop_s, self._stop_signal, tab.conflict,
            tab.zone_in, tab.zone_out, comfort_mps2, tun.stop_gap_m, tun.box_room_m,
            tun.box_slow_mps, tun.entry_reaction_s, tun.entry_heading_rad, tun.runner_horizon_s,
            tun.runner_brake_mps2, tun.gap_margin_s, tun.gap_accel_mps2, tab.vlim,
            tun.gap_start_accel_mps2, float(spec["max_brake_mps2"]),
        )  # fmt: skip
        if rule == kernels.HOLD_BOX:
            return d_entry, HOLD_REASONS["box"]
        if rule == kernels.HOLD_RUNNER:
            return d_entry, HOLD_REASONS["runner"]
        if gate.shape[0]:  # the entry gate: the ego's long-reaction claim against crossers
            rho = ego_rho_for_rows(
                st, gate, self._lanes, self.config, accels_mps2=np.array([max(a_nom, 0.0)]),
                brake_by_kind=self._brake_by_kind, t0_s=obs.t_s,
                ego_reaction_s=tun.entry_reaction_s, other_reaction_s=self.other_reaction_s,
                ego_path=path.lanes,
            )  # fmt: skip
            if rho.max() > 0.0:
                return d_entry, HOLD_REASONS["gate"]
        if math.isfinite(d_wait):
            return d_wait, HOLD_REASONS["gap"]
        return math.inf, ""

    def _candidates(
        self, a_nom: float, spec: Mapping[str, Any], jerk_step: float
    ) -> tuple[np.ndarray, int]:
        """`sff_select.candidate_grid` (the kernel, or the reference where it cannot decide)."""
        lo, hi = float(spec["max_brake_mps2"]), float(spec["max_accel_mps2"])
        nom = min(max(a_nom, -lo), hi)
        grid, i_nom, ok = kernels.candidate_grid(
            a_nom, self._prev_accel, lo, hi, jerk_step, self.tuning.n_coarse, round(nom, 6)
        )
        if not ok:
            return candidate_grid(a_nom, self._prev_accel, lo, hi, jerk_step, self.tuning.n_coarse)
        return grid, i_nom

    def _reaction(self, n: int, ego_row: int) -> np.ndarray:
        react = np.full(n, self.other_reaction_s)
        react[ego_row] = self.ego_reaction_s
        return react

    def _near(self, st: ActorStates, e: int, a_max: float) -> tuple[np.ndarray, int]:
        """Rows (ego first) whose claims may reach the ego's under any candidate (the ego
        holding up to a_max [m/s^2] during its reaction), and the number of actors within the
        prune radius. Conservative: a pair dropped here has rho 0."""
        return kernels.near_rows(
            e, a_max, st.x, st.y, st.speed, st.accel, st.length, st.width, st.kind,
            self._brake_by_kind, self.ego_reaction_s, self.other_reaction_s,
            self.config.margin_m, self.config.prune_radius_m, self.tuning.prune_slack_m,
        )  # fmt: skip

    def _rho(
        self,
        st: ActorStates,
        rows: np.ndarray,
        accels: np.ndarray,
        t0_s: float,
        ego_path: np.ndarray,
    ) -> np.ndarray:
        """rho (C, R) of the ego (row rows[0] of `st`) with every row of `rows` per candidate
        acceleration `accels` (C,)."""
        if rows.shape[0] == 1:
            return np.zeros((accels.shape[0], 1))
        if kernels.same_as_chain(
            self._lanes.chain, self._lanes.n_lanes, int(st.lane[rows[0]]), ego_path
        ):
            ego_path = None  # the default chain IS the route: same claim, cheaper call
        if self._predictor is not None:  # the others' claims from the learned predictor
            sub = st.take(rows)
            return self._predictor.rho_for_accels(
                sub, self._lanes, self.config, ego_row=0, accels_mps2=accels,
                brake_mps2=self._brake_by_kind[sub.kind.astype(np.int64)], t0_s=t0_s,
                reaction_s=self._reaction(sub.n, 0), ego_path=ego_path,
                lights=self._lights.state, light_ids=self._lights.ids,
            )  # fmt: skip
        return ego_rho_for_rows(
            st, rows, self._lanes, self.config, accels_mps2=accels,
            brake_by_kind=self._brake_by_kind, t0_s=t0_s, ego_reaction_s=self.ego_reaction_s,
            other_reaction_s=self.other_reaction_s, ego_path=ego_path,
        )  # fmt: skip

    def _steer(
        self,
        obs: Observation,
        path: RoutePath,
        v: float,
        spec: Mapping[str, Any],
        a: float,
        st: ActorStates,
        e: int,
        lane: int,
        s_m: float,
    ) -> float:
        """Pure pursuit; starts, continues or ends a lane change."""
        rm, tun, tab = obs.road_map, self.tuning, self._tables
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
            s_t = lane_change_s(rm, lane, s_m, self._lc_target)
            seq, lane_p, s_p = (
                np.asarray(obs.route_lanes),
                self._lc_target,
                s_t + max(ld, tun.lane_change_min_m),
            )
        else:
            seq, lane_p, s_p = path.lanes, lane, s_m + ld
        point = kernels.pursuit_point(
            tab.succ_start,
            tab.succ,
            tab.lane_len_m,
            tab.lane_start,
            tab.points,
            tab.s_vertex,
            tab.s_global,
            seq,
            lane_p,
            s_p,
        )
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
        rho = self._rho(moved, rows, np.array([a, max(a, 0.0)]), obs.t_s, ego_path)
        return bool(rho.max() <= 0.0)

    def _creep_index(
        self,
        obs: Observation,
        st: ActorStates,
        rows: np.ndarray,
        grid: np.ndarray,
        rho: np.ndarray,
        sel: Selection,
        ego_path: np.ndarray,
    ) -> tuple[int, bool]:
        """Bounded creep: the smallest candidate >= creep_accel whose rise comes only from
        stopped actors (never from a moving one) and whose claim, with the audit-size footprint
        margin (SffConfig's default), overlaps nobody's; (index, True) or the selection's own.
        `st`: the states `rows` index (the observation's, cut-in ghosts appended)."""
        moving = st.speed[rows[1:]] > 0.2
        ok = np.flatnonzero(grid >= self.tuning.creep_accel_mps2 - 1e-9)
        if ok.size == 0:
            return sel.index, False
        i = int(ok[0])
        excess = np.maximum(rho[i] - sel.target - self.config.tol, 0.0)
        if np.any(excess[moving] > 0.0):
            return sel.index, False
        small = dataclasses.replace(
            self.config, margin_m=min(SffConfig().margin_m, self.config.margin_m)
        )
        sub = st.take(rows)
        rho_small = ego_rho_for_accels(
            sub,
            self._lanes,
            small,
            ego_row=0,
            accels_mps2=grid[i : i + 1],
            brake_mps2=self._brake_by_kind[sub.kind.astype(np.int64)],
            t0_s=obs.t_s,
            reaction_s=self._reaction(sub.n, 0),
            ego_path=ego_path,
        )
        if rho_small.max() > 0.0:
            return sel.index, False
        return i, True

    def _update_blocked(
        self,
        obs: Observation,
        v: float,
        a_nom: float,
        a: float,
        sel: Selection,
        rows: np.ndarray,
        st: ActorStates,
    ) -> None:
        """Time the ego has been stopped while the nominal wanted to go and only stopped
        actors held it (reset by any motion or a moving blocker)."""
        blocker_moving = sel.binding >= 0 and st.speed[rows[sel.binding + 1]] > 0.2
        if v < 0.2 and a_nom > 0.0 and a <= 0.0 and sel.binding >= 0 and not blocker_moving:
            self._blocked_s += obs.dt_s
        elif v >= self.tuning.creep_speed_mps or blocker_moving or a_nom <= 0.0:
            self._blocked_s = 0.0

    def _pair_force(
        self, obs: Observation, a: float, steer: float, row_b: int, ego_path: np.ndarray
    ) -> tuple[tuple[float, float, float, float], float, float]:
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
        rho, ga, _ = force(
            pair,
            self._lanes,
            self.config,
            np.array([[0, 1]]),
            brake_mps2=brake,
            wheelbase_m=wb,
            t0_s=obs.t_s,
            reaction_s=react,
            paths=paths,
        )
        rows, _ = procedure_rows(
            pair,
            self._lanes,
            self.config,
            brake_mps2=brake,
            t0_s=obs.t_s,
            reaction_s=react,
            paths=paths,
        )
        proc = procedure_control(rows, self._lanes, wb, self.config.blend_m)
        x_a = np.array([[pair.x[0], pair.y[0], pair.yaw[0], pair.speed[0]]])
        margin = constraint_margin(
            ga[:1], x_a, np.array([[a, steer]]), proc[:1], wb[:1], self.config.tol
        )
        f = tuple(float(-g) for g in ga[0])
        return (f[0], f[1], f[2], f[3]), float(margin[0]), float(rho[0])

    def _decision(
        self,
        obs: Observation,
        nominal: Nominal,
        a: float,
        steer: float,
        sel: Selection,
        row_b: int,
        rho_b: float,
        path: RoutePath,
        creeping: bool,
        terms: dict[str, float],
    ) -> Decision:
        """The Decision: `terms` arrives with rho_nominal, rise, n_admissible and n_near."""
        st, e = obs.states, obs.ego_index
        terms["v_target_mps"] = nominal.v_target_mps
        terms["stop_dist_m"] = nominal.stop_dist_m if math.isfinite(nominal.stop_dist_m) else -1.0
        terms["creep"] = float(creeping)
        terms["lane_change_to"] = float(self._lc_target)
        terms["force_computed"] = 0.0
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


def held_nominal(nom: Nominal, hold_m: float, reason: str, v_mps: float, tun: SffTuning) -> Nominal:
    """The nominal with the junction hold's reason; at a gap-rule waiting point (hold_m [m]
    ahead of the front bumper) also the approach: at most sqrt(2 * WAIT_APPROACH_MPS2 * d) at
    distance d to the stop point, so that a short approach from a standstill (entering the
    junction to wait in it) needs no late, jerk-limited braking."""
    if reason == HOLD_REASONS["gap"]:
        d_m = max(hold_m - tun.stop_gap_m, 0.0)
        a = tun.speed_gain_per_s * (math.sqrt(2.0 * WAIT_APPROACH_MPS2 * d_m) - v_mps)
        if a < nom.accel_mps2:
            nom = dataclasses.replace(nom, accel_mps2=a, stop_dist_m=d_m, light=-1, held=True)
    if not nom.held:  # the hold did not bind (or there is none): no reason to give
        return nom
    return dataclasses.replace(nom, hold_reason=reason)


def _binding(
    rows: np.ndarray,
    src: np.ndarray | None,
    rho_chosen: np.ndarray,
    col: int,
    terms: dict[str, float],
) -> tuple[int, float]:
    """(row of the observation, rho with it) of the binding pair, column `col` of `rows[1:]`
    (-1 none; rho_chosen (M,) the chosen candidate's potentials; src: the real row of every
    row of the states `rows` index, None when they are the observation's). A ghost binds as
    its actor with the actor's own rho (the value the audit recomputes; 0 when the actor
    itself was pruned); terms then gets cut_in = 1 and cut_in_rho, the ghost's rho."""
    if col < 0:
        return -1, 0.0
    row = int(rows[col + 1])
    real = row if src is None else int(src[row])
    if real == row:
        return row, float(rho_chosen[col])
    terms["cut_in"] = 1.0
    terms["cut_in_rho"] = float(rho_chosen[col])
    own = np.flatnonzero(rows[1:] == real)
    return real, float(rho_chosen[own[0]]) if own.size else 0.0


def _direction(st: ActorStates, e: int, row: int) -> str:
    dx, dy = st.x[row] - st.x[e], st.y[row] - st.y[e]
    c, s = math.cos(st.yaw[e]), math.sin(st.yaw[e])
    lon, lat = c * dx + s * dy, -s * dx + c * dy
    if abs(lon) >= abs(lat):
        return "ahead" if lon > 0 else "behind"
    return "to the left" if lat > 0 else "to the right"


def _rationale(
    obs: Observation,
    nominal: Any,
    a: float,
    row_b: int,
    rho_b: float,
    terms: Mapping[str, float],
    sel: Selection,
    creeping: bool,
) -> str:
    st, e = obs.states, obs.ego_index
    a_nom = nominal.accel_mps2
    if nominal.held:
        why = f"holding {nominal.stop_dist_m:.1f} m {nominal.hold_reason or HOLD_REASONS['box']}"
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
    who = (
        f"{name} #{int(st.id[row_b])}, {terms['gap_m']:.1f} m {_direction(st, e, row_b)}, "
        f"closing at {terms['closing_mps']:.1f} m/s"
    )
    if terms.get("cut_in", 0.0) > 0.0:  # the binding claim is the actor's cut-in ghost
        rho_b = terms["cut_in_rho"]
        who += ", signalling a lane change into my path (its claim placed there)"
    if creeping:
        return f"creeping at {a:+.1f} m/s2 past stopped {who} (rho = {rho_b:.2f} m2s)"
    verb = (
        "braked" if a < min(a_nom, 0.0) - 1e-6 else ("accelerated" if a > a_nom + 1e-6 else "held")
    )
    if abs(a - a_nom) <= 1e-6:
        return f"{why}: {a:+.1f} m/s2 as nominal, rho = {rho_b:.2f} m2s with {who}"
    if (
        terms["n_admissible"] == 1
        and a <= -float(obs.vehicle_specs[str(int(st.kind[e]))]["max_brake_mps2"]) + 1e-6
        and rho_b > 0
    ):
        return (
            f"safety procedure: full brake at {a:+.1f} m/s2 instead of {a_nom:+.1f}, the "
            f"overlap cannot be avoided: rho = {rho_b:.2f} m2s with {who}"
        )
    if terms["n_admissible"] == 0:
        return (
            f"{verb} at {a:+.1f} m/s2 instead of {a_nom:+.1f} (least rise, every candidate "
            f"raises rho): rho = {rho_b:.2f} m2s with {who}"
        )
    return f"{verb} at {a:+.1f} m/s2 instead of {a_nom:+.1f}: rho = {rho_b:.2f} m2s with {who}"
