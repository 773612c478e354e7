"""Local planner: desired speed, lights, lane changes, and the aggression draws they use.

- Desired speed: the lane speed limit times the driver's speed factor, lowered before slower
  (curved) lanes ahead so that v^2 <= v_lane^2 + 2 (CURVE_BRAKE_SHARE * comfort brake) dist.
- Lights: at the first stop line ahead the driver draws once per approach whether it runs the
  light (p_ignore_light). Otherwise it stops on red if it can (v^2 <= 2 max_brake dist +
  RED_SLACK_M2PS2, or slower than RED_CREEP_MPS), and on yellow unless it cannot stop
  comfortably (v^2 > 2 comfort_brake dist + YELLOW_SLACK_M2PS2): then it commits and goes.
- Lane changes: when the route needs one (away from both lane ends), or at random / forced
  (drawn per step); the target gap is checked with MOBIL's safety criterion (nobody brakes
  harder than lane_change_safe_brake_mps2, no car within MIN_LC_GAP_M) unless the change is
  blind (p_ignore_vehicles, drawn per change). A needed change that finds no gap waits before
  the lane end. A change lasts lane_change_s; it is abandoned when the localisation moved
  elsewhere or after LC_GIVE_UP_FACTOR times its duration.
"""

from __future__ import annotations

import math

from simulator.driver.longitudinal import idm_term
from simulator.driver.params import (
    F_IGNORING_LIGHTS,
    F_IGNORING_VEHICLES,
    F_LANE_CHANGING,
    MIN_GAP_M,
    RED,
    U_BLIND_LC,
    U_FORCED_LC,
    U_LIGHT,
    U_RANDOM_LC,
    YELLOW,
    tighter,
)
from simulator.driver.route import route_hop
from simulator.kernels import helper
from simulator.state import (
    REASON_CRUISE,
    REASON_CURVE,
    REASON_LANE_END,
    REASON_RED,
    REASON_YELLOW,
)

MIN_DESIRED_SPEED_MPS = 0.5
CURVE_BRAKE_SHARE = 0.6  # of the comfortable brake, to slow down before a slower lane
PASSED_LINE_M = 0.5  # a stop line this far behind the front is passed
YELLOW_SLACK_M2PS2 = 0.5
RED_SLACK_M2PS2 = 1.0
RED_CREEP_MPS = 1.0
MIN_STOP_DIST_M = 0.01
LC_GIVE_UP_FACTOR = 2.5
LC_END_MARGIN_M = 3.0  # a needed change starts this far from both lane ends
RANDOM_LC_START_M, RANDOM_LC_END_M = 10.0, 30.0  # random changes: from start, before the end
RANDOM_LC_MIN_SPEED_MPS = 2.0
SIDE_CHECK_M = 3.0  # beside-me check: longitudinal overlap margin
SIDE_CHECK_RADIUS_M = 8.0
SIDE_CHECK_LAT_M = 1.0
MIN_LC_GAP_M = 2.0
LANE_END_STOP_M = 2.0  # a waiting lane change stops this far before the lane end


@helper
def update_lane_change(i, prm, geo, actors, memory):
    """Advance row i's lane change by one step; end it when done or abandoned (then clear the
    LANE_CHANGING / IGNORING_VEHICLES flags)."""
    li = actors.lane[i]
    lc_target, lc_t = memory.lc_target, memory.lc_t
    lc_dur = prm.lane_change_s
    if lc_target[i] >= 0:
        lc_t[i] += prm.dt_s
        if lc_target[i] != li and lc_target[i] != geo.left[li] and lc_target[i] != geo.right[li]:
            lc_target[i] = -1  # localisation moved elsewhere: abandon
        elif (lc_t[i] >= lc_dur and lc_target[i] == li) or lc_t[i] > LC_GIVE_UP_FACTOR * lc_dur:
            lc_target[i] = -1
    if lc_target[i] < 0:
        actors.flags[i] &= ~(F_LANE_CHANGING | F_IGNORING_VEHICLES)
        memory.ignore_vehicles[i] = False


@helper
def reference_lane(i, geo, actors, memory):
    """(lane, s [m]) row i drives by: its lane change target (s scaled to that lane's
    length) or its own lane."""
    li = actors.lane[i]
    ref = memory.lc_target[i] if memory.lc_target[i] >= 0 else li
    s = actors.s[i]
    s_ref = s if ref == li else s * geo.length[ref] / max(geo.length[li], 1e-9)
    return ref, s_ref


