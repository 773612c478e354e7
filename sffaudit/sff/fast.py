"""Single-step fast path for the driving policy: the ego's rho against its neighbours for a
handful of candidate accelerations (no torch). `ego_rho_for_accels` runs one numba kernel
(`nb_kernels.ego_rows_rho`) over candidates x near actors; `ego_rho_for_accels_reference` is the
numpy version it must equal."""

from __future__ import annotations

import numpy as np

from sffaudit.log.types import ActorStates
from sffaudit.sff.claims import end_time, first_slice, n_slices
from sffaudit.sff.config import SffConfig
from sffaudit.sff.lanes import LaneTable
from sffaudit.sff.nb_kernels import ego_rows_rho, ego_rows_rho_gather, lane_args
from sffaudit.sff.potential import spacetime_kernel_reference
from sffaudit.sff.procedure import _route_path, build_rows, poses


def ego_rho_for_accels_reference(
    states: ActorStates,
    lanes: LaneTable | None,
    config: SffConfig,
    *,
    ego_row: int,
    accels_mps2: np.ndarray,
    brake_mps2: np.ndarray,
    t0_s: float,
    reaction_s: np.ndarray | float | None = None,
    ego_path: np.ndarray | None = None,
) -> np.ndarray:
    """rho (C, N) [m^2 s] between the ego, holding candidate acceleration accels_mps2[c]
    during its reaction time, and every actor row (0 for the ego's own column and for actors
    outside the prune radius or whose claims cannot reach). brake_mps2 (N,) [m/s^2];
    ego_path: the ego's route as a lane sequence. numpy reference of `ego_rho_for_accels`."""
    acc = np.asarray(accels_mps2, dtype=np.float64).reshape(-1)
    n, c = states.n, acc.shape[0]
    react = np.broadcast_to(
        np.asarray(config.reaction_s if reaction_s is None else reaction_s, dtype=np.float64),
        (n,),
    )
    dx, dy = states.x - states.x[ego_row], states.y - states.y[ego_row]
    near = np.flatnonzero(dx * dx + dy * dy <= config.prune_radius_m**2)
    near = near[near != ego_row]
    sel = np.concatenate([near, np.full(c, ego_row)])
    accel = states.accel[sel].copy()
    accel[near.shape[0] :] = acc
    paths = {int(near.shape[0]) + i: ego_path for i in range(c)} if ego_path is not None else None
    m = sel.shape[0]
    rows = build_rows(
        x=states.x[sel],
        y=states.y[sel],
        yaw=states.yaw[sel],
        v=states.speed[sel],
        a=accel,
        length_m=states.length[sel],
        width_m=states.width[sel],
        lane=states.lane[sel],
        t0_s=np.full(m, float(t0_s)),
        reaction_s=react[sel].astype(np.float64),
        brake_mps2=np.asarray(brake_mps2, dtype=np.float64)[sel],
        margin_m=config.margin_m,
        along_lane=config.procedure == "brake-along-lane" and lanes is not None,
        lanes=lanes,
        blend_m=config.blend_m,
        paths=paths,
        fast=False,
    )
    out = np.zeros((c, n))
    k = near.shape[0]
    other = np.tile(np.arange(k), c)
    ego = np.repeat(np.arange(k, k + c), k)
    d2 = (rows.x[other] - rows.x[ego]) ** 2 + (rows.y[other] - rows.y[ego]) ** 2
    ok = d2 < (rows.reach_m[other] + rows.reach_m[ego]) ** 2
    other, ego = other[ok], ego[ok]
    if other.shape[0] == 0:
        return out
    dt = config.dt_claim_s
    k0 = int(first_slice(t0_s, dt))
    end = end_time(rows.stop_t_s[ego], rows.stop_t_s[other], t0_s, config)
    n_common = n_slices(end, k0, dt)
    used = np.unique(np.concatenate([other, ego]))
    remap = np.full(m, -1)
    remap[used] = np.arange(used.shape[0])
    k_count = int(max(n_common.max(), 1))
    tau = np.broadcast_to((k0 + np.arange(k_count)) * dt - t0_s, (used.shape[0], k_count))
    cx, cy, cyaw = poses(rows, lanes, config.blend_m, tau, sel=used)
    rho, _ = spacetime_kernel_reference(
        cx,
        cy,
        cyaw,
        rows.half_len[used],
        rows.half_wid[used],
        remap[ego],
        remap[other],
        n_common,
        dt,
    )
    out[ego - k, near[other]] = rho
    return out


