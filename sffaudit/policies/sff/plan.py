"""Rule "plan": the steps of a decision before the candidates, in one kernel call.

`plan_step` runs, inside numba, what `SffPolicy.decide` needs before it scores candidates:
the route path (`nominal.route_path`), the cut-in ghosts (`cutin.ghost_rows`), the yellow
decision (`nominal.yellow_update`), the nominal command (`nominal.nominal_accel`), the junction
hold (`junction.junction_hold`) with its entry gate's potential (the ego's claim with reaction
time entry_reaction_s, holding max(a_nom, 0), against the gate rows: `hold_choice`) and the
nominal again at the hold. Calling each from Python costs a dispatch that unboxes the road
tables and the rule parameters every time (about 20-50 us apiece on the project's machine, more
than their work); one call pays it once.

The gate's potential is the policy's (`sffaudit.sff.kernels.ego_rho.ego_rows_rho_gather`, the
same kernel `EgoPotential.gate_blocked` calls). When a gate row has no lane in the lane table,
the kernel leaves the gate undecided (`Plan.gate_pending`) and the caller decides it with
`EgoPotential.gate_blocked` (which projects the row), then `hold_choice` and `nominal_accel`;
so it does when the others' claims come from the learned predictor (`GateInputs.learned`):
`gate_blocked` then asks the predictor's claims, as the candidates do.
The pure-pursuit point along the path (`lateral.pursuit_point`) is computed here too; a lane
change's point (rare) is the caller's.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from sffaudit.policies.sff.cutin import Ghosts, ghost_rows
from sffaudit.policies.sff.junction import (
    HOLD_BOX,
    HOLD_GAP,
    HOLD_GATE,
    HOLD_NONE,
    HOLD_RUNNER,
    JunctionHold,
    junction_hold,
)
from sffaudit.policies.sff.lateral import pursuit_point
from sffaudit.policies.sff.nominal import (
    Nominal,
    RoutePath,
    YellowMemory,
    nominal_accel,
    route_path,
    yellow_update,
)
from sffaudit.policies.sff.tables import Actors, Ego, PotentialTables, RoadTables, RuleParams
from sffaudit.sff.kernels.ego_rho import GatherSpec, StateColumns, ego_rows_rho_gather


class GateInputs(NamedTuple):
    """What the entry gate's potential needs besides the rules: the observation's state
    columns, the potential's tables and the time t0 [s]; learned: the others' claims come from
    the predictor (torch), so the gate is left to the caller (`Plan.gate_pending`)."""

    states: StateColumns
    tables: PotentialTables
    t0_s: float
    learned: bool


class Plan(NamedTuple):
    """`plan_step`'s result. `nominal` is `nominal_accel` at the hold (`hold_m`, inf none);
    `held_nominal` still applies the hold rule. With `gate_pending` the gate is undecided:
    `nominal` is then the free nominal and hold_m / rule are not set."""

    path: RoutePath
    ghosts: Ghosts
    yellow: YellowMemory
    nominal: Nominal
    hold: JunctionHold
    hold_m: float  # [m] front bumper to where the ego holds, inf none
    rule: int  # junction.HOLD_*
    gate_pending: bool
    pursuit_xy: tuple[float, float]  # [m] the pure-pursuit point along the path


@njit(cache=True)
def hold_choice(hold: JunctionHold, gate_blocked: bool) -> tuple[float, int]:
    """(front bumper to where the ego must hold [m], HOLD_* rule) of a junction hold whose
    entry gate is blocked or not; (inf, HOLD_NONE) when it need not hold."""
    if hold.rule == HOLD_BOX or hold.rule == HOLD_RUNNER:
        return hold.entry_m, hold.rule
    if gate_blocked:
        return hold.entry_m, HOLD_GATE
    if math.isfinite(hold.wait_m):
        return hold.wait_m, HOLD_GAP
    return math.inf, HOLD_NONE


@njit(cache=True, error_model="numpy")
def plan_step(
    road: RoadTables,
    rules: RuleParams,
    actors: Actors,
    ego: Ego,
    light_state: np.ndarray,
    route: np.ndarray,
    s_m: float,
    dest_lane: int,
    lookahead_m: float,
    yellow: YellowMemory,
    gate: GateInputs,
    pursuit_s_m: float,
) -> Plan:
    """The route path, ghosts, yellow decision, nominal and junction hold of the ego (row
    ego.row, at arc length s_m [m] on its lane) for route `route` (lanes) toward dest_lane,
    looking lookahead_m [m] ahead, the lights `light_state` (G,) LightState by signal; and the
    pure-pursuit point at arc length pursuit_s_m [m] of the ego's lane, continued along the
    path (`lateral.pursuit_point`)."""
    e = ego.row
    path = route_path(road, route, actors.lane[e], s_m, dest_lane, lookahead_m, rules.path_lanes)
    point = pursuit_point(road, path.lanes, actors.lane[e], pursuit_s_m)
    if rules.cut_in_cue_rad < 0.0:
        z = np.empty(0)
        ghosts = Ghosts(np.empty(0, np.int64), np.empty(0, np.int64), z, z.copy(), z.copy())
    else:
        ghosts = ghost_rows(e, actors, path.lanes, road, rules.cut_in_cue_rad)
    memory = yellow_update(path, road, light_state, yellow, actors, ego, rules)
    go = memory.go
    nom = nominal_accel(path, road, light_state, actors, ego, go, rules, math.inf)
    hold = junction_hold(path, nom.accel_mps2, ego, actors, road, light_state, rules)
    blocked = False
    if hold.rule != HOLD_BOX and hold.rule != HOLD_RUNNER and hold.gate_rows.shape[0] > 0:
        if gate.learned:  # the claim source is the predictor: the caller evaluates the gate
            return Plan(path, ghosts, memory, nom, hold, math.inf, HOLD_NONE, True, point)
        spec = GatherSpec(
            gate.tables.brake_by_kind,
            rules.entry_reaction_s,
            rules.other_reaction_s,
            path.lanes,
            True,
            gate.tables.along_lane,
            gate.tables.prune_r2,
        )
        accel = np.array([max(nom.accel_mps2, 0.0)])
        rho, ok = ego_rows_rho_gather(
            hold.gate_rows, gate.states, spec, gate.tables.lanes, accel, gate.t0_s, gate.tables.grid
        )
        if not ok:
            return Plan(path, ghosts, memory, nom, hold, math.inf, HOLD_NONE, True, point)
        blocked = rho.max() > 0.0
    hold_m, rule = hold_choice(hold, blocked)
    if math.isfinite(hold_m):
        nom = nominal_accel(path, road, light_state, actors, ego, go, rules, hold_m)
    return Plan(path, ghosts, memory, nom, hold, hold_m, rule, False, point)
