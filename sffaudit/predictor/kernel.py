"""The policy's learned-claims potential in one numba call (`claims.predictor_rho_for_accels`).

The others' calibrated claims (`envelope`) arrive as progress profiles sigma (R, K) [m] on the
absolute slice grid, one per claim row, each owned by an actor row of a procedure row set
(`sffaudit.sff.kernels.claims`: lane frames and path lanes from `rows_core`); the ego is the
last row, posed by its braking procedure holding each candidate acceleration during its
reaction (`fill_poses`, as `sffaudit.sff.kernels.ego_rho.ego_rho`). A claim row's footprint
follows its owner's lane path (`row_pose`, the geometry of `procedure.path_poses`) and is
re-anchored at the owner's own pose (the lane frame's reconstruction of "now" may be off by
millimetres, which must not make a standing queue touch its neighbours). The footprint overlap
per slice is `kernels.overlap.sum_overlap`, the one the procedure claims use.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from sffaudit.predictor.envelope import (
    LEADER_LAT_M,
    brake_floor,
    edge_profiles,
    envelope,
    leader_caps,
    light_caps,
)
from sffaudit.sff.kernels.claims import (
    N_COLS,
    RHL,
    RHW,
    RX,
    RY,
    RYAW,
    LaneArrays,
    RowArrays,
    RowFrames,
    RowInputs,
    fill_poses,
    path_count,
    row_pose,
    rows_core,
)
from sffaudit.sff.kernels.ego_rho import SliceGrid, StateColumns
from sffaudit.sff.kernels.geometry import distance, stop_time
from sffaudit.sff.kernels.overlap import sum_overlap
from sffaudit.sff.kernels.pairs import EPS_T


class EnvelopeInputs(NamedTuple):
    """What the calibrated claims of K actors need besides their rows: progress (K, M, H) [m]
    of the predicted modes at t = (i + 1) label_dt_s, prob (K, M) the modes' probabilities,
    length_m (K,) [m] the actors' box lengths, max_brake_mps2 (K,) [m/s^2] their hardest
    brake (the low edge's floor, `brake_floor`), q_mps [m/s] the calibrated widening,
    label_dt_s [s]; stop_lane, stop_s_m (S,) the map's stop lines and stop_light (S,) the
    LightState of their signals now."""

    progress: np.ndarray
    prob: np.ndarray
    length_m: np.ndarray
    max_brake_mps2: np.ndarray
    q_mps: float
    label_dt_s: float
    stop_lane: np.ndarray
    stop_s_m: np.ndarray
    stop_light: np.ndarray


class LearnedRows(NamedTuple):
    """The M rows of `learned_rho_rows`, the ego last: sel (M,) int64 rows of the state
    columns; lane (M,) int64 their frame lanes (projected where the table had none, -1 for
    none); brake (M,) [m/s^2] their procedure brake; ego_reaction_s [s]; ego_along: the ego
    brakes along its lanes (brake-along-lane); ego_route (P,) int64 the ego's path lanes when
    has_route, else the default chain of its lane."""

    sel: np.ndarray
    lane: np.ndarray
    brake: np.ndarray
    ego_reaction_s: float
    ego_along: bool
    ego_route: np.ndarray
    has_route: bool


class ClaimProfiles(NamedTuple):
    """R learned claim rows: sigma (R, K) float64 progress [m] along the owner's path at the
    slice times; owner (R,) int64 the actor row of each claim row; stop_after_s (R,) time
    after now [s] from which the row stands still; reach (R,) radius [m] around the owner's
    centre holding every footprint."""

    sigma: np.ndarray
    owner: np.ndarray
    stop_after_s: np.ndarray
    reach: np.ndarray


@njit(cache=True)
def _ego_leads(ri: RowInputs, fr: RowFrames, dt_s: float, h: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """(ego_stop (H,) [m] the ego's progress at its hardest braking from now, cap (K, H) [m]):
    cap is the most progress, at t = (q + 1) dt_s [s], of each of the K actors before
    the ego in `ri` whose lane path runs through the ego's lane ahead of it (both within
    LEADER_LAT_M of their lanes): its claim (the half sizes carry the margin) stops at the
    rear of the ego's claim at the ego's hardest braking from now, the least progress of the
    ego's candidates, so a car behind the ego claims none of its space under any of them;
    inf for the others (the car ahead among the others is `envelope.leader_caps`)."""
    k = ri.x.shape[0] - 1
    out = np.full((k, h), np.inf)
    ego_stop = np.empty(h)
    for q in range(h):
        ego_stop[q] = distance(ri.v[k], 0.0, 0.0, ri.brake[k], (q + 1) * dt_s)
    if not ri.along[k] or abs(fr.d0[k]) > LEADER_LAT_M:
        return ego_stop, out
    for i in range(k):
        if not ri.along[i] or abs(fr.d0[i]) > LEADER_LAT_M:
            continue
        for p in range(ri.path_lanes.shape[1]):
            if ri.path_lanes[i, p] != ri.lane[k]:
                continue
            ahead = fr.path_off[i, p] + fr.s0[k] - fr.s0[i]
            if ahead > 0.0:
                gap = max(ahead - ri.half_len[i] - ri.half_len[k], 0.0)
                for q in range(h):
                    out[i, q] = gap + ego_stop[q]
            break
    return ego_stop, out


@njit(cache=True)
def _claim_profiles(ri: RowInputs, fr: RowFrames, env: EnvelopeInputs, taus: np.ndarray,
                    margin_m: float) -> ClaimProfiles:
    """The calibrated claim rows of the K actors before the ego in `ri` (frames `fr`, half
    sizes with margin_m [m] per side) at the elapsed times taus (T,) [s] (negative ones read
    as now): capped at the car ahead (the ego
    included, `_ego_leads`), at a red stop line and at their own stop."""
    k = ri.x.shape[0] - 1
    lo, hi = envelope(env.progress, env.prob, env.q_mps, env.label_dt_s)
    lo, hi = brake_floor(lo, hi, ri.v[:k], env.max_brake_mps2, env.label_dt_s)
    ego_stop, ego_cap = _ego_leads(ri, fr, env.label_dt_s, hi.shape[1])
    # the ego as a leader by geometry too (a car behind it on the next lane while it straddles
    # the line): its length carries both margins, so the gap is between the two claims
    hi_all = np.empty((k + 1, hi.shape[1]))
    hi_all[:k] = hi
    hi_all[k] = ego_stop
    length = np.empty(k + 1)
    length[:k] = env.length_m
    length[k] = 2.0 * ri.half_len[k] + 2.0 * margin_m
    cap = leader_caps(ri.x, ri.y, ri.yaw, length, hi_all, np.ones(k + 1, np.bool_))[:k]
    own_lane = np.where(ri.along[:k], ri.lane[:k], -1)
    stop = light_caps(own_lane, fr.s0[:k], ri.v[:k], env.length_m, ri.brake[:k], env.stop_lane,
                      env.stop_s_m, env.stop_light)
    for i in range(k):
        for q in range(cap.shape[1]):
            cap[i, q] = min(cap[i, q], stop[i], ego_cap[i, q])
    sigma, stop_after = edge_profiles(lo, hi, cap, ri.v[:k], ri.brake[:k], env.label_dt_s,
                                      np.maximum(taus, 0.0))
    rows = sigma.shape[1]
    r_count = k * rows
    owner = np.empty(r_count, np.int64)
    stop_s = np.empty(r_count)
    reach = np.empty(r_count)
    flat = np.empty((r_count, taus.shape[0]))
    for i in range(k):
        # a sound reach: a footprint moves at most its path length (a chord is no longer
        # than its arc) plus the lateral offset it blends out
        extra = abs(fr.d0[i]) + math.hypot(ri.half_len[i], ri.half_wid[i])
        for r in range(rows):
            j = i * rows + r
            owner[j] = i
            stop_s[j] = stop_after[i, r]
            top = 0.0
            for q in range(taus.shape[0]):
                flat[j, q] = sigma[i, r, q]
                top = max(top, sigma[i, r, q])
            reach[j] = top + extra
    return ClaimProfiles(flat, owner, stop_s, reach)


@njit(cache=True)
def _claim_poses(ra: RowArrays, i: int, sig: np.ndarray, n_from: int, n: int, blend_m: float,
                 lt: LaneArrays, base: np.ndarray, out: np.ndarray) -> None:
    """Poses of a claim row of owner i at progress sig[n_from:n] into out[0:3, n_from:n],
    re-anchored by base (3,) (the owner's pose minus its lane pose at progress 0); a slice whose
    progress equals the previous one repeats its pose bit for bit (a standing claim)."""
    rm, plane, off = ra.rm, ra.plane, ra.off
    n_valid = path_count(plane, i)
    for k in range(n_from, n):
        if k > 0 and sig[k] == sig[k - 1]:
            out[0, k], out[1, k], out[2, k] = out[0, k - 1], out[1, k - 1], out[2, k - 1]
            continue
        x, y, h = row_pose(rm, plane, off, n_valid, i, sig[k], blend_m, lt.vstart, lt.step,
                           lt.nseg, lt.C, lt.N, lt.H)
        out[0, k], out[1, k], out[2, k] = x + base[0], y + base[1], h + base[2]


@njit(cache=True)
def learned_rho(ri: RowInputs, lt: LaneArrays, env: EnvelopeInputs, accels: np.ndarray,
                t0: float, sg: SliceGrid) -> np.ndarray:
    """rho (C, K) [m^2 s] of the ego (the last of the K + 1 rows `ri`) holding accels[c]
    [m/s^2] during its reaction against each of the K other actors (the rows before it): the
    largest over the `ENVELOPE_ROWS` rows of the actor's calibrated claim (`envelope`: the
    likely modes' widened progress, capped at the car ahead (the ego included, at its hardest
    braking) and at a red stop line, braking to a stop after the horizon). Pairs whose reach
    discs miss are 0; a pair covers the slices until both stand plus the tail, capped at the
    horizon."""
    m = ri.x.shape[0]
    ego = m - 1
    n_actors = m - 1
    fr = rows_core(ri, lt)
    rm = np.empty((m, N_COLS))
    for i in range(m):
        rm[i, 0], rm[i, 1], rm[i, 2] = ri.x[i], ri.y[i], ri.yaw[i]
        rm[i, 3], rm[i, 4] = ri.v[i], ri.a[i]
        rm[i, 5], rm[i, 6], rm[i, 7] = ri.reaction_s[i], ri.brake[i], 1.0 if ri.along[i] else 0.0
        rm[i, 8], rm[i, 9], rm[i, 10] = fr.s0[i], fr.d0[i], fr.e0[i]
        rm[i, 11], rm[i, 12], rm[i, 13] = ri.half_len[i], ri.half_wid[i], t0
    ra = RowArrays(rm, ri.path_lanes, fr.path_off)
    dt = sg.dt
    nc = accels.shape[0]
    k0 = int(math.ceil(t0 / dt - EPS_T))
    k_max = max(int(math.floor(sg.horizon_s / dt)) + 2, 1)
    taus = np.empty(k_max)
    for k in range(k_max):
        taus[k] = (k0 + k) * dt - t0
    cp = _claim_profiles(ri, fr, env, taus, sg.margin_m)
    r_count = cp.owner.shape[0]
    out = np.zeros((nc, n_actors))
    # each owner's anchor: its own pose minus its path pose at progress 0
    base = np.zeros((n_actors, 3))
    for i in range(n_actors):
        x, y, h = row_pose(rm, ri.path_lanes, fr.path_off, path_count(ri.path_lanes, i), i, 0.0,
                           sg.blend_m, lt.vstart, lt.step, lt.nseg, lt.C, lt.N, lt.H)
        base[i, 0], base[i, 1], base[i, 2] = rm[i, RX] - x, rm[i, RY] - y, rm[i, RYAW] - h
    pe = np.empty((3, k_max))
    pc = np.empty((r_count, 3, k_max))  # claim poses do not depend on the candidate
    done = np.zeros(r_count, np.int64)
    buf = np.empty((4, 8))
    v, r, b = rm[ego, 3], rm[ego, 5], rm[ego, 6]
    hl, hw = rm[ego, RHL], rm[ego, RHW]
    for c in range(nc):
        a = accels[c]
        rm[ego, 4] = a
        st = stop_time(v, a, r, b)
        stop_e = t0 + st
        reach_e = distance(v, a, r, b, st) + 2.0 * abs(rm[ego, 9]) + math.hypot(hl, hw)
        filled = 0
        for j in range(r_count):
            i = cp.owner[j]
            dx = rm[i, RX] - rm[ego, RX]
            dy = rm[i, RY] - rm[ego, RY]
            rs = cp.reach[j] + reach_e
            if not (dx * dx + dy * dy < rs * rs):
                continue
            end = min(max(stop_e, t0 + cp.stop_after_s[j]) + sg.tail_s, t0 + sg.horizon_s)
            n = min(max(int(math.floor(end / dt + EPS_T)) - k0 + 1, 0), k_max)
            if n > filled:
                fill_poses(ra, ego, sg.blend_m, taus, n, lt, pe)
                filled = n
            if n > done[j]:
                _claim_poses(ra, i, cp.sigma[j], done[j], n, sg.blend_m, lt, base[i], pc[j])
                done[j] = n
            # the lower row (the other actor) is clipped by the higher one (the ego)
            acc, _ = sum_overlap(pc[j], pe, n, rm[i, RHL], rm[i, RHW], hl, hw, buf)
            out[c, i] = max(out[c, i], acc * dt)
    return out


@njit(cache=True)
def learned_rho_rows(lr: LearnedRows, st: StateColumns, lt: LaneArrays, env: EnvelopeInputs,
                     accels: np.ndarray, t0: float, sg: SliceGrid) -> np.ndarray:
    """`learned_rho` of the rows `lr` gathered from the full state columns `st` (N,): the
    others along their lanes (when the table has them) without reaction, the ego along its
    route when lr.ego_along, with its reaction; speeds clipped at 0, accelerations 0 (the
    claim's envelope carries the others' futures), half sizes with sg.margin_m. rho (C, M - 1)."""
    m = lr.sel.shape[0]
    n_path = lt.chain.shape[1] if lt.present else 1
    x, y, yaw, v = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    hl, hw, react = np.empty(m), np.empty(m), np.zeros(m)
    lane = np.zeros(m, np.int64)
    along = np.zeros(m, np.bool_)
    path = np.full((m, n_path), -1, np.int64)
    for j in range(m):
        i = lr.sel[j]
        x[j], y[j], yaw[j], v[j] = st.x[i], st.y[i], st.yaw[i], max(st.v[i], 0.0)
        hl[j] = 0.5 * st.length[i] + sg.margin_m
        hw[j] = 0.5 * st.width[i] + sg.margin_m
        along[j] = lt.present and lr.lane[j] >= 0 and (j < m - 1 or lr.ego_along)
        if along[j]:
            lane[j] = lr.lane[j]
            for q in range(n_path):
                path[j, q] = lr.ego_route[q] if j == m - 1 and lr.has_route else lt.chain[
                    lane[j], q]
    react[m - 1] = lr.ego_reaction_s
    ri = RowInputs(x, y, yaw, v, np.zeros(m), lane, along, path, react, lr.brake, hl, hw)
    return learned_rho(ri, lt, env, accels, t0, sg)
