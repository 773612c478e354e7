"""numba kernels of the SFF policy's per-step rules (everything but the potential itself).

Each kernel mirrors one numpy/Python reference operation for operation, so that the two give
bit-identical results and the policy's decisions do not depend on which one runs:

| kernel | reference |
|---|---|
| `route_path` | `sff_nominal.route_path` |
| `nominal_accel` | `sff_nominal.nominal_accel` |
| `yellow_update` | the yellow-light decision of `SffReferencePolicy._nominal` |
| `junction_hold` | `SffReferencePolicy._box_hold`: box, `_runner_coming`, `_gap_wait` |
| `entry_gate_rows` | the actors of `SffReferencePolicy._entry_gate_blocked` |
| `candidate_grid` | `sff_select.candidate_grid` |
| `near_rows` | `SffReferencePolicy._near` |
| `select_step` | `_rho_prev`, `_escapable` and `sff_select.select` |
| `pursuit_point` | `sff_lateral.pursuit_point` (`RoadMap.pose_at`) |
| `ghost_rows` | the selection and poses of `sff_cutin.cut_in_ghosts_reference` |

`SffReferencePolicy` (sff_reference.py) keeps the numpy versions; tests/policies/
test_sff_fast_rules.py pins every kernel to its reference and both policies to each other.
Mirroring rules learnt here: Python's `max(a, b)` is `b if b > a else a` and numpy's
`maximum(a, b)` agrees with it (`_pmax`); numpy sums along an axis pairwise (`_pairwise_sum`);
float `%` follows Python in numba; `error_model="numpy"` keeps IEEE division. This module calls
no kernel of another module: numba's on-disk cache is invalidated per source file only.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_RED, _YELLOW = 0, 1  # LightState.RED, LightState.YELLOW
_F_COLLIDED, _F_LC = 2, 4  # ActorFlag.COLLIDED, ActorFlag.LANE_CHANGING
_TWO_PI = 2.0 * math.pi
# The gap rule times actors accelerating harder than the tuning's gap_start_accel_mps2 with
# that acceleration held (up to their connector's speed limit), and counts them from
# GAP_START_MPS [m/s] (a green start); every other actor at constant speed, from 1 m/s.
GAP_START_MPS = 0.05
# junction_hold's rules that hold the ego at the junction's entry
HOLD_BOX, HOLD_RUNNER = 1, 2
# Crossing escape: an actor whose corridor (its heading line widened by both half widths)
# starts on the ego's heading line more than CROSS_FRONT_M [m] behind the ego's front bumper
# comes at the ego's side: braking leaves the ego in its way, accelerating out is allowed.
CROSS_FRONT_M = 0.5


@njit(cache=True, inline="always")
def _pmax(a: float, b: float) -> float:
    """Python's max(a, b) (and numpy's maximum for non-NaN values)."""
    return b if b > a else a


@njit(cache=True, inline="always")
def _pmin(a: float, b: float) -> float:
    """Python's min(a, b) (and numpy's minimum for non-NaN values)."""
    return b if b < a else a


@njit(cache=True, error_model="numpy")
def _pairwise_block(a: np.ndarray, lo: int, n: int) -> float:
    """numpy's pairwise_sum of a[lo:lo + n] for n <= 128: eight running sums, then the rest."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True, error_model="numpy")
def _pairwise_sum(a: np.ndarray, lo: int, n: int) -> float:
    """Sum of a[lo:lo + n] in numpy's order (umath's pairwise_sum: blocks of <= 128 halved
    at multiples of 8). numpy recurses; numba cannot link a recursive kernel into its callers,
    so the tree is walked with explicit stacks (depth <= 64)."""
    if n <= 128:
        return _pairwise_block(a, lo, n)
    s_lo = np.empty(66, np.int64)
    s_n = np.empty(66, np.int64)
    s_stage = np.empty(66, np.int64)
    vals = np.empty(68)
    top, nv = 0, 0
    s_lo[0], s_n[0], s_stage[0] = lo, n, 0
    while top >= 0:
        m = s_n[top]
        if m <= 128:
            vals[nv] = _pairwise_block(a, s_lo[top], m)
            nv += 1
            top -= 1
            continue
        half = m // 2
        half -= half % 8
        stage = s_stage[top]
        s_stage[top] = stage + 1
        if stage == 0:  # left half
            top += 1
            s_lo[top], s_n[top], s_stage[top] = s_lo[top - 1], half, 0
        elif stage == 1:  # right half
            top += 1
            s_lo[top], s_n[top], s_stage[top] = s_lo[top - 1] + half, m - half, 0
        else:  # left + right
            vals[nv - 2] = vals[nv - 2] + vals[nv - 1]
            nv -= 1
            top -= 1
    return vals[0]


@njit(cache=True, inline="always")
def _is_successor(succ_start: np.ndarray, succ: np.ndarray, lane: int, other: int) -> bool:
    for q in range(succ_start[lane], succ_start[lane + 1]):  # noqa: SIM110 (numba)
        if succ[q] == other:
            return True
    return False


@njit(cache=True, inline="always")
def can_stop_comfortably(v_mps: float, d_m: float, comfort_brake_mps2: float) -> bool:
    """sff_nominal.can_stop_comfortably."""
    return v_mps * v_mps <= 2.0 * comfort_brake_mps2 * _pmax(d_m, 0.0) + 0.5