@helper
def desired_speed(i, ref, geo, actors, nb, n_path):
    """(v0 [m/s], reason): the speed row i wants on its reference lane `ref`, lowered for the
    slower lanes of its path (REASON_CURVE then, else REASON_CRUISE)."""
    vfac, L, bc = actors.speed_factor[i], actors.length[i], actors.comfort_brake[i]
    vlim, path_l, path_d = geo.speed_limit, nb.path_lane, nb.path_dist
    v0 = max(vlim[ref] * vfac, MIN_DESIRED_SPEED_MPS)
    reason = REASON_CRUISE
    for k in range(1, n_path):
        vl = vlim[path_l[k]] * vfac
        dist = max(path_d[k] - 0.5 * L, 0.0)
        va = math.sqrt(vl * vl + 2.0 * CURVE_BRAKE_SHARE * bc * dist)
        if va < v0:
            v0 = va
            reason = REASON_CURVE
    return v0, reason


@helper
def light_ahead(i, u, prm, geo, actors, memory, light, nb, n_path, b):
    """(b, runs_light): `b` tightened by the first stop line ahead of row i that it stops at
    (REASON_RED / REASON_YELLOW, row -1, distance front to line [m]); runs_light is True when
    row i decided (u[i, U_LIGHT] < p_ignore_light, once per approach) to run that light."""
    L, vi = actors.length[i], actors.speed[i]
    bc, bm = actors.comfort_brake[i], actors.max_brake[i]
    flags, stop_s, stop_signal = actors.flags, geo.stop_s, geo.stop_signal
    path_l, path_d = nb.path_lane, nb.path_dist
    light_lane, ignore_light, committed = memory.light_lane, memory.ignore_light, memory.committed
    runs = False
    for k in range(n_path):
        lk = path_l[k]
        if stop_s[lk] < 0.0:
            continue
        dstop = path_d[k] + stop_s[lk] - 0.5 * L
        if k == 0 and dstop < -PASSED_LINE_M:
            continue  # front already past this line
        if light_lane[i] != lk:
            light_lane[i] = lk
            ignore_light[i] = u[i, U_LIGHT] < prm.p_ignore_light
            committed[i] = False
        st = light[stop_signal[lk]]
        if ignore_light[i]:
            runs = True
            flags[i] |= F_IGNORING_LIGHTS
            break
        flags[i] &= ~F_IGNORING_LIGHTS
        if (
            st == YELLOW
            and not committed[i]
            and vi * vi > 2.0 * bc * max(dstop, 0.0) + YELLOW_SLACK_M2PS2
        ):
            committed[i] = True  # cannot stop comfortably: go on yellow
        stop = False
        if st == YELLOW and not committed[i]:
            stop = True
        elif st == RED and not committed[i]:
            stop = (
                vi * vi <= 2.0 * bm * max(dstop, MIN_STOP_DIST_M) + RED_SLACK_M2PS2
                or vi < RED_CREEP_MPS
            )
        if stop and dstop < prm.lookahead_m:
            term = idm_term(
                vi, vi, dstop, actors.max_accel[i], bc, prm.idm_headway_s, prm.idm_stop_gap_m
            )
            b = tighter(b, term, -1, dstop, REASON_RED if st == RED else REASON_YELLOW)
        break
    if not runs and light_lane[i] >= 0 and stop_s[path_l[0]] < 0.0:
        flags[i] &= ~F_IGNORING_LIGHTS
    return b, runs


@helper
def choose_lane_change(i, u, prm, geo, actors, memory):
    """(target lane or -1, needed): the lane row i wants to change to now. Needed when its
    route's next hop is a neighbour (started away from both lane ends); else at random
    (u[i, U_RANDOM_LC] < p_random_lane_change) or forced (u[i, U_FORCED_LC] <
    p_forced_lane_change), on a side drawn from the same uniforms."""
    li = actors.lane[i]
    s, vi = actors.s[i], actors.speed[i]
    left, right, length = geo.left, geo.right, geo.length
    nh = route_hop(geo, li, memory.dest_lane[i])
    needed = nh >= 0 and (nh == left[li] or nh == right[li])
    tgt = -1
    if needed:
        if LC_END_MARGIN_M < s < length[li] - LC_END_MARGIN_M:
            tgt = nh
    elif (
        RANDOM_LC_START_M < s < length[li] - RANDOM_LC_END_M
        and vi > RANDOM_LC_MIN_SPEED_MPS
        and (
            u[i, U_RANDOM_LC] < prm.p_random_lane_change
            or u[i, U_FORCED_LC] < prm.p_forced_lane_change
        )
    ):
        side = left[li] if (u[i, U_RANDOM_LC] + u[i, U_FORCED_LC]) * 1e4 % 2.0 < 1.0 else right[li]
        tgt = side if side >= 0 else (left[li] if left[li] >= 0 else right[li])
    return tgt, needed


