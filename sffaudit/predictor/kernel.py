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
from sffaudit.sff.kernels.ego_rho import SliceGrid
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
def _claim_profiles(ri: RowInputs, fr: RowFrames, env: EnvelopeInputs, taus: np.ndarray
                    ) -> ClaimProfiles:
    """The calibrated claim rows of the K actors before the ego in `ri` (frames `fr`) at the
    elapsed times taus (T,) [s] (negative ones read as now)."""
    k = ri.x.shape[0] - 1
    lo, hi = envelope(env.progress, env.prob, env.q_mps, env.label_dt_s)
    lo, hi = brake_floor(lo, hi, ri.v[:k], env.max_brake_mps2, env.label_dt_s)
    cap = leader_caps(ri.x[:k], ri.y[:k], ri.yaw[:k], env.length_m, hi, np.ones(k, np.bool_))
    own_lane = np.where(ri.along[:k], ri.lane[:k], -1)
    stop = light_caps(own_lane, fr.s0[:k], ri.v[:k], env.length_m, ri.brake[:k], env.stop_lane,
                      env.stop_s_m, env.stop_light)
    for i in range(k):
        for q in range(cap.shape[1]):
            cap[i, q] = min(cap[i, q], stop[i])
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
    likely modes' widened progress, capped at the car ahead and at a red stop line, braking to
    a stop after the horizon). Pairs whose reach discs miss are 0; a pair covers the slices
    until both stand plus the tail, capped at the horizon."""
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
    cp = _claim_profiles(ri, fr, env, taus)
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