# ---------------------------------------------------------------- route and nominal command
@njit(cache=True, error_model="numpy")
def route_path(
    succ_start: np.ndarray,
    succ: np.ndarray,
    left: np.ndarray,
    right: np.ndarray,
    length_m: np.ndarray,
    toward: np.ndarray,
    route: np.ndarray,
    lane: int,
    s_m: float,
    dest_lane: int,
    lookahead_m: float,
    max_lanes: int,
) -> tuple[np.ndarray, np.ndarray, int]:
    """(lanes (P,) int64, start_m (P,) [m], lane_change_to) of sff_nominal.route_path; the
    road map enters as its successor table (succ_start, succ), neighbours and lane lengths."""
    lanes = np.empty(max(max_lanes, 1), np.int64)
    starts = np.empty(max(max_lanes, 1))
    lanes[0] = lane
    starts[0] = -s_m
    n = 1
    lc = -1
    k = 0
    follow = route.shape[0] > 1 and route[0] == lane
    cur = lane
    while n < max_lanes and starts[n - 1] + length_m[cur] < lookahead_m:
        nxt = -1
        if follow and k + 1 < route.shape[0]:
            cand = route[k + 1]
            if _is_successor(succ_start, succ, cur, cand):
                nxt = cand
                k += 1
            else:
                if n == 1 and (cand == left[cur] or cand == right[cur]):
                    lc = cand
                follow = False
        if nxt < 0:
            nxt = toward[dest_lane, cur] if dest_lane >= 0 else -1
            if nxt < 0 or not _is_successor(succ_start, succ, cur, nxt):
                if succ_start[cur + 1] == succ_start[cur]:
                    break
                nxt = succ[succ_start[cur]]
        starts[n] = starts[n - 1] + length_m[cur]
        lanes[n] = nxt
        n += 1
        cur = nxt
    return lanes[:n].copy(), starts[:n].copy(), lc


@njit(cache=True, inline="always")
def _stop_accel(d_m: float, v_mps: float, comfort_mps2: float, max_mps2: float, frac: float):
    """sff_nominal._stop_accel."""
    if d_m <= 0.3:
        return -_pmax(comfort_mps2, _pmin(max_mps2, v_mps * v_mps / (2.0 * _pmax(d_m + 1.0, 0.1))))
    need = v_mps * v_mps / (2.0 * d_m)
    if need >= frac * comfort_mps2:
        return -_pmin(need, max_mps2)
    return math.inf


@njit(cache=True, error_model="numpy")
def nominal_accel(
    lanes: np.ndarray,
    starts: np.ndarray,
    vlim: np.ndarray,
    vlim_sq: np.ndarray,
    stop_s_by_lane: np.ndarray,
    stop_signal_by_lane: np.ndarray,
    light_state: np.ndarray,
    v_mps: float,
    length_m: float,
    max_accel_mps2: float,
    comfort_brake_mps2: float,
    max_brake_mps2: float,
    go_on_yellow: bool,
    speed_gain_per_s: float,
    curve_brake_frac: float,
    stop_brake_frac: float,
    stop_gap_m: float,
    hold_m: float,
) -> tuple[float, float, float, int, int, bool]:
    """(accel, v_target, stop_dist, light, stop_lane, held) of sff_nominal.nominal_accel.
    vlim_sq (L,): the speed limits squared by Python (`v ** 2`, libm pow)."""
    v_target = vlim[lanes[0]]
    front = 0.5 * length_m
    b_curve = curve_brake_frac * comfort_brake_mps2
    for q in range(1, lanes.shape[0]):
        dist = _pmax(starts[q] - front, 0.0)
        v_target = _pmin(v_target, math.sqrt(vlim_sq[lanes[q]] + 2.0 * b_curve * dist))
    a = speed_gain_per_s * (v_target - v_mps)
    a = _pmin(_pmax(a, -comfort_brake_mps2), max_accel_mps2)
    stop_dist, light, stop_lane, held = math.inf, -1, -1, False
    for q in range(lanes.shape[0]):
        ln = lanes[q]
        s_stop = stop_s_by_lane[ln]
        if s_stop < 0.0:
            continue
        d_line = starts[q] + s_stop - front
        if ln == lanes[0] and d_line < -0.5:
            continue  # front already past this line
        stop_lane = ln
        st = np.int64(light_state[stop_signal_by_lane[ln]])
        must_stop = False
        if st == _YELLOW and not go_on_yellow:
            must_stop = True
        elif st == _RED and not go_on_yellow:
            must_stop = v_mps * v_mps <= 2.0 * max_brake_mps2 * _pmax(d_line, 0.0) + 1.0
        if must_stop:
            a_stop = _stop_accel(
                d_line - stop_gap_m, v_mps, comfort_brake_mps2, max_brake_mps2, stop_brake_frac
            )
            if a_stop < a:
                a, stop_dist, light = a_stop, d_line - stop_gap_m, st
        break
    if math.isfinite(hold_m) and (v_mps * v_mps <= 2.0 * max_brake_mps2 * _pmax(hold_m, 0.0) + 1.0):
        a_hold = _stop_accel(
            hold_m - stop_gap_m, v_mps, comfort_brake_mps2, max_brake_mps2, stop_brake_frac
        )
        if a_hold < a:
            a, stop_dist, light, held = a_hold, hold_m - stop_gap_m, -1, True
    return a, v_target, stop_dist, light, stop_lane, held


