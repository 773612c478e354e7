"""The simulator's step as it was before the fused step kernel, kept as the reference the
fast path must equal bit for bit: the NPC driver kernel, the contact kernel and `World` copied
verbatim from the last version that ran them from Python (only renamed)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from sffaudit.log import ActorFlag, ActorStates, Event, EventKind, TrafficLights
from sffaudit.log.observation import Observation
from simulator.config import ScenarioConfig
from simulator.drivers import DriveOutput, param_vector
from simulator.dynamics import bicycle_step_inplace
from simulator.lanekernels import pose_at
from simulator.lights import LightTiming
from simulator.state import REASON_COLLIDED, DriverState, Scene
from simulator.town import LaneGeometry, build_town
from simulator.tracking import EV_ARRIVED, EV_LANE_CHANGE, EV_RED, EV_STRAY, track

EGO_ROW = 0
_F_COLLIDED = int(ActorFlag.COLLIDED)
_F_LC = int(ActorFlag.LANE_CHANGING)
_F_IGN_L = int(ActorFlag.IGNORING_LIGHTS)
_F_IGN_V = int(ActorFlag.IGNORING_VEHICLES)
_RED, _YELLOW = 0, 1
_MAX_PATH = 10


def legacy_drive(
    scene: Scene, rows: np.ndarray, state: DriverState, params: np.ndarray, u: np.ndarray
) -> DriveOutput:
    """Controls for `rows` (M,) int64 of `scene`; updates `state` and `scene.flags` in place.

    params: `param_vector(...)`; u: (N, 4) uniforms in [0, 1) for the aggression draws.
    """
    g = scene.geometry
    m = rows.shape[0]
    accel = np.zeros(m)
    steer = np.zeros(m)
    reason = np.zeros(m, np.int8)
    bind = np.full(m, -1, np.int64)
    bdist = np.zeros(m)
    _legacy_drive_kernel(
        rows.astype(np.int64),
        u,
        params,
        g.pts,
        g.s,
        g.lane_start,
        g.length,
        g.width,
        g.speed_limit,
        g.left,
        g.right,
        g.succ_start,
        g.succ,
        g.junction,
        g.stop_s,
        g.stop_signal,
        g.rank,
        g.conflict,
        g.zone_in,
        g.zone_out,
        g.next_hop,
        g.toward,
        scene.x,
        scene.y,
        scene.yaw,
        scene.speed,
        scene.length,
        scene.width,
        scene.wheelbase,
        scene.max_accel,
        scene.comfort_brake,
        scene.max_brake,
        scene.max_steer,
        scene.speed_factor,
        scene.lane,
        scene.s,
        scene.d,
        scene.next_conn,
        scene.prev_lane,
        scene.flags,
        scene.light_state,
        state.dest_lane,
        state.lc_target,
        state.lc_t,
        state.lc_d0,
        state.light_lane,
        state.ignore_light,
        state.committed,
        state.ignore_vehicles,
        accel,
        steer,
        reason,
        bind,
        bdist,
    )
    return DriveOutput(accel, steer, reason, bind, bdist)


@njit(cache=True)
def _legacy_idm_term(v, dv, gap, amax, b, T, s0):
    """IDM interaction term (s*/gap)^2 for a leader at bumper gap `gap` closing at dv."""
    sstar = s0 + max(0.0, v * T + v * dv / (2.0 * math.sqrt(amax * b)))
    return (sstar / max(gap, 0.05)) ** 2


@njit(cache=True)
def _legacy_drive_kernel(
    rows,
    u,
    p,
    pts,
    vs,
    lane_start,
    length,
    lwidth,
    vlim,
    left,
    right,
    succ_start,
    succ,
    junction,
    stop_s,
    stop_signal,
    rank,
    conflict,
    zin,
    zout,
    next_hop,
    toward,
    x,
    y,
    yaw,
    v,
    L,
    W,
    wb,
    amax_a,
    bcomf_a,
    bmax_a,
    smax_a,
    vfac,
    lane,
    s,
    d,
    next_conn,
    prev_lane,
    flags,
    light,
    dest,
    lc_target,
    lc_t,
    lc_d0,
    light_lane,
    ignore_light,
    committed,
    ignore_veh,
    out_a,
    out_steer,
    out_reason,
    out_bind,
    out_dist,
):
    T, s0, s0_stop, delta, look = p[0], p[1], p[2], p[3], p[4]
    pp_gain, pp_min, lc_dur, p_rand, b_safe = p[5], p[6], p[7], p[8], p[9]
    gap_s, watch_m, p_ign_l, p_ign_v, p_forced, dt = p[10], p[11], p[12], p[13], p[14], p[15]
    n = x.shape[0]
    path_l = np.empty(_MAX_PATH, np.int64)
    path_d = np.empty(_MAX_PATH)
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
        ci, si = math.cos(yaw[i]), math.sin(yaw[i])
        look2 = (look + 10.0) ** 2
        for j in range(n):
            if j == i:
                continue
            dx = x[j] - x[i]
            dy = y[j] - y[i]
            if dx * dx + dy * dy > look2:
                continue
            lj = lane[j]
            gap = 1e9
            for k in range(n_path):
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
                cdy = math.cos(yaw[j] - yaw[i])
                sdy = abs(math.sin(yaw[j] - yaw[i]))
                half_j = 0.5 * W[j] * abs(cdy) + 0.5 * L[j] * sdy  # j's lateral half extent
                if abs(lat) < 0.5 * W[i] + half_j + 0.3 and cdy > 0.3:
                    gap = lon - 0.5 * L[i] - (0.5 * L[j] * abs(cdy) + 0.5 * W[j] * sdy)
            if gap < look:
                vj_along = v[j] * math.cos(yaw[j] - yaw[i])
                term = _legacy_idm_term(vi, vi - vj_along, gap, amax, bc, T, s0)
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
                term = _legacy_idm_term(vi, vi, dstop, amax, bc, T, s0_stop)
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
                for j in range(n):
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
                    term = _legacy_idm_term(vi, vi, max(dstop, 0.05), amax, bc, T, s0_stop)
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
                            term = _legacy_idm_term(vi, vi - v[j], gap, amax, bc, T, s0)
                        else:  # new follower: its braking behind me
                            term = _legacy_idm_term(
                                v[j], v[j] - vi, gap, amax_a[j], bcomf_a[j], T, s0
                            )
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
                    term = _legacy_idm_term(vi, vi, max(dend, 0.05), amax, bc, T, s0_stop)
                    if dend < look and term > best:
                        best = term
                        bind = -1
                        bdist = dend
                        reason = 5
        # ---- longitudinal command
        a = amax * (1.0 - (vi / v0) ** delta - best)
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
        tx, ty, th = pose_at(pts, vs, lane_start, length, st_lane, st_s)
        if lc_target[i] >= 0:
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


def legacy_new_contacts(
    x: np.ndarray,
    y: np.ndarray,
    yaw: np.ndarray,
    length: np.ndarray,
    width: np.ndarray,
    contact: np.ndarray,
) -> np.ndarray:
    """(K, 2) int64 row pairs (i < j) whose boxes overlap now and did not at the last call;
    updates `contact` (N, N) bool in place. Boxes are centred at (x, y) [m] with heading yaw."""
    out = np.empty((4 * x.shape[0] + 4, 2), np.int64)
    k = _legacy_contacts_kernel(x, y, yaw, length, width, contact, out)
    return out[:k]


@njit(cache=True)
def _legacy_contacts_kernel(x, y, yaw, L, W, contact, out):
    n = x.shape[0]
    k = 0
    for i in range(n):
        ci, si = math.cos(yaw[i]), math.sin(yaw[i])
        ri = 0.5 * math.sqrt(L[i] ** 2 + W[i] ** 2)
        for j in range(i + 1, n):
            dx = x[j] - x[i]
            dy = y[j] - y[i]
            rj = 0.5 * math.sqrt(L[j] ** 2 + W[j] ** 2)
            hit = False
            if dx * dx + dy * dy <= (ri + rj) ** 2:
                cj, sj = math.cos(yaw[j]), math.sin(yaw[j])
                hit = True
                for ax_i in range(4):
                    if ax_i == 0:
                        ax, ay = ci, si
                    elif ax_i == 1:
                        ax, ay = -si, ci
                    elif ax_i == 2:
                        ax, ay = cj, sj
                    else:
                        ax, ay = -sj, cj
                    pi = 0.5 * L[i] * abs(ax * ci + ay * si) + 0.5 * W[i] * abs(-ax * si + ay * ci)
                    pj = 0.5 * L[j] * abs(ax * cj + ay * sj) + 0.5 * W[j] * abs(-ax * sj + ay * cj)
                    if abs(dx * ax + dy * ay) > pi + pj:
                        hit = False
                        break
            if hit and not contact[i, j] and k < out.shape[0]:
                out[k, 0] = i
                out[k, 1] = j
                k += 1
            contact[i, j] = hit
    return k


@dataclass(frozen=True)
class StepResult:
    observation: Observation
    events: tuple[Event, ...]
    done: bool


class LegacyWorld:
    """`simulator.world.World` as it was before the fused step kernel (verbatim)."""

    def __init__(self, config: ScenarioConfig | None = None) -> None:
        self.config = config or ScenarioConfig()
        self.road_map = build_town(self.config.town)
        self.geometry = LaneGeometry.from_road_map(self.road_map)
        self._params = param_vector(self.config.driver, self.config.aggression, self.config.dt_s)
        self._road_lanes = np.flatnonzero(self.road_map.junction < 0)
        self._specs = self.config.vehicle_specs()
        self._n = 1 + self.config.n_npcs
        self._npc_rows = np.arange(1, self._n, dtype=np.int64)
        self._light_ids = np.arange(self.road_map.signal_junction.size, dtype=np.int32)
        self._step = -1

    # ------------------------------------------------------------------ reset
    def reset(self, seed: int) -> Observation:
        """Start a new run; `reset_events` then holds the spawn events of all actors."""
        cfg = self.config
        ss = np.random.SeedSequence(int(seed))
        # the ego's destinations from their own stream, as in simulator/world.py
        r_light, r_spawn, r_drive, r_ego = (np.random.default_rng(s) for s in ss.spawn(4))
        self._rng_spawn, self._rng_drive, self._rng_ego_route = r_spawn, r_drive, r_ego
        self._timing = LightTiming.draw(self.road_map, cfg.lights, r_light)
        n = self._n
        self._step = 0
        self._next_id = n
        self._done = False
        z = np.zeros(n)
        self.id = np.arange(n, dtype=np.int64)
        self.kind = np.zeros(n, np.int8)
        self.x, self.y, self.yaw, self.speed = z.copy(), z.copy(), z.copy(), z.copy()
        self.accel, self.steer, self.s, self.d = z.copy(), z.copy(), z.copy(), z.copy()
        self.length, self.width, self.wheelbase = z.copy(), z.copy(), z.copy()
        self.max_accel, self.comfort_brake, self.max_brake = z.copy(), z.copy(), z.copy()
        self.max_steer, self.speed_factor = z.copy(), z.copy()
        self.collided_s = z.copy()
        self.lane = np.zeros(n, np.int32)
        self.next_conn = np.full(n, -1, np.int32)
        self.prev_lane = np.full(n, -1, np.int32)
        self.flags = np.zeros(n, np.uint32)
        self.driver = DriverState.empty(n)
        self.contact = np.zeros((n, n), bool)
        weights = np.array([b.spawn_weight for b in cfg.blueprints])
        choice = r_spawn.choice(len(cfg.blueprints), size=n - 1, p=weights / weights.sum())
        bps = [cfg.ego_blueprint] + [cfg.blueprints[c] for c in choice]
        placed = np.zeros(0, np.int64)
        events = []
        for row, bp in enumerate(bps):
            self._set_blueprint(row, bp)
            self._place(row, placed, cfg.spawn_clearance_m, initial=True)
            placed = np.append(placed, row)
            self._new_destination(np.array([row]))
            events.append(self._event(EventKind.SPAWN, row, detail=bp.name))
        self.flags[EGO_ROW] = np.uint32(ActorFlag.EGO)
        self.reset_events = tuple(events)
        self._light_state = self._timing.states(0.0)
        self._ev = np.zeros(n, np.uint8)
        self._lc_from = np.full(n, -1, np.int32)
        self._n_collided = 0
        self._scene = Scene(
            self.geometry,
            self.x,
            self.y,
            self.yaw,
            self.speed,
            self.length,
            self.width,
            self.wheelbase,
            self.max_accel,
            self.comfort_brake,
            self.max_brake,
            self.max_steer,
            self.speed_factor,
            self.lane,
            self.s,
            self.d,
            self.next_conn,
            self.prev_lane,
            self.flags,
            self._light_state,
        )
        self._route_cache = (-1, -1, np.zeros(0, np.int32))
        return self._observe()

    def _set_blueprint(self, row: int, bp) -> None:
        self.kind[row] = int(bp.kind)
        self.length[row], self.width[row], self.wheelbase[row] = (
            bp.length_m,
            bp.width_m,
            bp.wheelbase_m,
        )
        self.max_accel[row], self.comfort_brake[row] = bp.max_accel_mps2, bp.comfort_brake_mps2
        self.max_brake[row], self.max_steer[row] = bp.max_brake_mps2, bp.max_steer_rad
        self.speed_factor[row] = bp.speed_factor

    def _place(self, row: int, others: np.ndarray, clearance_m: float, initial: bool) -> bool:
        """Put `row` on a free road-lane spot at least `clearance_m` from `others`."""
        g, rng = self.geometry, self._rng_spawn
        lens = g.length[self._road_lanes]
        for _ in range(20):
            lanes = rng.choice(self._road_lanes, size=32, p=lens / lens.sum())
            s = rng.uniform(0.0, 1.0, size=32)
            s = 8.0 + s * np.maximum(g.length[lanes] - 30.0, 1.0)
            x, y, h = g.pose(lanes, s)
            if others.size:
                dist = np.hypot(x[:, None] - self.x[others], y[:, None] - self.y[others]).min(1)
                ok = np.flatnonzero(dist >= clearance_m)
            else:
                ok = np.arange(32)
            if ok.size:
                k = int(ok[0])
                self.x[row], self.y[row], self.yaw[row] = x[k], y[k], h[k]
                self.lane[row], self.s[row], self.d[row] = lanes[k], s[k], 0.0
                self.prev_lane[row] = -1
                self.speed[row] = self.accel[row] = self.steer[row] = 0.0
                return True
        if initial:
            raise RuntimeError("could not place all vehicles: reduce ScenarioConfig.n_npcs")
        return False

    def _new_destination(self, rows: np.ndarray) -> None:
        is_ego = rows == EGO_ROW
        if is_ego.any():
            self._draw_destination(rows[is_ego], self._rng_ego_route)
        if not is_ego.all():
            self._draw_destination(rows[~is_ego], self._rng_spawn)

    def _draw_destination(self, rows: np.ndarray, rng: np.random.Generator) -> None:
        g = self.geometry
        lanes = rng.choice(self._road_lanes, size=(rows.size, 2))
        lanes = np.where(lanes[:, 0] == self.lane[rows], lanes[:, 1], lanes[:, 0])
        frac = rng.uniform(0.0, 1.0, size=rows.size)
        self.driver.dest_lane[rows] = lanes
        self.driver.dest_s[rows] = 5.0 + frac * np.maximum(g.length[lanes] - 10.0, 0.0)

    # ------------------------------------------------------------------ step
    def step(self, ego_accel_mps2: float, ego_steer_rad: float) -> StepResult:
        """Advance every actor by dt_s; the ego takes the given controls."""
        if self._step < 0:
            raise RuntimeError("World.step called before World.reset")
        cfg, g = self.config, self.geometry
        dt = cfg.dt_s
        u = self._rng_drive.random((self._n, 4))
        out = legacy_drive(self._scene, self._npc_rows, self.driver, self._params, u)
        a_cmd = np.empty(self._n)
        st_cmd = np.empty(self._n)
        a_cmd[1:], st_cmd[1:] = out.accel, out.steer
        a_cmd[0], st_cmd[0] = float(ego_accel_mps2), float(ego_steer_rad)
        lights_seen = self._light_state
        bicycle_step_inplace(
            self.x,
            self.y,
            self.yaw,
            self.speed,
            self.accel,
            self.steer,
            a_cmd,
            st_cmd,
            self.wheelbase,
            self.max_accel,
            self.max_brake,
            self.max_steer,
            dt,
        )
        self._step += 1
        ev, lc_from = self._ev, self._lc_from
        n_ev = track(
            g,
            self.x,
            self.y,
            self.length,
            self.lane,
            self.s,
            self.d,
            self.driver.dest_lane,
            self.driver.dest_s,
            lights_seen,
            self.next_conn,
            self.prev_lane,
            ev,
            lc_from,
        )
        pairs = legacy_new_contacts(self.x, self.y, self.yaw, self.length, self.width, self.contact)
        events: list[Event] = []
        if n_ev:
            self._track_events(ev, lc_from, events)
        collided = np.uint32(ActorFlag.COLLIDED)
        for i, j in pairs:
            events.append(self._event(EventKind.COLLISION, int(i), other=int(j)))
            self.flags[[i, j]] |= collided
            self._n_collided = -1
            if i == EGO_ROW:
                self._done = True
        if self._n_collided:
            hit = (self.flags & collided) != 0
            self.collided_s[hit] += dt
            self._respawn(np.flatnonzero(hit & (self.collided_s > cfg.respawn_after_s)), events)
            self._n_collided = int(np.count_nonzero((self.flags & collided) != 0))
        self._light_state[:] = self._timing.states(self._step * dt)
        return StepResult(self._observe(), tuple(events), self._done)

    def _track_events(self, ev: np.ndarray, lc_from: np.ndarray, events: list[Event]) -> None:
        for r in np.flatnonzero(ev & EV_RED):
            events.append(self._event(EventKind.RED_LIGHT, r, detail=f"lane {self.lane[r]}"))
        for r in np.flatnonzero(ev & EV_LANE_CHANGE):
            events.append(
                self._event(EventKind.LANE_CHANGE, r, detail=f"{lc_from[r]}->{self.lane[r]}")
            )
        stray = np.flatnonzero(ev & EV_STRAY)
        if stray.size:
            self._relocalise(stray)
        arrived = np.flatnonzero(ev & EV_ARRIVED)
        if arrived.size:
            if arrived[0] == EGO_ROW:
                events.append(
                    self._event(EventKind.ARRIVAL, EGO_ROW, detail=f"lane {self.lane[EGO_ROW]}")
                )
            self._new_destination(arrived)

    def _respawn(self, rows: np.ndarray, events: list[Event]) -> None:
        for r in rows:
            if r == EGO_ROW:
                continue
            events.append(self._event(EventKind.DESPAWN, r))
            others = np.flatnonzero(np.arange(self._n) != r)
            bp = self.config.blueprint_of(int(self.kind[r]))
            if not self._place(int(r), others, self.config.respawn_clearance_m, initial=False):
                continue  # try again next step
            self.id[r] = self._next_id
            self._next_id += 1
            self.flags[r] = 0
            self.collided_s[r] = 0.0
            self.contact[r, :] = False
            self.contact[:, r] = False
            self.driver.reset_rows(np.array([r]))
            self._new_destination(np.array([r]))
            events.append(self._event(EventKind.SPAWN, r, detail=bp.name))

    def _relocalise(self, rows: np.ndarray) -> None:
        """Global projection for actors that left their lane (heading-gated)."""
        xy = np.stack([self.x[rows], self.y[rows]], axis=1)
        lane, s, d, _ = self.road_map.project(xy, self.yaw[rows])
        ok = lane >= 0
        self.lane[rows[ok]], self.s[rows[ok]], self.d[rows[ok]] = lane[ok], s[ok], d[ok]

    def _event(self, kind: EventKind, row, other: int = -1, detail: str = "") -> Event:
        return Event(
            step=self._step,
            t_s=self._step * self.config.dt_s,
            kind=kind,
            actor=int(self.id[row]),
            other=int(self.id[other]) if other >= 0 else -1,
            x=float(self.x[row]),
            y=float(self.y[row]),
            detail=detail,
        )

    # ------------------------------------------------------------------ observe
    def ego_route(self) -> np.ndarray:
        lane, dest = int(self.lane[EGO_ROW]), int(self.driver.dest_lane[EGO_ROW])
        if self._route_cache[0] != lane or self._route_cache[1] != dest:
            self._route_cache = (lane, dest, self.geometry.route(lane, dest))
        return self._route_cache[2]

    def states(self) -> ActorStates:
        """A copy of the current states of all actors."""
        return ActorStates(
            self.id.copy(),
            self.kind.copy(),
            self.x.copy(),
            self.y.copy(),
            self.yaw.copy(),
            self.speed.copy(),
            self.accel.copy(),
            self.steer.copy(),
            self.length.copy(),
            self.width.copy(),
            self.lane.copy(),
            self.flags.copy(),
        )

    def _observe(self) -> Observation:
        dt = self.config.dt_s
        return Observation(
            step=self._step,
            t_s=self._step * dt,
            dt_s=dt,
            states=self.states(),
            ego_index=EGO_ROW,
            lights=TrafficLights(self._light_ids, self._light_state.copy()),
            road_map=self.road_map,
            route_lanes=self.ego_route(),
            destination=(int(self.driver.dest_lane[EGO_ROW]), float(self.driver.dest_s[EGO_ROW])),
            vehicle_specs=self._specs,
            lane_s_m=self.s.copy(),
            lane_offset_m=self.d.copy(),
            next_connector=self.next_conn.copy(),
            previous_lane=self.prev_lane.copy(),
        )
