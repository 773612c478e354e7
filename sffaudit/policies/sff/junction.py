"""Rule "junction": where the ego must hold before or inside the next junction, and why.

The claims of the others assume they brake; a few situations at junctions they cannot foresee.
Before the next junction on the path (within 40 m of its entry, before the ego is inside):
- box (`box_blocked`): don't block the box — hold at the entry while a slow actor is on the
  ego's connector, or the exit lane has less than the ego's length plus box_room_m free behind
  the last slow actor (box_room_m < 0: off);
- runner (`runner_coming`): hold at the entry while a light runner approaches the junction;
- gate (`entry_gate_rows`, the policy evaluates the potential): hold at the entry while the
  ego's claim with the long reaction time entry_reaction_s overlaps the claim of a moving actor
  crossing or oncoming (gap acceptance before entering);
the runner rule and the gate only while a comfortable stop before the entry is still possible.
Otherwise, before the junction or inside it, the gap rule (`gap.gap_wait`) may put a waiting
point before a conflict zone. `junction_hold` runs them in this order; `held_nominal` turns the
chosen hold into the nominal command's reason (and the gentle approach to a waiting point).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from sffaudit.policies.sff.gap import gap_wait
from sffaudit.policies.sff.nominal import Nominal, RoutePath, can_stop, on_path
from sffaudit.policies.sff.tables import RED, YELLOW, Actors, Ego, RoadTables, RuleParams

HOLD_NONE, HOLD_BOX, HOLD_RUNNER, HOLD_GATE, HOLD_GAP = 0, 1, 2, 3, 4
# What a hold says after "holding X m" in a rationale, by rule.
HOLD_REASONS = {
    HOLD_BOX: "before the junction: its exit is blocked",
    HOLD_RUNNER: "before the junction: a light runner is coming",
    HOLD_GATE: "before the junction: crossing traffic claims the way",
    HOLD_GAP: "before a conflict zone: yielding to traffic that reaches it first",
}
# Deceleration [m/s^2] that shapes the approach to a gap-rule waiting point (`held_nominal`).
WAIT_APPROACH_MPS2 = 1.0
# Only a junction whose entry is at most this far [m] ahead of the front bumper is considered.
JUNCTION_AHEAD_M = 40.0


class JunctionHold(NamedTuple):
    """What the junction rules found (before the entry gate's potential)."""

    entry_m: float  # [m] front bumper to the next junction's entry, inf if no rule applies
    rule: int  # HOLD_BOX or HOLD_RUNNER: hold at the entry; HOLD_NONE otherwise
    gate_rows: np.ndarray  # rows (ego first) whose potential the entry gate evaluates; empty: none
    wait_m: float  # [m] front bumper to the gap rule's waiting point, inf if it does not hold


@njit(cache=True, error_model="numpy")
def box_blocked(
    conn_lane: int, exit_lane: int, ego_row: int, actors: Actors, params: RuleParams
) -> bool:
    """Whether an actor slower than box_slow_mps is on connector `conn_lane` (past its start)
    or on `exit_lane` with its rear less than the ego's length plus box_room_m from the start."""
    len_e = actors.length[ego_row]
    for i in range(actors.speed.shape[0]):
        if i == ego_row or not actors.speed[i] < params.box_slow_mps:
            continue
        rear_s = actors.lane_s[i] - 0.5 * actors.length[i]
        if (actors.lane[i] == conn_lane and actors.lane_s[i] > 0.0) or (
            actors.lane[i] == exit_lane and rear_s < len_e + params.box_room_m
        ):
            return True
    return False


@njit(cache=True, error_model="numpy")
def runner_coming(
    junction: int,
    ego_row: int,
    actors: Actors,
    road: RoadTables,
    light_state: np.ndarray,
    params: RuleParams,
) -> bool:
    """Whether an actor approaching `junction` on a red or yellow light, faster than 2 m/s and
    not braking (accel > -0.3 m/s^2) though a stop would need more than runner_brake_mps2
    (v^2 > 2 b d to its line), reaches its line within runner_horizon_s at its speed."""
    n_lanes = road.stop_s.shape[0]
    for i in range(actors.speed.shape[0]):
        ln = actors.lane[i]
        if i == ego_row or ln < 0 or ln >= n_lanes:
            continue
        stop_s = road.stop_s[ln]
        sig = road.stop_signal[ln]
        light = np.int64(light_state[sig])
        d_line = stop_s - actors.lane_s[i] - 0.5 * actors.length[i]
        v = max(actors.speed[i], 0.0)
        red = light == RED or light == YELLOW  # noqa: SIM109 (numba)
        fast = v * v > 2.0 * params.runner_brake_mps2 * max(d_line, 0.1)
        soon = d_line < v * params.runner_horizon_s
        coasting = actors.accel[i] > -0.3
        if (
            stop_s >= 0
            and road.signal_junction[sig] == junction
            and red
            and d_line > -0.5
            and v > 2.0
            and fast
            and soon
            and coasting
        ):
            return True
    return False


@njit(cache=True, error_model="numpy")
def entry_gate_rows(
    ego_row: int, path_lanes: np.ndarray, actors: Actors, params: RuleParams
) -> np.ndarray:
    """Rows (ego first) of the entry gate's potential: the ego and every actor faster than
    1 m/s whose heading differs from the ego's by more than entry_heading_rad (crossing or
    oncoming) and whose lane is not on the ego's path; only the ego when there is none."""
    n = actors.speed.shape[0]
    out = np.empty(n + 1, np.int64)
    out[0] = ego_row
    k = 1
    yaw_e = actors.yaw[ego_row]
    for i in range(n):
        if i == ego_row or not actors.speed[i] > 1.0:
            continue
        dyaw = abs((actors.yaw[i] - yaw_e + math.pi) % (2.0 * math.pi) - math.pi)
        if dyaw > params.entry_heading_rad and not on_path(path_lanes, actors.lane[i]):
            out[k] = i
            k += 1
    return out[:k].copy()


@njit(cache=True, error_model="numpy")
def junction_hold(
    path: RoutePath,
    a_nom: float,
    ego: Ego,
    actors: Actors,
    road: RoadTables,
    light_state: np.ndarray,
    params: RuleParams,
) -> JunctionHold:
    """The junction rules of the module docstring for the ego on `path` with nominal a_nom
    [m/s^2]; none while the ego stands and the nominal does not want to go."""
    none = np.empty(0, np.int64)
    e = ego.row
    v_e = actors.speed[e]
    if a_nom <= 0.0 and v_e < 0.2:
        return JunctionHold(math.inf, HOLD_NONE, none, math.inf)
    lanes = path.lanes
    if road.junction[lanes[0]] >= 0:  # inside: wait before a conflict zone, if in time
        d_in = path.start_m[0] - 0.5 * actors.length[e]
        d_wait = gap_wait(lanes[0], d_in, ego, actors, road, light_state, params)
        return JunctionHold(math.inf, HOLD_NONE, none, d_wait)
    k = -1
    for q in range(1, lanes.shape[0]):
        if road.junction[lanes[q]] >= 0:
            k = q
            break
    if k < 0:
        return JunctionHold(math.inf, HOLD_NONE, none, math.inf)
    d_entry = path.start_m[k] - 0.5 * actors.length[e]
    if d_entry > JUNCTION_AHEAD_M or k + 1 >= lanes.shape[0]:
        return JunctionHold(math.inf, HOLD_NONE, none, math.inf)
    conn_lane = lanes[k]
    if params.box_room_m >= 0.0 and box_blocked(conn_lane, lanes[k + 1], e, actors, params):
        return JunctionHold(d_entry, HOLD_BOX, none, math.inf)
    d_wait = gap_wait(conn_lane, d_entry, ego, actors, road, light_state, params)
    if not can_stop(v_e, d_entry - params.stop_gap_m, ego.comfort_brake_mps2):
        return JunctionHold(d_entry, HOLD_NONE, none, d_wait)  # too late for runner and gate
    if params.runner_horizon_s > 0.0 and runner_coming(
        road.junction[conn_lane], e, actors, road, light_state, params
    ):
        return JunctionHold(d_entry, HOLD_RUNNER, none, d_wait)
    if params.entry_reaction_s <= 0.0:
        return JunctionHold(d_entry, HOLD_NONE, none, d_wait)
    rows = entry_gate_rows(e, lanes, actors, params)
    return JunctionHold(d_entry, HOLD_NONE, rows if rows.shape[0] > 1 else none, d_wait)


def held_nominal(
    nom: Nominal, hold_m: float, rule: int, v_mps: float, params: RuleParams
) -> Nominal:
    """The nominal with the junction hold's rule; at a gap-rule waiting point (hold_m [m]
    ahead of the front bumper) also the approach: at most sqrt(2 * WAIT_APPROACH_MPS2 * d) at
    distance d to the stop point, so that a short approach from a standstill (entering the
    junction to wait in it) needs no late, jerk-limited braking. `nom` comes from
    `nominal_accel` with that hold_m; the ego drives at v_mps [m/s]. The rule is kept only
    where the hold binds."""
    if rule == HOLD_GAP:
        d_m = max(hold_m - params.stop_gap_m, 0.0)
        a = params.speed_gain_per_s * (math.sqrt(2.0 * WAIT_APPROACH_MPS2 * d_m) - v_mps)
        if a < nom.accel_mps2:
            nom = nom._replace(accel_mps2=a, stop_dist_m=d_m, light=-1, held=True)
    if not nom.held:  # the hold did not bind (or there is none): no reason to give
        return nom
    return nom._replace(hold_rule=rule)