@njit(cache=True, error_model="numpy")
def yellow_update(
    lanes: np.ndarray,
    starts: np.ndarray,
    stop_s_by_lane: np.ndarray,
    stop_signal_by_lane: np.ndarray,
    light_state: np.ndarray,
    yellow_lane: int,
    go_on_yellow: bool,
    v_mps: float,
    length_m: float,
    stop_gap_m: float,
    comfort_brake_mps2: float,
) -> tuple[int, bool]:
    """(yellow_lane, go_on_yellow) after this step: the decision to run a yellow light is
    taken once per approach (the stop lane ahead on the path)."""
    stop_lane = -1
    for q in range(lanes.shape[0]):
        if stop_s_by_lane[lanes[q]] >= 0:
            stop_lane = lanes[q]
            break
    if stop_lane != yellow_lane:
        yellow_lane, go_on_yellow = stop_lane, False
    if stop_lane >= 0 and not go_on_yellow:
        light = np.int64(light_state[stop_signal_by_lane[stop_lane]])
        k = 0
        while lanes[k] != stop_lane:
            k += 1
        d_line = starts[k] + stop_s_by_lane[stop_lane] - 0.5 * length_m
        if light == _YELLOW and d_line > -0.5:
            go_on_yellow = not can_stop_comfortably(v_mps, d_line - stop_gap_m, comfort_brake_mps2)
    return yellow_lane, go_on_yellow