@helper
def gap_is_free(i, tgt, prm, geo, actors, memory, nb):
    """Whether row i may change to lane `tgt` (MOBIL safety criterion): nobody beside it on
    that side, no vehicle on (or changing into) `tgt` within MIN_LC_GAP_M, and neither the
    new leader nor the new follower would have to brake harder than the safe brake."""
    x, y, v, L, lane, s = actors.x, actors.y, actors.speed, actors.length, actors.lane, actors.s
    amax_a, bcomf_a, lc_target, left = (
        actors.max_accel,
        actors.comfort_brake,
        memory.lc_target,
        geo.left,
    )
    li = lane[i]
    vi, amax, bc = v[i], amax_a[i], bcomf_a[i]
    ci, si = nb.cos_yaw[i], nb.sin_yaw[i]
    T, s0 = prm.idm_headway_s, prm.idm_gap_m
    sb = s[i] * geo.length[tgt] / max(geo.length[li], 1e-9)
    for j in range(x.shape[0]):
        if j == i:
            continue
        dx = x[j] - x[i]
        dy = y[j] - y[i]
        lon = dx * ci + dy * si
        if lane[j] == tgt or lc_target[j] == tgt:
            dl = s[j] - sb if lane[j] == tgt else lon
        elif (
            abs(lon) < 0.5 * (L[i] + L[j]) + SIDE_CHECK_M
            and dx * dx + dy * dy < SIDE_CHECK_RADIUS_M**2
        ):
            lat = -dx * si + dy * ci
            side_ok = (lat > 0.0) == (tgt == left[li])
            if side_ok and abs(lat) > SIDE_CHECK_LAT_M:
                return False
            continue
        else:
            continue
        gap = abs(dl) - 0.5 * (L[i] + L[j])
        if gap < MIN_LC_GAP_M:
            return False
        if dl > 0.0:  # new leader: my braking behind it
            term = idm_term(vi, vi - v[j], gap, amax, bc, T, s0)
        else:  # new follower: its braking behind me
            term = idm_term(v[j], v[j] - vi, gap, amax_a[j], bcomf_a[j], T, s0)
            term *= amax_a[j] / amax
        if amax * (1.0 - term) < -prm.lane_change_safe_brake_mps2:
            return False
    return True


@helper
def plan_lane_change(i, u, prm, geo, actors, memory, nb, ref, s_ref, b):
    """(b, ref, s_ref): start a lane change of row i when it wants one and may (then it drives
    by the target lane: ref, s_ref [m]); a needed change without a gap tightens `b` by the
    lane end (REASON_LANE_END, row -1, distance [m])."""
    li = actors.lane[i]
    if memory.lc_target[i] >= 0 or geo.junction[li] >= 0:
        return b, ref, s_ref
    tgt, needed = choose_lane_change(i, u, prm, geo, actors, memory)
    if tgt < 0:
        return b, ref, s_ref
    blind = u[i, U_BLIND_LC] < prm.p_ignore_vehicles
    if blind or gap_is_free(i, tgt, prm, geo, actors, memory, nb):
        memory.lc_target[i] = tgt
        memory.lc_t[i] = 0.0
        sgn = 1.0 if tgt == geo.left[li] else -1.0
        memory.lc_d0[i] = actors.d[i] - sgn * 0.5 * (geo.width[li] + geo.width[tgt])
        actors.flags[i] |= F_LANE_CHANGING
        if blind:
            actors.flags[i] |= F_IGNORING_VEHICLES
            memory.ignore_vehicles[i] = True
        return b, tgt, actors.s[i] * geo.length[tgt] / max(geo.length[li], 1e-9)
    if needed:
        vi = actors.speed[i]
        dend = geo.length[li] - actors.s[i] - 0.5 * actors.length[i] - LANE_END_STOP_M
        term = idm_term(
            vi,
            vi,
            max(dend, MIN_GAP_M),
            actors.max_accel[i],
            actors.comfort_brake[i],
            prm.idm_headway_s,
            prm.idm_stop_gap_m,
        )
        if dend < prm.lookahead_m:
            b = tighter(b, term, -1, dend, REASON_LANE_END)
    return b, ref, s_ref
