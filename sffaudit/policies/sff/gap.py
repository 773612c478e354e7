"""Rule "gap": yield to traffic that reaches a conflict zone first, waiting before the zone.

Gap acceptance from intent, inside a junction and before it. For every moving actor whose
connector (its lane inside the junction, else the connector it shows it takes next) conflicts
with the ego's connector, `gap_clash` compares when each of the two occupies the conflict zone:
the actor keeps its speed or, accelerating harder than gap_start_accel_mps2 (a green start),
its acceleration up to its connector's speed limit (`arrival_s`); the ego starts from its speed
accelerating at gap_accel_mps2. When the two intervals come within gap_margin_s [s] of each
other the gap is too short. `gap_wait` then puts the ego's waiting point stop_gap_m before the
first such zone, if a stop there is still possible at the ego's maximum braking (a clash is
worth a firm stop): the ego enters on green and waits there, as a left-turner does. Actors held
by their red light are left to the runner rule (`junction.runner_coming`).
"""

from __future__ import annotations

import math

from numba import njit

from sffaudit.policies.sff.nominal import can_stop
from sffaudit.policies.sff.tables import RED, Actors, Ego, RoadTables, RuleParams

# An actor accelerating harder than gap_start_accel_mps2 is timed with that acceleration from
# a standing start once faster than GAP_START_MPS [m/s]; every other actor at constant speed,
# and only once faster than MOVING_GAP_MPS.
GAP_START_MPS = 0.05
MOVING_GAP_MPS = 1.0


@njit(cache=True, error_model="numpy")
def arrival_s(d_m: float, v_mps: float, a_mps2: float, v_cap_mps: float) -> float:
    """Time [s] to cover d_m [m] from speed v_mps accelerating at a_mps2 (>= 0) up to
    v_cap_mps (>= v_mps), then at constant speed; at least 0.5 m/s (the gap rule's floor)."""
    v = max(v_mps, 0.5)
    if not a_mps2 > 0.0:
        return d_m / v
    t_acc = (v_cap_mps - v_mps) / a_mps2
    d_acc = v_mps * t_acc + 0.5 * a_mps2 * t_acc * t_acc
    if d_m <= d_acc:
        return (math.sqrt(v_mps * v_mps + 2.0 * a_mps2 * d_m) - v_mps) / a_mps2
    return t_acc + (d_m - d_acc) / max(v_cap_mps, 0.5)


@njit(cache=True, error_model="numpy")
def gap_clash(
    conn: int,
    d_entry_m: float,
    ego_row: int,
    actors: Actors,
    road: RoadTables,
    light_state,
    params: RuleParams,
) -> float:
    """Arc length [m] on connector `conn` where the first conflict zone begins that a moving
    actor occupies within gap_margin_s of the ego (see the module docstring), inf if none.
    d_entry_m [m]: the ego's front bumper to the start of `conn` (negative inside it)."""
    n_lanes = road.junction.shape[0]
    v_e = actors.speed[ego_row]
    len_e = actors.length[ego_row]
    a = params.gap_accel_mps2
    m = params.gap_margin_s
    first = math.inf
    for i in range(actors.speed.shape[0]):
        ln = actors.lane[i]
        if i == ego_row or ln < 0 or ln >= n_lanes:
            continue
        speed, length = actors.speed[i], actors.length[i]
        inside = road.junction[ln] >= 0
        cj = ln if inside else actors.next_connector[i]
        start = params.gap_start_accel_mps2
        accelerating = start >= 0.0 and actors.accel[i] > start
        moving_off = accelerating and speed > GAP_START_MPS
        if cj < 0 or cj >= n_lanes or not (speed > MOVING_GAP_MPS or moving_off):
            continue
        if not road.conflict[conn, cj]:
            continue
        if not inside and road.stop_s[ln] >= 0 and light_state[road.stop_signal[ln]] == RED:
            continue  # held by its light: the runner rule's case
        front = actors.lane_s[i] + 0.5 * length
        to_lane_end = 0.0 if inside else road.lane_len_m[ln] - front
        s_on = front if inside else 0.0
        d_in = to_lane_end + road.zone_in[cj, conn] - s_on
        d_out = to_lane_end + road.zone_out[cj, conn] - s_on + length
        if not d_out > 0.0:
            continue
        a_i = actors.accel[i] if moving_off else 0.0
        v_cap = max(road.vlim[cj], speed)
        t_in = arrival_s(max(d_in, 0.0), speed, a_i, v_cap)
        t_out = arrival_s(d_out, speed, a_i, v_cap)
        d = d_entry_m + road.zone_in[conn, cj]
        e_in = (math.sqrt(v_e * v_e + 2.0 * a * max(d, 0.0)) - v_e) / a
        d = d_entry_m + road.zone_out[conn, cj] + len_e
        e_out = (math.sqrt(v_e * v_e + 2.0 * a * max(d, 0.0)) - v_e) / a
        if t_in < e_out + m and t_out > e_in - m:
            first = min(first, road.zone_in[conn, cj])
    return first


@njit(cache=True, error_model="numpy")
def gap_wait(
    conn: int,
    d_entry_m: float,
    ego: Ego,
    actors: Actors,
    road: RoadTables,
    light_state,
    params: RuleParams,
) -> float:
    """Front bumper to the waiting point [m]: the start of the first conflict zone on `conn`
    whose gap is too short (`gap_clash`), when a stop stop_gap_m before it is still possible at
    the ego's max braking; inf otherwise or when the rule is off (gap_margin_s < 0)."""
    if params.gap_margin_s < 0.0:
        return math.inf
    first = gap_clash(conn, d_entry_m, ego.row, actors, road, light_state, params)
    d_wait = d_entry_m + first
    stop_m = d_wait - params.stop_gap_m
    if math.isfinite(d_wait) and can_stop(actors.speed[ego.row], stop_m, ego.max_brake_mps2):
        return d_wait
    return math.inf
