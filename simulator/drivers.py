"""The NPC driver model, vectorised over any subset of rows with the whole scene as context.

Per row, a priority cascade (CARLA-agent style) inside one numba kernel:
1. path: the lanes ahead on the route (next-hop table) within `lookahead_m`;
2. longitudinal: IDM (Treiber) against the most constraining of: the nearest vehicle on the
   path or in a short body-frame corridor ahead, the stop line of a red / yellow light, the
   entry of a junction connector whose conflict zone another vehicle with priority occupies or
   will reach within `junction_gap_s`, the end of the lane while a needed lane change waits
   for a gap; the desired speed falls before slower (curved) lanes ahead;
3. lane changes: when the route needs one, at random (fixed probability), or forced by the
   aggression level; the gap is checked with the MOBIL safety criterion unless the driver
   ignores its surroundings for this change; the change is a smooth lateral move over
   `lane_change_s`;
4. lateral: pure pursuit of a point on the (target) lane centre line.

Aggression draws are made per encounter from the uniforms `u` (N, 4) the caller draws from its
seeded generator: u[:, 0] light decision, u[:, 1] random lane change, u[:, 2] forced lane change,
u[:, 3] blind lane change.

Entry points: `drive` (any rows of a `Scene`), `drive_one` (one row, arrays passed directly: the
fast path of the ego policies); the world's step kernel calls `_drive_kernel` itself. The kernel
skips work only where the full test would reject anyway (actors out of reach, off the path,
away from the junction), so every entry gives the same result to the bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from sffaudit.log import ActorFlag, LightState
from simulator import lanekernels
from simulator.config import AggressionLevel, DriverParams
from simulator.lanekernels import point_at, watch_sources
from simulator.state import REASON_COLLIDED, DriverState, Scene

_F_COLLIDED = int(ActorFlag.COLLIDED)
_F_LC = int(ActorFlag.LANE_CHANGING)
_F_IGN_L = int(ActorFlag.IGNORING_LIGHTS)
_F_IGN_V = int(ActorFlag.IGNORING_VEHICLES)
_RED, _YELLOW = int(LightState.RED), int(LightState.YELLOW)
_MAX_PATH = 10


@dataclass(frozen=True)
class DriveOutput:
    """Per selected row (M,): accel [m/s^2], steer [rad], reason code (state.REASON_*),
    binding row (-1 none; the actor or -1 for a light / lane end), binding distance [m]
    (bumper gap to the actor or front-to-stop-point distance)."""

    accel: np.ndarray
    steer: np.ndarray
    reason: np.ndarray
    binding_row: np.ndarray
    binding_dist_m: np.ndarray


def param_vector(
    p: DriverParams, aggression: AggressionLevel, dt_s: float, random_lane_changes: bool = True
) -> np.ndarray:
    """Pack the driver parameters for the kernel (float64 vector)."""
    return np.array(
        [
            p.idm_headway_s,
            p.idm_gap_m,
            p.idm_stop_gap_m,
            p.idm_delta,
            p.lookahead_m,
            p.pursuit_gain_s,
            p.pursuit_min_m,
            p.lane_change_s,
            p.p_random_lane_change if random_lane_changes else 0.0,
            p.lane_change_safe_brake_mps2,
            p.junction_gap_s,
            p.junction_watch_m,
            aggression.p_ignore_light,
            aggression.p_ignore_vehicles,
            aggression.p_forced_lane_change if random_lane_changes else 0.0,
            dt_s,
        ],
        dtype=np.float64,
    )


def drive(
    scene: Scene, rows: np.ndarray, state: DriverState, params: np.ndarray, u: np.ndarray
) -> DriveOutput:
    """Controls for `rows` (M,) int64 of `scene`; updates `state` and `scene.flags` in place.

    params: `param_vector(...)`; u: (N, 4) uniforms in [0, 1) for the aggression draws.
    """
    m = rows.shape[0]
    accel = np.zeros(m)
    steer = np.zeros(m)
    reason = np.zeros(m, np.int8)
    bind = np.full(m, -1, np.int64)
    bdist = np.zeros(m)
    spec = np.stack(
        [
            scene.wheelbase,
            scene.max_accel,
            scene.comfort_brake,
            scene.max_brake,
            scene.max_steer,
            scene.speed_factor,
        ]
    ).astype(np.float64)
    _drive_kernel(
        rows.astype(np.int64),
        u,
        params,
        *scene.geometry.packed,
        scene.x,
        scene.y,
        scene.yaw,
        scene.speed,
        scene.length,
        scene.width,
        spec,
        scene.lane,
        scene.s,
        scene.d,
        scene.next_conn,
        scene.prev_lane,
        scene.flags,
        scene.light_state,
        state.f,
        state.i,
        state.b,
        accel,
        steer,
        reason,
        bind,
        bdist,
    )
    return DriveOutput(accel, steer, reason, bind, bdist)


@njit(cache=True)
def drive_one(
    row,
    u,
    params,
    lane_f,
    lane_i,
    rank,
    lane_start,
    pts,
    vs,
    conflict,
    zones,
    hops,
    x,
    y,
    yaw,
    v,
    L,
    W,
    spec,
    lane,
    s,
    d,
    next_conn,
    prev_lane,
    flags,
    light,
    drv_f,
    drv_i,
    drv_b,
):
    """`drive` for a single row with the arrays passed directly (the ego policies' fast path):
    geometry as `*LaneGeometry.packed`, spec (6, N) rows wheelbase, max_accel, comfort_brake,
    max_brake, max_steer, speed_factor; driver state as `state.f, state.i, state.b`. Returns
    (accel, steer, reason, binding_row, binding_dist_m)."""
    rows = np.full(1, row, np.int64)
    out_a = np.zeros(1)
    out_steer = np.zeros(1)
    out_reason = np.zeros(1, np.int8)
    out_bind = np.full(1, -1, np.int64)
    out_dist = np.zeros(1)
    _drive_kernel(
        rows,
        u,
        params,
        lane_f,
        lane_i,
        rank,
        lane_start,
        pts,
        vs,
        conflict,
        zones,
        hops,
        x,
        y,
        yaw,
        v,
        L,
        W,
        spec,
        lane,
        s,
        d,
        next_conn,
        prev_lane,
        flags,
        light,
        drv_f,
        drv_i,
        drv_b,
        out_a,
        out_steer,
        out_reason,
        out_bind,
        out_dist,
    )
    return out_a[0], out_steer[0], out_reason[0], out_bind[0], out_dist[0]


@njit(cache=True)
def _idm_term(v, dv, gap, amax, b, T, s0):
    """IDM interaction term (s*/gap)^2 for a leader at bumper gap `gap` closing at dv."""
    sstar = s0 + max(0.0, v * T + v * dv / (2.0 * math.sqrt(amax * b)))
    return (sstar / max(gap, 0.05)) ** 2


@njit(cache=True)
def _drive_kernel(
    rows,
    u,
    p,
    lane_f,
    lane_i,
    rank,
    lane_start,
    pts,
    vs,
    conflict,
    zones,
    hops,
    x,
    y,
    yaw,
    v,
    L,
    W,
    spec,
    lane,
    s,
    d,
    next_conn,
    prev_lane,
    flags,
    light,
    drv_f,
    drv_i,
    drv_b,
    out_a,
    out_steer,
    out_reason,
    out_bind,
    out_dist,
):
    length, lwidth, vlim, stop_s = lane_f[0], lane_f[1], lane_f[2], lane_f[3]
    left, right, junction, stop_signal = lane_i[0], lane_i[1], lane_i[2], lane_i[3]
    zin, zout = zones[0], zones[1]
    next_hop, toward = hops[0], hops[1]
    wb, amax_a, bcomf_a, bmax_a, smax_a, vfac = spec[0], spec[1], spec[2], spec[3], spec[4], spec[5]
    lc_t, lc_d0 = drv_f[1], drv_f[2]
    dest, lc_target, light_lane = drv_i[0], drv_i[1], drv_i[2]
    ignore_light, committed, ignore_veh = drv_b[0], drv_b[1], drv_b[2]
    T, s0, s0_stop, delta, look = p[0], p[1], p[2], p[3], p[4]
    pp_gain, pp_min, lc_dur, p_rand, b_safe = p[5], p[6], p[7], p[8], p[9]
    gap_s, watch_m, p_ign_l, p_ign_v, p_forced, dt = p[10], p[11], p[12], p[13], p[14], p[15]
    n = x.shape[0]
    path_l = np.empty(_MAX_PATH, np.int64)
    path_d = np.empty(_MAX_PATH)
    # Prefilters that only skip actors the full tests below would reject, so the result is
    # the same: on_path[lane] == r + 1 marks the lanes of row r's path; bucket[J, :n_in[J]]
    # lists, in row order, the actors inside junction J, just out of it or heading into it
    # (lane, prev_lane, next_conn and s do not change during this call).
    on_path = np.zeros(length.shape[0], np.int64)
    near = np.empty(n, np.int64)
    # cos / sin of each actor's yaw, computed once when first needed; half_diag: half the box
    # diagonal, the largest lateral half extent a box can have at any heading
    cos_yaw = np.empty(n)
    sin_yaw = np.empty(n)
    have_cs = np.zeros(n, np.bool_)
    half_diag = np.empty(n)
    for j in range(n):
        half_diag[j] = 0.5 * math.sqrt(W[j] * W[j] + L[j] * L[j])
    n_junctions = 1
    for ln in range(junction.shape[0]):
        n_junctions = max(n_junctions, junction[ln] + 1)
    bucket = np.empty((n_junctions, n), np.int64)
    n_in = np.zeros(n_junctions, np.int64)
    for j in range(n):
        jj = junction[lane[j]]
        if jj >= 0:
            bucket[jj, n_in[jj]] = j
            n_in[jj] += 1
            continue
        if prev_lane[j] >= 0:
            jj = junction[prev_lane[j]]
            if jj >= 0:
                bucket[jj, n_in[jj]] = j
                n_in[jj] += 1
        if next_conn[j] >= 0:
            jn = junction[next_conn[j]]
            if jn >= 0 and jn != jj:
                bucket[jn, n_in[jn]] = j
                n_in[jn] += 1
    for r in range(rows.shape[0]):
        i = rows[r]
        amax, bc, bm = amax_a[i], bcomf_a[i], bmax_a[i]
        if flags[i] & _F_COLLIDED:
            out_a[r] = -bm
            out_steer[r] = 0.0
            out_reason[r] = REASON_COLLIDED
            out_bind[r] = -1
            out_dist[r] = 0.0
            continue
        vi = v[i]
        li = lane[i]
        dst = dest[i]
        # ---- lane change bookkeeping
        if lc_target[i] >= 0:
            lc_t[i] += dt
            if lc_target[i] != li and lc_target[i] != left[li] and lc_target[i] != right[li]:
                lc_target[i] = -1  # localisation moved elsewhere: abandon
            elif (lc_t[i] >= lc_dur and lc_target[i] == li) or lc_t[i] > 2.5 * lc_dur:
                lc_target[i] = -1
        if lc_target[i] < 0:
            flags[i] &= ~(_F_LC | _F_IGN_V)
            ignore_veh[i] = False
        ref = lc_target[i] if lc_target[i] >= 0 else li
        s_ref = s[i] if ref == li else s[i] * length[ref] / max(length[li], 1e-9)
        # ---- path along the route
        path_l[0] = ref
        path_d[0] = -s_ref
        n_path = 1
        cur = ref
        while n_path < _MAX_PATH and path_d[n_path - 1] + length[cur] < look:
            nxt = toward[dst, cur]
            if nxt < 0:
                break
            path_l[n_path] = nxt
            path_d[n_path] = path_d[n_path - 1] + length[cur]
            n_path += 1
            cur = nxt
        for k in range(n_path):
            on_path[path_l[k]] = r + 1
        v0 = max(vlim[ref] * vfac[i], 0.5)
        reason = 0
        # slower lanes ahead: v^2 <= v_lane^2 + 2 b dist
        for k in range(1, n_path):
            vl = vlim[path_l[k]] * vfac[i]
            dist = max(path_d[k] - 0.5 * L[i], 0.0)
            va = math.sqrt(vl * vl + 2.0 * 0.6 * bc * dist)
            if va < v0:
                v0 = va
                reason = 6
        best = 0.0  # max interaction term
        bind = -1
        bdist = 0.0
        # ---- vehicles on the path or in the corridor ahead
        if not have_cs[i]:
            cos_yaw[i], sin_yaw[i] = math.cos(yaw[i]), math.sin(yaw[i])
            have_cs[i] = True
        ci, si = cos_yaw[i], sin_yaw[i]
        look2 = (look + 10.0) ** 2
        # the actors within reach, in row order (a branch-free pass, then only those)
        n_near = 0
        for j in range(n):
            dx = x[j] - x[i]
            dy = y[j] - y[i]
            near[n_near] = j
            n_near += (not dx * dx + dy * dy > look2) & (j != i)
        for q in range(n_near):
            j = near[q]
            dx = x[j] - x[i]
            dy = y[j] - y[i]
            lj = lane[j]
            gap = 1e9
            lt = lc_target[j]
            for k in range(
                n_path if on_path[lj] == r + 1 or (lt >= 0 and on_path[lt] == r + 1) else 0
            ):
                if lj == path_l[k] or (lc_target[j] == path_l[k] and lc_t[j] > 0.3):
                    dd = path_d[k] + s[j]
                    if k == 0 and lj != path_l[0]:
                        dd = path_d[0] + s[j] * length[path_l[0]] / max(length[lj], 1e-9)
                    if dd > 0.0:
                        gap = dd - 0.5 * (L[i] + L[j])
                        break
            lon = dx * ci + dy * si
            if gap > 1e8 and 0.0 < lon < 25.0:
                lat = -dx * si + dy * ci
                # The exact test below needs cos / sin of the relative heading; skip it where it
                # must fail: |lat| beyond any lateral extent j can have, or headings apart by
                # clearly more than acos(0.3) (the margins are far above rounding error).
                maybe = abs(lat) < 0.5 * W[i] + half_diag[j] + 0.3 + 1e-6
                if maybe:
                    if not have_cs[j]:
                        cos_yaw[j], sin_yaw[j] = math.cos(yaw[j]), math.sin(yaw[j])
                        have_cs[j] = True
                    maybe = cos_yaw[j] * ci + sin_yaw[j] * si >= 0.3 - 1e-6
                if maybe:
                    cdy = math.cos(yaw[j] - yaw[i])
                    sdy = abs(math.sin(yaw[j] - yaw[i]))
                    half_j = 0.5 * W[j] * abs(cdy) + 0.5 * L[j] * sdy  # j's lateral half extent
                    if abs(lat) < 0.5 * W[i] + half_j + 0.3 and cdy > 0.3:
                        gap = lon - 0.5 * L[i] - (0.5 * L[j] * abs(cdy) + 0.5 * W[j] * sdy)
            if gap < look:
                # a standing leader: v * cos is a signed zero, which leaves the term unchanged
                vj_along = 0.0 if v[j] == 0.0 else v[j] * math.cos(yaw[j] - yaw[i])
                term = _idm_term(vi, vi - vj_along, gap, amax, bc, T, s0)
                if term > best:
                    best = term
                    bind = j
                    bdist = gap
                    reason = 1
        # ---- stop line and light
        ign_light = False
        for k in range(n_path):
            lk = path_l[k]
            if stop_s[lk] < 0.0:
                continue
            dstop = path_d[k] + stop_s[lk] - 0.5 * L[i]
            if k == 0 and dstop < -0.5:
                continue  # front already past this line
            if light_lane[i] != lk:
                light_lane[i] = lk
                ignore_light[i] = u[i, 0] < p_ign_l
                committed[i] = False
            st = light[stop_signal[lk]]
            if ignore_light[i]:
                ign_light = True
                flags[i] |= _F_IGN_L
                break
            flags[i] &= ~_F_IGN_L
            if st == _YELLOW and not committed[i] and vi * vi > 2.0 * bc * max(dstop, 0.0) + 0.5:
                committed[i] = True  # cannot stop comfortably: go on yellow
            stop = False
            if st == _YELLOW and not committed[i]:
                stop = True
            elif st == _RED and not committed[i]:
                stop = vi * vi <= 2.0 * bm * max(dstop, 0.01) + 1.0 or vi < 1.0
            if stop and dstop < look:
                term = _idm_term(vi, vi, dstop, amax, bc, T, s0_stop)
                if term > best:
                    best = term
                    bind = -1
                    bdist = dstop
                    reason = 2 if st == _RED else 3
            break
        if not ign_light and light_lane[i] >= 0 and stop_s[path_l[0]] < 0.0:
            flags[i] &= ~_F_IGN_L
        # ---- junction conflicts
        kc = -1
        for k in range(n_path):
            if junction[path_l[k]] >= 0:
                kc = k
                break
        if kc >= 0 and not ign_light:
            c = path_l[kc]
            jc = junction[c]
            inside_i = kc == 0
            d_entry = path_d[kc] - 0.5 * L[i]
            if inside_i or d_entry < watch_m:
                ti_base = max(vi, 1.0)
                jcx = x[i] + ci * max(d_entry, 0.0)
                jcy = y[i] + si * max(d_entry, 0.0)
                reach2 = (watch_m + 40.0) ** 2
                for q in range(n_in[jc]):
                    j = bucket[jc, q]
                    if j == i:
                        continue
                    if (x[j] - jcx) ** 2 + (y[j] - jcy) ** 2 > reach2:
                        continue
                    lj = lane[j]
                    sj = s[j]
                    if junction[lj] == jc:
                        cj = lj
                        inside_j = True
                    elif (
                        junction[lj] < 0
                        and prev_lane[j] >= 0
                        and junction[prev_lane[j]] == jc
                        and sj < L[j] + 1.0
                    ):
                        cj = prev_lane[j]  # just left the junction: its tail is still there
                        sj = sj + length[cj]
                        inside_j = True
                    elif junction[lj] < 0 and next_conn[j] >= 0 and junction[next_conn[j]] == jc:
                        cj = next_conn[j]
                        inside_j = False
                    else:
                        continue
                    if cj == c or not conflict[c, cj]:
                        continue
                    di = path_d[kc] + zin[c, cj] - 0.5 * L[i]
                    if path_d[kc] + zout[c, cj] + 0.5 * L[i] < 0.0:
                        continue  # i is through this zone
                    if inside_j:
                        if sj - 0.5 * L[j] > zout[cj, c]:
                            continue  # j cleared the zone
                        dj = zin[cj, c] - sj - 0.5 * L[j]
                    else:
                        if stop_s[lj] >= 0.0 and light[stop_signal[lj]] == _RED:
                            continue
                        dj = length[lj] - s[j] + zin[cj, c] - 0.5 * L[j]
                        if dj > watch_m + 20.0:
                            continue
                    tj = max(dj, 0.0) / max(v[j], 0.5)
                    ti = max(di, 0.0) / ti_base
                    if inside_j and not inside_i:
                        prio = True
                    elif inside_i and not inside_j:
                        prio = False
                    elif inside_i and inside_j:
                        prio = tj < ti or (tj == ti and j < i)
                    else:
                        if tj > gap_s:
                            continue
                        if rank[cj] != rank[c]:
                            prio = rank[cj] > rank[c]
                        else:
                            prio = tj < ti or (tj == ti and j < i)
                    if not prio:
                        continue
                    dstop = d_entry if not inside_i else di - 0.5
                    if inside_i and dstop < 0.3:
                        continue  # already in the zone: clear it
                    term = _idm_term(vi, vi, max(dstop, 0.05), amax, bc, T, s0_stop)
                    if term > best:
                        best = term
                        bind = j
                        bdist = dstop
                        reason = 4
        # ---- lane changes
        if lc_target[i] < 0 and junction[li] < 0:
            nh = next_hop[li, dst] if li != dst else -1
            needed = nh >= 0 and (nh == left[li] or nh == right[li])
            tgt = -1
            if needed:
                if 3.0 < s[i] < length[li] - 3.0:
                    tgt = nh
            elif (
                10.0 < s[i] < length[li] - 30.0
                and vi > 2.0
                and (u[i, 1] < p_rand or u[i, 2] < p_forced)
            ):
                side = left[li] if (u[i, 1] + u[i, 2]) * 1e4 % 2.0 < 1.0 else right[li]
                tgt = side if side >= 0 else (left[li] if left[li] >= 0 else right[li])
            if tgt >= 0:
                blind = u[i, 3] < p_ign_v
                ok = True
                if not blind:
                    sb = s[i] * length[tgt] / max(length[li], 1e-9)
                    for j in range(n):
                        if j == i:
                            continue
                        dx = x[j] - x[i]
                        dy = y[j] - y[i]
                        lon = dx * ci + dy * si
                        if lane[j] == tgt or lc_target[j] == tgt:
                            dl = s[j] - sb if lane[j] == tgt else lon
                        elif abs(lon) < 0.5 * (L[i] + L[j]) + 3.0 and dx * dx + dy * dy < 64.0:
                            lat = -dx * si + dy * ci
                            side_ok = (lat > 0.0) == (tgt == left[li])
                            if side_ok and abs(lat) > 1.0:
                                ok = False
                                break
                            continue
                        else:
                            continue
                        gap = abs(dl) - 0.5 * (L[i] + L[j])
                        if gap < 2.0:
                            ok = False
                            break
                        if dl > 0.0:  # new leader: my braking behind it
                            term = _idm_term(vi, vi - v[j], gap, amax, bc, T, s0)
                        else:  # new follower: its braking behind me
                            term = _idm_term(v[j], v[j] - vi, gap, amax_a[j], bcomf_a[j], T, s0)
                            term *= amax_a[j] / amax
                        if amax * (1.0 - term) < -b_safe:
                            ok = False
                            break
                if ok:
                    lc_target[i] = tgt
                    lc_t[i] = 0.0
                    sgn = 1.0 if tgt == left[li] else -1.0
                    lc_d0[i] = d[i] - sgn * 0.5 * (lwidth[li] + lwidth[tgt])
                    flags[i] |= _F_LC
                    if blind:
                        flags[i] |= _F_IGN_V
                        ignore_veh[i] = True
                    ref = tgt
                    s_ref = s[i] * length[tgt] / max(length[li], 1e-9)
                elif needed:
                    dend = length[li] - s[i] - 0.5 * L[i] - 2.0
                    term = _idm_term(vi, vi, max(dend, 0.05), amax, bc, T, s0_stop)
                    if dend < look and term > best:
                        best = term
                        bind = -1
                        bdist = dend
                        reason = 5
        # ---- longitudinal command
        # at standstill (v / v0) ** delta is a signed zero for delta > 0: skip the pow call
        a = amax * (1.0 - (0.0 if vi == 0.0 and delta > 0.0 else (vi / v0) ** delta) - best)
        out_a[r] = min(max(a, -bm), amax)
        out_reason[r] = reason
        out_bind[r] = bind
        out_dist[r] = bdist
        # ---- lateral: pure pursuit on the reference lane (offset during a lane change)
        ld = max(pp_gain * vi + pp_min, pp_min)
        lr = 0.5 * wb[i]
        rx = x[i] - lr * ci
        ry = y[i] - lr * si
        st_lane = ref
        st_s = s_ref + ld
        for _ in range(4):
            if st_s <= length[st_lane]:
                break
            st_s -= length[st_lane]
            nx = toward[dst, st_lane]
            if nx < 0:
                st_s = length[st_lane]
                break
            st_lane = nx
        tx, ty, tdx, tdy = point_at(pts, vs, lane_start, length, st_lane, st_s)
        if lc_target[i] >= 0:
            th = math.atan2(tdy, tdx)
            tau = min((lc_t[i] + ld / max(vi, 1.0)) / lc_dur, 1.0)
            off = lc_d0[i] * (1.0 - tau * tau * (3.0 - 2.0 * tau))
            tx -= off * math.sin(th)
            ty += off * math.cos(th)
        ax_ = tx - rx
        ay_ = ty - ry
        alpha = math.atan2(ay_, ax_) - yaw[i]
        alpha = (alpha + math.pi) % (2.0 * math.pi) - math.pi
        dist_t = max(math.sqrt(ax_ * ax_ + ay_ * ay_), 1.0)
        delta_s = math.atan(2.0 * wb[i] * math.sin(alpha) / dist_t)
        out_steer[r] = min(max(delta_s, -smax_a[i]), smax_a[i])


watch_sources(_drive_kernel, lanekernels)
watch_sources(drive_one, lanekernels)
