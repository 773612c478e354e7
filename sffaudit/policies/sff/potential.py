"""`EgoPotential`: the ego's spacetime potential with the others, as the rules ask for it.

One object per policy and map holds what every call needs (the lane table, the SFF config,
the procedure brake by kind, the reaction times, the learned predictor if any) and answers:
the potential of every candidate (`candidates`), the entry gate's question (`gate_blocked`)
and the creep rule's (`creep_clear`), each with the others' claims from the policy's claim
source: the safety procedure (`sffaudit.sff`'s potential) or the learned predictor
(`PredictorClaims`, the same calibrated claims for all three).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from sffaudit.log import ActorStates
from sffaudit.policies.sff.near import same_as_chain
from sffaudit.policies.sff.plan import GateInputs
from sffaudit.policies.sff.tables import PotentialTables
from sffaudit.sff import LaneTable, SffConfig, ego_rho_for_accels, ego_rho_for_rows
from sffaudit.sff.fast import state_columns
from sffaudit.sff.kernels.claims import lane_args
from sffaudit.sff.kernels.ego_rho import slice_grid


@dataclasses.dataclass
class EgoPotential:
    """lanes: the lane table of the map; config: the ego-vs-others SffConfig; brake_by_kind:
    (K,) [m/s^2] procedure braking by ActorKind; ego_reaction_s / other_reaction_s [s];
    predictor: `PredictorClaims` for the others' claims, or None (the safety procedure)."""

    lanes: LaneTable
    config: SffConfig
    brake_by_kind: np.ndarray
    ego_reaction_s: float
    other_reaction_s: float
    predictor: Any = None

    def __post_init__(self) -> None:
        self.tables = PotentialTables(
            np.ascontiguousarray(self.brake_by_kind, dtype=np.float64),
            self.config.procedure == "brake-along-lane",
            self.config.prune_radius_m**2,
            lane_args(self.lanes),
            slice_grid(self.config),
        )

    def gate_inputs(self, st: ActorStates, t0_s: float) -> GateInputs:
        """The entry gate's inputs (`plan.GateInputs`) for states `st` at time t0_s [s]: what
        `gate_blocked` passes to the kernel, for `plan.plan_step`."""
        return GateInputs(state_columns(st), self.tables, float(t0_s), self.predictor is not None)

    def refresh(self, st: ActorStates, ego_row: int, t0_s: float, lights: Any) -> None:
        """Once per step, on the observation's states `st`: the learned claim source's batched
        inference (`PredictorClaims.refresh`) over the actors in perception range; nothing for
        the safety procedure. `lights`: the observation's TrafficLights."""
        if self.predictor is not None:
            self.predictor.refresh(st, ego_row, t0_s, self.config.prune_radius_m, lights.state,
                                   lights.ids)

    def reaction(self, n: int) -> np.ndarray:
        """(n,) reaction times [s] of n rows, the ego's first."""
        react = np.full(n, self.other_reaction_s)
        react[0] = self.ego_reaction_s
        return react

    def candidates(
        self,
        st: ActorStates,
        rows: np.ndarray,
        accels: np.ndarray,
        t0_s: float,
        ego_path: np.ndarray | None,
        lights: Any,
    ) -> np.ndarray:
        """rho (C, R) [m^2 s] of the ego (row rows[0] of `st`) with every row of `rows` (R,)
        per candidate acceleration `accels` (C,) [m/s^2] held during its reaction time;
        `lights`: the observation's TrafficLights (the predictor reads them)."""
        if rows.shape[0] == 1:
            return np.zeros((accels.shape[0], 1))
        lanes = self.lanes
        if same_as_chain(lanes.chain, lanes.n_lanes, int(st.lane[rows[0]]), ego_path):
            ego_path = None  # the default chain IS the route: same claim, cheaper call
        if self.predictor is not None:  # the others' claims from the learned predictor
            return self._learned(st, rows, accels, t0_s, ego_path, lights, self.config,
                                 self.ego_reaction_s)
        return ego_rho_for_rows(
            st,
            rows,
            lanes,
            self.config,
            accels_mps2=accels,
            brake_by_kind=self.brake_by_kind,
            t0_s=t0_s,
            ego_reaction_s=self.ego_reaction_s,
            other_reaction_s=self.other_reaction_s,
            ego_path=ego_path,
        )

    def gate_blocked(
        self,
        st: ActorStates,
        rows: np.ndarray,
        accel_mps2: float,
        t0_s: float,
        entry_reaction_s: float,
        ego_path: np.ndarray,
        lights: Any,
    ) -> bool:
        """Whether the ego's claim with reaction time entry_reaction_s [s], holding accel_mps2,
        overlaps the claim of any of `rows` (ego first) — the junction entry gate; the others'
        claims from the claim source (procedure or predictor; `lights`: TrafficLights)."""
        accels = np.array([accel_mps2])
        if self.predictor is not None:
            rho = self._learned(st, rows, accels, t0_s, ego_path, lights, self.config,
                                entry_reaction_s)
            return bool(rho.max() > 0.0)
        rho = ego_rho_for_rows(
            st,
            rows,
            self.lanes,
            self.config,
            accels_mps2=accels,
            brake_by_kind=self.brake_by_kind,
            t0_s=t0_s,
            ego_reaction_s=entry_reaction_s,
            other_reaction_s=self.other_reaction_s,
            ego_path=ego_path,
        )
        return bool(rho.max() > 0.0)

    def creep_clear(
        self, st: ActorStates, rows: np.ndarray, accel_mps2: float, t0_s: float, ego_path,
        lights: Any,
    ) -> bool:
        """Whether the ego's claim holding accel_mps2, with the audit-size footprint margin
        (the smaller of SffConfig's default and the policy's), overlaps nobody's of `rows`;
        the others' claims from the claim source (`lights`: TrafficLights)."""
        small = dataclasses.replace(
            self.config, margin_m=min(SffConfig().margin_m, self.config.margin_m)
        )
        accels = np.array([accel_mps2])
        if self.predictor is not None:
            rho = self._learned(st, rows, accels, t0_s, ego_path, lights, small,
                                self.ego_reaction_s)
            return not rho.max() > 0.0
        sub = st.take(rows)
        rho = ego_rho_for_accels(
            sub,
            self.lanes,
            small,
            ego_row=0,
            accels_mps2=accels,
            brake_mps2=self.brake_by_kind[sub.kind.astype(np.int64)],
            t0_s=t0_s,
            reaction_s=self.reaction(sub.n),
            ego_path=ego_path,
        )
        return not rho.max() > 0.0

    def _learned(
        self, st: ActorStates, rows: np.ndarray, accels: np.ndarray, t0_s: float,
        ego_path: np.ndarray | None, lights: Any, config: SffConfig, ego_reaction_s: float,
    ) -> np.ndarray:
        """rho (C, R) [m^2 s] of the ego (row rows[0]) against the predictor's claims of the
        other `rows`, under `config`, the ego reacting in ego_reaction_s [s]."""
        return self.predictor.rho_for_rows(
            st,
            rows,
            self.lanes,
            config,
            accels_mps2=accels,
            brake_by_kind=self.brake_by_kind,
            t0_s=t0_s,
            ego_reaction_s=ego_reaction_s,
            ego_path=ego_path,
            lights=lights.state,
            light_ids=lights.ids,
        )