# ---------------------------------------------------------------- junction rules
@njit(cache=True, error_model="numpy")
def runner_coming(
    junction: int,
    e: int,
    speed: np.ndarray,
    accel: np.ndarray,
    length: np.ndarray,
    lane: np.ndarray,
    lane_s: np.ndarray,
    light_state: np.ndarray,
    signal_junction: np.ndarray,
    stop_s_by_lane: np.ndarray,
    stop_signal_by_lane: np.ndarray,
    runner_horizon_s: float,
    runner_brake_mps2: float,
) -> bool:
    """Whether a light runner approaches `junction` (SffReferencePolicy._runner_coming after
    its comfortable-stop test, which the caller makes)."""
    n_lanes = stop_s_by_lane.shape[0]
    for i in range(speed.shape[0]):
        ln = lane[i]
        if i == e or ln < 0 or ln >= n_lanes:
            continue
        stop_s = stop_s_by_lane[ln]
        sig = stop_signal_by_lane[ln]
        light = np.int64(light_state[sig])
        d_line = stop_s - lane_s[i] - 0.5 * length[i]
        v = _pmax(speed[i], 0.0)
        red = light == _RED or light == _YELLOW  # noqa: SIM109 (numba)
        fast = v * v > 2.0 * runner_brake_mps2 * _pmax(d_line, 0.1)
        soon = d_line < v * runner_horizon_s
        coasting = accel[i] > -0.3
        if (
            stop_s >= 0
            and signal_junction[sig] == junction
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
def arrival_s(d_m: float, v_mps: float, a_mps2: float, v_cap_mps: float) -> float:
    """Time [s] to cover d_m [m] from speed v_mps accelerating at a_mps2 (>= 0) up to
    v_cap_mps (>= v_mps), then at constant speed; at least 0.5 m/s (the gap rule's floor)."""
    v = _pmax(v_mps, 0.5)
    if not a_mps2 > 0.0:
        return d_m / v
    t_acc = (v_cap_mps - v_mps) / a_mps2
    d_acc = v_mps * t_acc + 0.5 * a_mps2 * t_acc * t_acc
    if d_m <= d_acc:
        return (math.sqrt(v_mps * v_mps + 2.0 * a_mps2 * d_m) - v_mps) / a_mps2
    return t_acc + (d_m - d_acc) / _pmax(v_cap_mps, 0.5)


@njit(cache=True, error_model="numpy")
def gap_clash(
    conn: int,
    d_entry_m: float,
    e: int,
    speed: np.ndarray,
    length: np.ndarray,
    lane: np.ndarray,
    lane_s: np.ndarray,
    next_connector: np.ndarray,
    light_state: np.ndarray,
    junction: np.ndarray,
    lane_length_m: np.ndarray,
    stop_s_by_lane: np.ndarray,
    stop_signal_by_lane: np.ndarray,
    conflict: np.ndarray,
    zone_in: np.ndarray,
    zone_out: np.ndarray,
    gap_margin_s: float,
    gap_accel_mps2: float,
    accel: np.ndarray,
    speed_limit: np.ndarray,
    gap_start_accel_mps2: float,
) -> float:
    """Arc length [m] on `conn` where the first conflict zone with a moving actor the ego
    would meet within gap_margin_s begins, inf if none (SffReferencePolicy._gap_clash)."""
    n_lanes = junction.shape[0]
    v_e = speed[e]
    len_e = length[e]
    a = gap_accel_mps2
    m = gap_margin_s
    first = math.inf
    for i in range(speed.shape[0]):
        ln = lane[i]
        if i == e or ln < 0 or ln >= n_lanes:
            continue
        inside = junction[ln] >= 0
        cj = ln if inside else next_connector[i]
        accelerating = gap_start_accel_mps2 >= 0.0 and accel[i] > gap_start_accel_mps2
        moving_off = accelerating and speed[i] > GAP_START_MPS
        if cj < 0 or cj >= n_lanes or not (speed[i] > 1.0 or moving_off):
            continue
        if not conflict[conn, cj]:
            continue
        if not inside and stop_s_by_lane[ln] >= 0 and light_state[stop_signal_by_lane[ln]] == _RED:
            continue  # held by its light: the runner rule's case
        front = lane_s[i] + 0.5 * length[i]
        to_lane_end = 0.0 if inside else lane_length_m[ln] - front
        s_on = front if inside else 0.0
        d_in = to_lane_end + zone_in[cj, conn] - s_on
        d_out = to_lane_end + zone_out[cj, conn] - s_on + length[i]
        if not d_out > 0.0:
            continue
        a_i = accel[i] if moving_off else 0.0
        v_cap = _pmax(speed_limit[cj], speed[i])
        t_in = arrival_s(_pmax(d_in, 0.0), speed[i], a_i, v_cap)
        t_out = arrival_s(d_out, speed[i], a_i, v_cap)
        d = d_entry_m + zone_in[conn, cj]
        e_in = (math.sqrt(v_e * v_e + 2.0 * a * _pmax(d, 0.0)) - v_e) / a
        d = d_entry_m + zone_out[conn, cj] + len_e
        e_out = (math.sqrt(v_e * v_e + 2.0 * a * _pmax(d, 0.0)) - v_e) / a
        if t_in < e_out + m and t_out > e_in - m:
            first = _pmin(first, zone_in[conn, cj])
    return first


@njit(cache=True, error_model="numpy")
def entry_gate_rows(
    e: int,
    path_lanes: np.ndarray,
    speed: np.ndarray,
    yaw: np.ndarray,
    lane: np.ndarray,
    entry_heading_rad: float,
) -> np.ndarray:
    """Rows (ego first) of the entry gate's potential: the ego and every moving actor
    crossing or oncoming (heading differs by more than entry_heading_rad) not on its path;
    only the ego when there is none (SffReferencePolicy._entry_gate_blocked)."""
    n = speed.shape[0]
    out = np.empty(n + 1, np.int64)
    out[0] = e
    k = 1
    for i in range(n):
        if i == e or not speed[i] > 1.0:
            continue
        dyaw = abs((yaw[i] - yaw[e] + math.pi) % _TWO_PI - math.pi)
        if not dyaw > entry_heading_rad:
            continue
        on_path = False
        for q in range(path_lanes.shape[0]):
            if lane[i] == path_lanes[q]:
                on_path = True
                break
        if not on_path:
            out[k] = i
            k += 1
    return out[:k].copy()


@njit(cache=True, error_model="numpy")
def junction_hold(
    path_lanes: np.ndarray,
    path_start: np.ndarray,
    a_nom: float,
    e: int,
    speed: np.ndarray,
    accel: np.ndarray,
    yaw: np.ndarray,
    length: np.ndarray,
    lane: np.ndarray,
    lane_s: np.ndarray,
    next_connector: np.ndarray,
    light_state: np.ndarray,
    junction: np.ndarray,
    signal_junction: np.ndarray,
    lane_length_m: np.ndarray,
    stop_s_by_lane: np.ndarray,
    stop_signal_by_lane: np.ndarray,
    conflict: np.ndarray,
    zone_in: np.ndarray,
    zone_out: np.ndarray,
    comfort_brake_mps2: float,
    stop_gap_m: float,
    box_room_m: float,
    box_slow_mps: float,
    entry_reaction_s: float,
    entry_heading_rad: float,
    runner_horizon_s: float,
    runner_brake_mps2: float,
    gap_margin_s: float,
    gap_accel_mps2: float,
    speed_limit: np.ndarray,
    gap_start_accel_mps2: float,
    max_brake_mps2: float,
) -> tuple[float, int, np.ndarray, float]:
    """SffReferencePolicy._box_hold without the entry gate's potential: (d_entry [m] front
    bumper to the next junction's entry, inf if no rule applies; rule: HOLD_BOX or
    HOLD_RUNNER says hold there, 0 none; gate rows (ego first) whose potential the entry gate
    still has to evaluate, empty if it need not; d_wait [m] front bumper to the waiting point
    of the gap rule, inf if it does not hold). Inside a junction only the gap rule applies."""
    none = np.empty(0, np.int64)
    v_e = speed[e]
    if a_nom <= 0.0 and v_e < 0.2:
        return math.inf, 0, none, math.inf
    if junction[path_lanes[0]] >= 0:  # inside: wait before a conflict zone, if in time
        d_wait = _gap_wait(
            path_lanes[0], path_start[0] - 0.5 * length[e], e, speed, length, lane, lane_s,
            next_connector, light_state, junction, lane_length_m, stop_s_by_lane,
            stop_signal_by_lane, conflict, zone_in, zone_out, gap_margin_s, gap_accel_mps2,
            accel, speed_limit, gap_start_accel_mps2, stop_gap_m, max_brake_mps2,
        )  # fmt: skip
        return math.inf, 0, none, d_wait
    k = -1
    for q in range(1, path_lanes.shape[0]):
        if junction[path_lanes[q]] >= 0:
            k = q
            break
    if k < 0:
        return math.inf, 0, none, math.inf
    len_e = length[e]
    d_entry = path_start[k] - 0.5 * len_e
    if d_entry > 40.0 or k + 1 >= path_lanes.shape[0]:
        return math.inf, 0, none, math.inf
    conn_lane, exit_lane = path_lanes[k], path_lanes[k + 1]
    box = False
    if box_room_m >= 0.0:
        for i in range(speed.shape[0]):
            if i == e or not speed[i] < box_slow_mps:
                continue
            rear_s = lane_s[i] - 0.5 * length[i]
            if (lane[i] == conn_lane and lane_s[i] > 0.0) or (
                lane[i] == exit_lane and rear_s < len_e + box_room_m
            ):
                box = True
                break
    if box:
        return d_entry, HOLD_BOX, none, math.inf
    d_wait = _gap_wait(
        conn_lane, d_entry, e, speed, length, lane, lane_s, next_connector, light_state,
        junction, lane_length_m, stop_s_by_lane, stop_signal_by_lane, conflict, zone_in,
        zone_out, gap_margin_s, gap_accel_mps2, accel, speed_limit, gap_start_accel_mps2,
        stop_gap_m, max_brake_mps2,
    )  # fmt: skip
    stoppable = can_stop_comfortably(v_e, d_entry - stop_gap_m, comfort_brake_mps2)
    if not stoppable:  # the runner rule and the entry gate need a comfortable stop
        return d_entry, 0, none, d_wait
    if runner_horizon_s > 0.0 and runner_coming(
        junction[conn_lane], e, speed, accel, length, lane, lane_s, light_state,
        signal_junction, stop_s_by_lane, stop_signal_by_lane, runner_horizon_s,
        runner_brake_mps2,
    ):  # fmt: skip
        return d_entry, HOLD_RUNNER, none, d_wait
    if entry_reaction_s <= 0.0:
        return d_entry, 0, none, d_wait
    rows = entry_gate_rows(e, path_lanes, speed, yaw, lane, entry_heading_rad)
    return d_entry, 0, rows if rows.shape[0] > 1 else none, d_wait


@njit(cache=True, error_model="numpy")
def _gap_wait(
    conn: int,
    d_entry_m: float,
    e: int,
    speed: np.ndarray,
    length: np.ndarray,
    lane: np.ndarray,
    lane_s: np.ndarray,
    next_connector: np.ndarray,
    light_state: np.ndarray,
    junction: np.ndarray,
    lane_length_m: np.ndarray,
    stop_s_by_lane: np.ndarray,
    stop_signal_by_lane: np.ndarray,
    conflict: np.ndarray,
    zone_in: np.ndarray,
    zone_out: np.ndarray,
    gap_margin_s: float,
    gap_accel_mps2: float,
    accel: np.ndarray,
    speed_limit: np.ndarray,
    gap_start_accel_mps2: float,
    stop_gap_m: float,
    max_brake_mps2: float,
) -> float:
    """Front bumper to the waiting point [m]: the start of the first conflict zone on `conn`
    the gap rule finds too short, when a stop stop_gap_m before it is still possible at
    max_brake_mps2 (a clash is worth a firm stop); inf otherwise or when the rule is off."""
    if gap_margin_s < 0.0:
        return math.inf
    first = gap_clash(
        conn, d_entry_m, e, speed, length, lane, lane_s, next_connector, light_state,
        junction, lane_length_m, stop_s_by_lane, stop_signal_by_lane, conflict, zone_in,
        zone_out, gap_margin_s, gap_accel_mps2, accel, speed_limit, gap_start_accel_mps2,
    )  # fmt: skip
    d_wait = d_entry_m + first
    stop_m = d_wait - stop_gap_m
    if math.isfinite(d_wait) and can_stop_comfortably(speed[e], stop_m, max_brake_mps2):
        return d_wait
    return math.inf


# ---------------------------------------------------------------- candidates and selection
@njit(cache=True, error_model="numpy")
def candidate_grid(
    nominal_mps2: float,
    prev_mps2: float,
    max_brake_mps2: float,
    max_accel_mps2: float,
    jerk_step_mps2: float,
    n_coarse: int,
    nominal_round6: float,
) -> tuple[np.ndarray, int, bool]:
    """(grid, index of the nominal, ok) of sff_select.candidate_grid; nominal_round6: the
    clipped nominal rounded by Python's round(., 6) (correctly rounded: not reproduced here).
    ok is False, and the grid must come from the reference, when the rounded grid holds both
    +0.0 and -0.0 (which of them np.unique keeps depends on its sort)."""
    lo, hi = -max_brake_mps2, max_accel_mps2
    nom = _pmin(_pmax(nominal_mps2, lo), hi)
    prev = _pmin(_pmax(prev_mps2, lo), hi)
    raw = np.empty(n_coarse + 8)
    # np.linspace(lo, hi, n_coarse)
    div = n_coarse - 1
    delta = hi - lo
    step = delta / div
    for i in range(n_coarse):
        raw[i] = (i / div * delta if step == 0 else i * step) + lo
    raw[n_coarse - 1] = hi
    raw[n_coarse] = nom + -0.5
    raw[n_coarse + 1] = nom + -0.2
    raw[n_coarse + 2] = nom + 0.0
    raw[n_coarse + 3] = nom + 0.2
    raw[n_coarse + 4] = prev + jerk_step_mps2 * -1.0
    raw[n_coarse + 5] = prev + jerk_step_mps2 * 0.0
    raw[n_coarse + 6] = prev + jerk_step_mps2 * 1.0
    raw[n_coarse + 7] = nom
    pos_zero = neg_zero = False
    for i in range(raw.shape[0]):
        x = raw[i]
        x = hi if x > hi else (lo if x < lo else x)  # np.clip
        x = np.rint(x * 1e6) / 1e6  # np.round(x, 6)
        raw[i] = x
        if x == 0.0:
            if math.copysign(1.0, x) > 0:
                pos_zero = True
            else:
                neg_zero = True
    raw.sort()
    grid = np.empty(raw.shape[0])
    n = 0
    for i in range(raw.shape[0]):
        if n == 0 or raw[i] != grid[n - 1]:
            grid[n] = raw[i]
            n += 1
    grid = grid[:n].copy()
    best, i_nom = math.inf, 0
    for i in range(n):
        d = abs(grid[i] - nominal_round6)
        if d < best:
            best, i_nom = d, i
    return grid, i_nom, not (pos_zero and neg_zero)


@njit(cache=True, inline="always")
def _distance(v0: float, a0: float, r: float, b: float, tau: float) -> float:
    """profile.distance (as nb_kernels.distance; copied: see the module docstring)."""
    r1 = min(r, v0 / -a0) if a0 < 0 else r
    v1 = v0 + a0 * r1
    tau1 = min(tau, r1)
    tau2 = max(tau - r1, 0.0)
    tau2 = min(tau2, v1 / b)
    return v0 * tau1 + 0.5 * a0 * tau1 * tau1 + v1 * tau2 - 0.5 * b * tau2 * tau2


@njit(cache=True, inline="always")
def _stop_time(v0: float, a0: float, r: float, b: float) -> float:
    """profile.stop_time (as nb_kernels.stop_time)."""
    r1 = min(r, v0 / -a0) if a0 < 0 else r
    v1 = v0 + a0 * r1
    return r1 + v1 / b


@njit(cache=True, error_model="numpy")
def near_rows(
    e: int,
    a_max: float,
    x: np.ndarray,
    y: np.ndarray,
    speed: np.ndarray,
    accel: np.ndarray,
    length: np.ndarray,
    width: np.ndarray,
    kind: np.ndarray,
    brake_by_kind: np.ndarray,
    ego_reaction_s: float,
    other_reaction_s: float,
    margin_m: float,
    prune_radius_m: float,
    prune_slack_m: float,
) -> tuple[np.ndarray, int]:
    """(rows (ego first) whose claims may reach the ego's, the number of actors within the
    prune radius) of SffReferencePolicy._near; the ego holds max(a_max, its accel)."""
    n = x.shape[0]
    reach = np.empty(n)
    for i in range(n):
        b = brake_by_kind[np.int64(kind[i])]
        r = ego_reaction_s if i == e else other_reaction_s
        a = _pmax(a_max, accel[e]) if i == e else accel[i]
        v = _pmax(speed[i], 0.0)
        sigma = _distance(v, a, r, b, _stop_time(v, a, r, b))
        half = math.hypot(0.5 * length[i], 0.5 * width[i]) + margin_m
        reach[i] = sigma + half + prune_slack_m
    rows = np.empty(n, np.int64)
    rows[0] = e
    k = 1
    n_within = 0
    for i in range(n):
        if i == e:
            continue
        dist = math.hypot(x[i] - x[e], y[i] - y[e])
        if dist <= prune_radius_m:
            n_within += 1
            if dist < reach[i] + reach[e]:
                rows[k] = i
                k += 1
    return rows[:k].copy(), n_within


@njit(cache=True, error_model="numpy")
def select_step(
    grid: np.ndarray,
    nominal_index: int,
    rho_all: np.ndarray,
    rows: np.ndarray,
    e: int,
    ids: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    yaw: np.ndarray,
    speed: np.ndarray,
    length: np.ndarray,
    width: np.ndarray,
    prev_ids: np.ndarray,
    prev_rho: np.ndarray,
    prev_mps2: float,
    jerk_step_mps2: float,
    decay: float,
    tol: float,
    side_escape_mps: float,
    cross_escape_sin: float,
):
    """One step of the policy's choice (SffReferencePolicy.decide between the potential and
    the creep rule): rho_all (C + 1, R) of the grid's candidates and of the current
    acceleration against rows (ego first); the potentials of the previous step (prev_ids
    sorted, prev_rho); `_escapable`; `sff_select.select`. Returns (index, admissible (C,),
    rise (C,), target, binding, smoothed, ids and rho of the chosen candidate's positive
    pairs sorted by id, max rho of the nominal candidate, number admissible)."""
    c = grid.shape[0]
    m = rows.shape[0] - 1
    mm = max(m, 1)  # select() pads an empty neighbourhood with one zero column
    rho = np.zeros((c, mm))
    rho_ref = np.zeros(mm)
    rho_prev = np.zeros(mm)
    behind = np.zeros(mm, np.bool_)
    ce, se = math.cos(yaw[e]), math.sin(yaw[e])
    half = 0.5 * length[e]
    for j in range(m):
        for i in range(c):
            rho[i, j] = rho_all[i, j + 1]
        rho_ref[j] = rho_all[c, j + 1]
        r = rows[j + 1]
        for q in range(prev_ids.shape[0]):  # _rho_prev
            if prev_ids[q] == ids[r]:
                rho_prev[j] = prev_rho[q]
                break
        dx, dy = x[r] - x[e], y[r] - y[e]  # _escapable
        lon, lat = dx * ce + dy * se, -dx * se + dy * ce
        out = lon < -half
        if speed[e] < side_escape_mps:
            out = out or (abs(lat) > abs(lon) and lon < half and speed[r] > 0.5)
        if not out and cross_escape_sin > 0.0 and speed[r] > 1.0:
            ux, uy = math.cos(yaw[r]), math.sin(yaw[r])
            cr = ce * uy - se * ux  # sin of the crossing angle
            if abs(cr) > cross_escape_sin:
                t_e = (dx * uy - dy * ux) / cr  # crossing point along the ego's heading
                s_r = (dx * se - dy * ce) / cr  # ... along the actor's
                reach = 0.5 * (width[e] + width[r]) / abs(cr)  # where the two bodies can meet
                out = s_r > 0.0 and t_e - reach < half - CROSS_FRONT_M
        behind[j] = out
    # sff_select.select
    admissible = np.zeros(c, np.bool_)
    rise = np.zeros(c)
    target = np.empty(mm)
    rho_min = np.empty(mm)
    stuck_col, stuck_best = -1, -math.inf
    for j in range(mm):
        lo = rho[0, j]
        for i in range(1, c):
            lo = _pmin(lo, rho[i, j])
        rho_min[j] = lo
        if lo > 0.0 and not behind[j] and rho[0, j] > stuck_best:
            stuck_col, stuck_best = j, rho[0, j]
    index, binding, smoothed = 0, -1, False
    if stuck_col >= 0:  # unavoidable overlap ahead: the safety procedure itself
        admissible[0] = True
        for j in range(mm):
            target[j] = rho[0, j]
        binding = stuck_col
    else:
        excess = np.empty((c, mm))
        for j in range(mm):
            if rho_min[j] > 0.0:
                target[j] = rho_min[j]
            else:
                target[j] = _pmin(rho_prev[j], decay * rho_ref[j])
        any_adm = False
        for i in range(c):
            for j in range(mm):
                excess[i, j] = _pmax(rho[i, j] - target[j] - tol, 0.0)
            rise[i] = _pairwise_sum(excess[i], 0, mm)
            admissible[i] = rise[i] <= 0.0
            any_adm = any_adm or admissible[i]
        nominal = grid[nominal_index]
        pool = np.empty(c, np.bool_)
        if any_adm:
            any_pool = False
            for i in range(c):
                pool[i] = admissible[i] and abs(grid[i] - prev_mps2) <= jerk_step_mps2 + 1e-9
                any_pool = any_pool or pool[i]
            if any_pool:
                in_band = abs(grid[nominal_index] - prev_mps2) <= jerk_step_mps2 + 1e-9
                smoothed = not admissible[nominal_index] or not in_band
            else:
                for i in range(c):
                    pool[i] = admissible[i]
        else:
            low = rise[0]
            for i in range(1, c):
                low = _pmin(low, rise[i])
            for i in range(c):
                pool[i] = rise[i] <= low + tol
        best = math.inf
        for i in range(c):
            d = abs(grid[i] - nominal) + 1e-9 * grid[i] if pool[i] else math.inf
            if d < best:
                best, index = d, i
        ex_max, ex_arg = excess[nominal_index, 0], 0
        for j in range(1, mm):
            if excess[nominal_index, j] > ex_max:
                ex_max, ex_arg = excess[nominal_index, j], j
        r_max, r_arg = rho[index, 0], 0
        for j in range(1, mm):
            if rho[index, j] > r_max:
                r_max, r_arg = rho[index, j], j
        if ex_max > 0.0:
            binding = ex_arg
        elif r_max > 0.0:
            binding = r_arg
        smoothed = smoothed and binding < 0
    # the chosen candidate's positive pairs, sorted by actor id, for the next step
    hit_ids = np.empty(m, np.int64)
    hit_rho = np.empty(m)
    h = 0
    for j in range(m):
        if rho[index, j] > 0.0:
            hit_ids[h], hit_rho[h] = ids[rows[j + 1]], rho[index, j]
            h += 1
    order = np.argsort(hit_ids[:h])
    rho_nom = 0.0
    if m > 0:
        rho_nom = rho[nominal_index, 0]
        for j in range(1, m):
            rho_nom = max(rho_nom, rho[nominal_index, j])
    n_adm = 0
    for i in range(c):
        n_adm += 1 if admissible[i] else 0
    return (
        index, admissible, rise, target, binding, smoothed, hit_ids[:h][order],
        hit_rho[:h][order], rho_nom, n_adm,
    )  # fmt: skip


# ---------------------------------------------------------------- lateral
@njit(cache=True, error_model="numpy")
def pursuit_point(
    succ_start: np.ndarray,
    succ: np.ndarray,
    length_m: np.ndarray,
    lane_start: np.ndarray,
    points: np.ndarray,
    s_vertex: np.ndarray,
    s_global: np.ndarray,
    lanes: np.ndarray,
    lane: int,
    s_m: float,
) -> tuple[float, float]:
    """sff_lateral.pursuit_point with RoadMap.pose_at: the point at arc length s_m [m] of
    `lane` continued along `lanes`. s_vertex, s_global: RoadMap.s and RoadMap._s_global."""
    n_path = lanes.shape[0]
    k = -1
    for q in range(n_path):
        if lanes[q] == lane:
            k = q
            break
    cur = lane
    s = s_m
    while s > length_m[cur]:
        nxt = lanes[k + 1] if 0 <= k < n_path - 1 else -1
        if nxt < 0:
            if succ_start[cur + 1] == succ_start[cur]:
                s = length_m[cur]
                break
            nxt = succ[succ_start[cur]]
        s -= length_m[cur]
        cur, k = nxt, k + 1
    x, y, _ = lane_pose(cur, s, length_m, lane_start, points, s_vertex, s_global)
    return x, y


@njit(cache=True)
def lane_pose(
    lane: int,
    s_m: float,
    length_m: np.ndarray,
    lane_start: np.ndarray,
    points: np.ndarray,
    s_vertex: np.ndarray,
    s_global: np.ndarray,
) -> tuple[float, float, float]:
    """RoadMap.pose_at for one point: (x, y [m], heading [rad]) at arc length s_m of `lane`
    (clipped to the lane). s_vertex, s_global: RoadMap.s and RoadMap._s_global."""
    ln = length_m[lane]
    s = ln if s_m > ln else (0.0 if s_m < 0.0 else s_m)
    lo = lane_start[lane]
    hi = lane_start[lane + 1] - 1
    g = s_global[lo] + s
    i = np.searchsorted(s_global, g, side="right") - 1
    i = min(max(i, lo), hi - 1)
    sx = points[i + 1, 0] - points[i, 0]
    sy = points[i + 1, 1] - points[i, 1]
    seg_len = _pmax(math.sqrt(sx * sx + sy * sy), 1e-12)
    f = (s - s_vertex[i]) / seg_len
    return points[i, 0] + sx * f, points[i, 1] + sy * f, math.atan2(sy, sx)


@njit(cache=True)
def same_as_chain(chain: np.ndarray, n_lanes: int, lane: int, path: np.ndarray) -> bool:
    """Whether `path` starts at `lane` and agrees with its default chain as far as both go
    (SffReferencePolicy._rho: then the claim is the same without the route)."""
    if lane < 0 or lane >= n_lanes or path.shape[0] == 0 or path[0] != lane:
        return False
    for q in range(min(path.shape[0], chain.shape[1])):  # noqa: SIM110 (numba)
        if chain[lane, q] != path[q]:
            return False
    return True


# ---------------------------------------------------------------- cut-in ghosts
@njit(cache=True)
def _on(path_lanes: np.ndarray, lane: int) -> bool:
    """Whether `lane` is one of `path_lanes`."""
    found = False
    for q in range(path_lanes.shape[0]):
        found = found or path_lanes[q] == lane
    return found


@njit(cache=True)
def ghost_rows(
    flags: np.ndarray,
    lane: np.ndarray,
    yaw: np.ndarray,
    lane_s: np.ndarray,
    e: int,
    path_lanes: np.ndarray,
    junction: np.ndarray,
    left: np.ndarray,
    right: np.ndarray,
    length_m: np.ndarray,
    lane_start: np.ndarray,
    points: np.ndarray,
    s_vertex: np.ndarray,
    s_global: np.ndarray,
    cue_rad: float,
) -> np.ndarray:
    """(K, 5) rows: actor row, target lane, x, y, heading of each ghost (one array: numba
    returns it at a fraction of the cost of five) (`sff_cutin.cut_in_ghosts_reference`)."""
    n = flags.shape[0]
    n_lanes = junction.shape[0]
    out = np.empty((n, 5))
    k = 0
    for i in range(n):
        if i == e or (flags[i] & _F_LC) == 0 or (flags[i] & _F_COLLIDED) != 0:
            continue
        ln = lane[i]
        if ln < 0 or ln >= n_lanes or junction[ln] >= 0 or _on(path_lanes, ln):
            continue
        lf, rt = left[ln], right[ln]
        left_on = lf >= 0 and _on(path_lanes, lf)
        right_on = rt >= 0 and _on(path_lanes, rt)
        if not (left_on or right_on):
            continue
        _, _, head = lane_pose(ln, lane_s[i], length_m, lane_start, points, s_vertex, s_global)
        turn = (yaw[i] - head + np.pi) % (2.0 * np.pi) - np.pi
        if left_on and turn > cue_rad:
            tg = lf
        elif right_on and turn < -cue_rad:
            tg = rt
        else:
            continue
        s_t = lane_s[i] * length_m[tg] / max(length_m[ln], 1e-9)
        px, py, ph = lane_pose(tg, s_t, length_m, lane_start, points, s_vertex, s_global)
        out[k, 0], out[k, 1], out[k, 2], out[k, 3], out[k, 4] = i, tg, px, py, ph
        k += 1
    return out[:k].copy()
