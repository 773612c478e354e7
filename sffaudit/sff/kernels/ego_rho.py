"""The driving policy's kernels (numba): the ego's spacetime potential against its neighbours
for a handful of candidate accelerations held during its reaction time (`sff.fast`).

`ego_rho` works on built rows, `ego_rows_rho` builds them first (`claims.rows_core`) and
`ego_rows_rho_gather` also gathers them from full state columns, so one policy step is one
kernel call. Inputs travel as named structures: `EgoRows`, `StateColumns`, `GatherSpec`,
`SliceGrid` (here) and `RowArrays`, `LaneArrays` (`kernels.claims`).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from sffaudit.sff.kernels.claims import (
    N_COLS,
    RHL,
    RHW,
    LaneArrays,
    RowArrays,
    RowInputs,
    fill_poses,
    route_lanes,
    rows_core,
)
from sffaudit.sff.kernels.geometry import distance, stop_time
from sffaudit.sff.kernels.overlap import sum_overlap
from sffaudit.sff.kernels.pairs import EPS_T


class SliceGrid(NamedTuple):
    """The claim's time grid and procedure constants (`slice_grid(config)`): dt [s] slice
    spacing, tail_s [s] claimed time after standstill, horizon_s [s] cap after "now", blend_m
    [m] decay length of the lateral offset, margin_m [m] footprint margin per side."""

    dt: float
    tail_s: float
    horizon_s: float
    blend_m: float
    margin_m: float


class EgoRows(NamedTuple):
    """M actor rows for `ego_rows_rho`, the ego last, all (M,): x, y [m], yaw [rad], v [m/s],
    a [m/s^2], length, width [m], lane (int64 frame lane, -1 if none), react [s] reaction
    time, brake [m/s^2]."""

    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    a: np.ndarray
    length: np.ndarray
    width: np.ndarray
    lane: np.ndarray
    react: np.ndarray
    brake: np.ndarray


class StateColumns(NamedTuple):
    """Full actor state columns (N,) of `ActorStates`: x, y [m], yaw [rad], v [m/s], a
    [m/s^2], length, width [m], lane (frame lane, -1 if none), kind (actor kind code)."""

    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    a: np.ndarray
    length: np.ndarray
    width: np.ndarray
    lane: np.ndarray
    kind: np.ndarray


class GatherSpec(NamedTuple):
    """How `ego_rows_rho_gather` builds its rows: brake_by_kind (K,) [m/s^2] per actor kind,
    ego_reaction_s / other_reaction_s [s], ego_seq (S,) int64 the ego's route lanes (used if
    has_route), along_lane (brake-along-lane), prune_r2 [m^2] squared prune radius."""

    brake_by_kind: np.ndarray
    ego_reaction_s: float
    other_reaction_s: float
    ego_seq: np.ndarray
    has_route: bool
    along_lane: bool
    prune_r2: float


def slice_grid(config: Any) -> SliceGrid:
    """`SliceGrid` of an `SffConfig`."""
    return SliceGrid(
        float(config.dt_claim_s), float(config.tail_s), float(config.max_horizon_s),
        float(config.blend_m), float(config.margin_m),
    )


@njit(cache=True)
def ego_rho(
    ra: RowArrays, lt: LaneArrays, reach: np.ndarray, stop_t: np.ndarray, ego: int,
    accels: np.ndarray, t0: float, sg: SliceGrid,
) -> np.ndarray:
    """rho (C, M) [m^2 s] between row `ego` holding accels[c] [m/s^2] during its reaction and
    every other row (0 for the ego's own column and rows whose reach discs miss). ra.rm is
    modified in place (the ego row's acceleration). reach (M,) [m], stop_t (M,) absolute
    standstill times [s] of the rows as built (the ego's are recomputed per candidate)."""
    rm = ra.rm
    dt = sg.dt
    m = rm.shape[0]
    nc = accels.shape[0]
    out = np.zeros((nc, m))
    k0 = int(math.ceil(t0 / dt - EPS_T))
    k_max = max(int(math.floor(sg.horizon_s / dt)) + 2, 1)
    taus = np.empty(k_max)
    for k in range(k_max):
        taus[k] = (k0 + k) * dt - t0
    pe = np.empty((3, k_max))
    p_other = np.empty((m, 3, k_max))  # the others' poses do not depend on the candidate
    done = np.zeros(m, np.int64)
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
        for j in range(m):
            if j == ego:
                continue
            dx = rm[j, 0] - rm[ego, 0]
            dy = rm[j, 1] - rm[ego, 1]
            rs = reach[j] + reach_e
            if not (dx * dx + dy * dy < rs * rs):
                continue
            end = min(max(stop_e, stop_t[j]) + sg.tail_s, t0 + sg.horizon_s)
            n = max(int(math.floor(end / dt + EPS_T)) - k0 + 1, 0)
            n = min(n, k_max)
            if n > filled:
                fill_poses(ra, ego, sg.blend_m, taus, n, lt, pe)
                filled = n
            if n > done[j]:
                fill_poses(ra, j, sg.blend_m, taus, n, lt, p_other[j])
                done[j] = n
            # the lower row (the other actor) is clipped by the higher one (the ego)
            acc, _ = sum_overlap(p_other[j], pe, n, rm[j, RHL], rm[j, RHW], hl, hw, buf)
            out[c, j] = acc * dt
    return out


@njit(cache=True)
def ego_rows_rho(
    er: EgoRows, ego_plane: np.ndarray, has_route: bool, lt: LaneArrays, along_lane: bool,
    accels: np.ndarray, t0: float, sg: SliceGrid,
) -> np.ndarray:
    """`procedure.build_rows` + `ego_rho` in one call for M rows `er`, the ego last (lane
    already projected); ego_plane (P,) the ego's route path lanes (used if has_route); the
    default paths are lt.chain. Returns rho (C, M) [m^2 s] (the ego's own column 0)."""
    m = er.x.shape[0]
    n_path = lt.chain.shape[1] if lt.present else 1
    ego = m - 1
    vv = np.maximum(er.v, 0.0)
    along = np.zeros(m, np.bool_)
    ln = np.zeros(m, np.int64)
    pl = np.full((m, n_path), -1, np.int64)
    if along_lane and lt.present:
        for i in range(m):
            if er.lane[i] >= 0:
                along[i] = True
                ln[i] = er.lane[i]
                for q in range(n_path):
                    pl[i, q] = lt.chain[er.lane[i], q]
        if has_route and along[ego]:
            for q in range(n_path):
                pl[ego, q] = ego_plane[q]
    hl = 0.5 * er.length + sg.margin_m
    hw = 0.5 * er.width + sg.margin_m
    fr = rows_core(
        RowInputs(er.x, er.y, er.yaw, vv, er.a, ln, along, pl, er.react, er.brake, hl, hw), lt
    )
    rm = np.empty((m, N_COLS))
    for i in range(m):
        rm[i, 0], rm[i, 1], rm[i, 2] = er.x[i], er.y[i], er.yaw[i]
        rm[i, 3], rm[i, 4] = vv[i], er.a[i]
        rm[i, 5], rm[i, 6], rm[i, 7] = er.react[i], er.brake[i], 1.0 if along[i] else 0.0
        rm[i, 8], rm[i, 9], rm[i, 10] = fr.s0[i], fr.d0[i], fr.e0[i]
        rm[i, 11], rm[i, 12], rm[i, 13] = hl[i], hw[i], t0
    stop_t = t0 + fr.stop_s
    return ego_rho(RowArrays(rm, pl, fr.path_off), lt, fr.reach_m, stop_t, ego, accels, t0, sg)


@njit(cache=True)
def _route_lanes(gs: GatherSpec, lane_ego: int, chain: np.ndarray) -> np.ndarray:
    """The ego's path lanes (P,): `claims.route_lanes` of its route when it has one and brakes
    along its lane, else -1."""
    if not (gs.has_route and gs.along_lane):
        return np.full(chain.shape[1], -1, np.int64)
    return route_lanes(gs.ego_seq.astype(np.int64), lane_ego, chain)


@njit(cache=True)
def ego_rows_rho_gather(
    rows: np.ndarray, st: StateColumns, gs: GatherSpec, lt: LaneArrays, accels: np.ndarray,
    t0: float, sg: SliceGrid,
) -> tuple[np.ndarray, bool]:
    """`fast.ego_rho_for_accels` of the rows `rows` (R,) of full state columns `st` (N,), the
    ego rows[0], without gathering them in Python: the ego reacts in gs.ego_reaction_s,
    everyone else in gs.other_reaction_s, brakes gs.brake_by_kind[kind]. Returns (rho (C, R)
    [m^2 s], ok); ok is False (and rho zeros) when a row the potential needs has no lane in
    the table: the caller then projects it with `ego_rho_for_accels` (rare)."""
    r = rows.shape[0]
    c = accels.shape[0]
    out = np.zeros((c, r))
    e = rows[0]
    near = np.empty(r, np.int64)  # positions in rows within the prune radius, ego excluded
    k = 0
    for j in range(1, r):
        dx, dy = st.x[rows[j]] - st.x[e], st.y[rows[j]] - st.y[e]
        if dx * dx + dy * dy <= gs.prune_r2:
            near[k] = j
            k += 1
    if k == 0 or c == 0:
        return out, True
    m = k + 1
    sel = np.empty(m, np.int64)
    for j in range(k):
        sel[j] = rows[near[j]]
    sel[k] = e
    ln = np.empty(m, np.int64)
    for j in range(m):
        ln[j] = st.lane[sel[j]]
        if gs.along_lane and (ln[j] < 0 or ln[j] >= lt.nseg.shape[0]):
            return out, False
    route = _route_lanes(gs, ln[k], lt.chain)
    gx, gy, gyaw, gv = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    ga, gl, gw = np.empty(m), np.empty(m), np.empty(m)
    react, brake = np.empty(m), np.empty(m)
    for j in range(m):
        i = sel[j]
        gx[j], gy[j], gyaw[j], gv[j], ga[j] = st.x[i], st.y[i], st.yaw[i], st.v[i], st.a[i]
        gl[j], gw[j] = st.length[i], st.width[i]
        react[j] = gs.other_reaction_s if j < k else gs.ego_reaction_s
        brake[j] = gs.brake_by_kind[np.int64(st.kind[i])]
    er = EgoRows(gx, gy, gyaw, gv, ga, gl, gw, ln, react, brake)
    rho = ego_rows_rho(er, route, gs.has_route, lt, gs.along_lane, accels, t0, sg)
    for j in range(k):
        for q in range(c):
            out[q, near[j]] = rho[q, j]
    return out, True