def ego_rho_for_accels(
    states: ActorStates,
    lanes: LaneTable | None,
    config: SffConfig,
    *,
    ego_row: int,
    accels_mps2: np.ndarray,
    brake_mps2: np.ndarray,
    t0_s: float,
    reaction_s: np.ndarray | float | None = None,
    ego_path: np.ndarray | None = None,
) -> np.ndarray:
    """rho (C, N) [m^2 s] between the ego, holding candidate acceleration accels_mps2[c]
    during its reaction time, and every actor row (0 for the ego's own column and for actors
    outside the prune radius or whose claims cannot reach). brake_mps2 (N,) [m/s^2];
    ego_path: the ego's route as a lane sequence. Pass a prepared `LaneTable`."""
    acc = np.ascontiguousarray(accels_mps2, dtype=np.float64).reshape(-1)
    n, c = states.n, acc.shape[0]
    react = np.broadcast_to(
        np.asarray(config.reaction_s if reaction_s is None else reaction_s, dtype=np.float64),
        (n,),
    )
    dx, dy = states.x - states.x[ego_row], states.y - states.y[ego_row]
    near = np.flatnonzero(dx * dx + dy * dy <= config.prune_radius_m**2)
    near = near[near != ego_row]
    k = near.shape[0]
    out = np.zeros((c, n))
    if k == 0 or c == 0:
        return out
    sel = np.append(near, ego_row)
    lane = states.lane[sel].astype(np.int64)
    along_lane = config.procedure == "brake-along-lane" and lanes is not None
    if along_lane:
        bad = (lane < 0) | (lane >= lanes.n_lanes)
        if np.any(bad):  # rare: project like build_rows does
            proj, _, _, _ = lanes.road_map.project(
                np.stack([states.x[sel][bad], states.y[sel][bad]], 1), states.yaw[sel][bad]
            )
            lane[bad] = proj
    n_path = lanes.chain.shape[1] if lanes is not None else 1
    route = np.full(n_path, -1, dtype=np.int64)
    if ego_path is not None and along_lane and lane[-1] >= 0:
        route = _route_path(lanes, int(lane[-1]), np.asarray(ego_path), n_path)
    lt = lane_args(lanes)
    rho = ego_rows_rho(
        *(
            np.ascontiguousarray(q[sel], dtype=np.float64)
            for q in (
                states.x,
                states.y,
                states.yaw,
                states.speed,
                states.accel,
                states.length,
                states.width,
            )
        ),
        lane,
        np.ascontiguousarray(react[sel]),
        np.asarray(brake_mps2, dtype=np.float64)[sel],
        route,
        ego_path is not None,
        lanes.chain if lanes is not None else np.full((1, 1), -1, dtype=np.int64),
        lt[0],
        lt[1],
        lt[2],
        lt[3],
        lanes.T if lanes is not None else lt[3],
        lt[4],
        lt[5],
        lanes.length_m if lanes is not None else np.ones(1),
        lanes.max_bisect_iters if lanes is not None else 1,
        lanes is not None,
        along_lane,
        acc,
        float(t0_s),
        config.margin_m,
        config.dt_claim_s,
        config.tail_s,
        config.max_horizon_s,
        config.blend_m,
    )
    out[:, near] = rho[:, :k]
    return out


def ego_rho_for_rows(
    states: ActorStates,
    rows: np.ndarray,
    lanes: LaneTable,
    config: SffConfig,
    *,
    accels_mps2: np.ndarray,
    brake_by_kind: np.ndarray,
    t0_s: float,
    ego_reaction_s: float,
    other_reaction_s: float,
    ego_path: np.ndarray | None = None,
) -> np.ndarray:
    """rho (C, R) [m^2 s] of the ego (actor row rows[0]) against the actor rows `rows` (R,),
    the ego reacting in ego_reaction_s [s], every other actor in other_reaction_s, each
    braking at brake_by_kind[kind] [m/s^2]: `ego_rho_for_accels(states.take(rows), ...)`
    with ego_row 0, without building the sub-states (the policy's hot path)."""
    acc = np.ascontiguousarray(accels_mps2, dtype=np.float64).reshape(-1)
    along_lane = config.procedure == "brake-along-lane"
    lt = lane_args(lanes)
    seq = np.zeros(0, np.int64) if ego_path is None else np.asarray(ego_path)
    rho, ok = ego_rows_rho_gather(
        rows,
        states.x,
        states.y,
        states.yaw,
        states.speed,
        states.accel,
        states.length,
        states.width,
        states.lane,
        states.kind,
        brake_by_kind,
        float(ego_reaction_s),
        float(other_reaction_s),
        seq,
        ego_path is not None,
        lanes.chain,
        lt[0],
        lt[1],
        lt[2],
        lt[3],
        lanes.T,
        lt[4],
        lt[5],
        lanes.length_m,
        lanes.max_bisect_iters,
        along_lane,
        acc,
        float(t0_s),
        config.prune_radius_m**2,
        config.margin_m,
        config.dt_claim_s,
        config.tail_s,
        config.max_horizon_s,
        config.blend_m,
    )
    if ok:
        return rho
    sub = states.take(rows)  # a lane to project: the general path
    react = np.full(sub.n, float(other_reaction_s))
    react[0] = ego_reaction_s
    return ego_rho_for_accels(
        sub,
        lanes,
        config,
        ego_row=0,
        accels_mps2=acc,
        brake_mps2=brake_by_kind[sub.kind.astype(np.int64)],
        t0_s=t0_s,
        reaction_s=react,
        ego_path=ego_path,
    )
