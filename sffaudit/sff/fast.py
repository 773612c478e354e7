"""Single-step fast path for the driving policy: the ego's rho against its neighbours for a
handful of candidate accelerations (no torch). `ego_rho_for_accels` runs one numba kernel
(`kernels.ego_rho.ego_rows_rho`) over candidates x near actors; `ego_rho_for_rows` gathers the
rows inside the kernel (`ego_rows_rho_gather`)."""

from __future__ import annotations

import numpy as np

from sffaudit.log.types import ActorStates
from sffaudit.sff.config import SffConfig
from sffaudit.sff.kernels.claims import lane_args, route_lanes
from sffaudit.sff.kernels.ego_rho import (
    EgoRows,
    GatherSpec,
    StateColumns,
    ego_rows_rho,
    ego_rows_rho_gather,
    slice_grid,
)
from sffaudit.sff.lanes import LaneTable
from sffaudit.sff.procedure import frame_lanes


def state_columns(st: ActorStates) -> StateColumns:
    """The `StateColumns` (N,) of states `st` (views, no copies)."""
    return StateColumns(
        st.x, st.y, st.yaw, st.speed, st.accel, st.length, st.width, st.lane, st.kind
    )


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
    if along_lane:  # rare: rows off the lane table are projected as build_rows does
        lane = frame_lanes(lanes, lane, states.x[sel], states.y[sel], states.yaw[sel])
    n_path = lanes.chain.shape[1] if lanes is not None else 1
    route = np.full(n_path, -1, dtype=np.int64)
    if ego_path is not None and along_lane and lane[-1] >= 0:
        route = route_lanes(np.asarray(ego_path, np.int64), int(lane[-1]), lanes.chain)
    cols = (
        np.ascontiguousarray(q[sel], dtype=np.float64)
        for q in (
            states.x, states.y, states.yaw, states.speed, states.accel, states.length,
            states.width,
        )
    )
    er = EgoRows(
        *cols, lane, np.ascontiguousarray(react[sel]), np.asarray(brake_mps2, dtype=np.float64)[sel]
    )
    rho = ego_rows_rho(
        er, route, ego_path is not None, lane_args(lanes), along_lane, acc, float(t0_s),
        slice_grid(config),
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
    seq = np.zeros(0, np.int64) if ego_path is None else np.asarray(ego_path)
    st = state_columns(states)
    gs = GatherSpec(
        brake_by_kind, float(ego_reaction_s), float(other_reaction_s), seq,
        ego_path is not None, along_lane, config.prune_radius_m**2,
    )
    rho, ok = ego_rows_rho_gather(
        rows, st, gs, lane_args(lanes), acc, float(t0_s), slice_grid(config)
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
