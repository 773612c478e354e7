"""Single-step fast path for the driving policy: the ego's rho against its neighbours for a
handful of candidate accelerations (numpy only, no torch)."""

from __future__ import annotations

import numpy as np

from sffaudit.log.types import ActorStates
from sffaudit.sff.claims import end_time, first_slice, n_slices
from sffaudit.sff.config import SffConfig
from sffaudit.sff.lanes import LaneTable
from sffaudit.sff.potential import spacetime_kernel
from sffaudit.sff.procedure import build_rows, poses


def ego_rho_for_accels(
    states: ActorStates, lanes: LaneTable | None, config: SffConfig, *, ego_row: int,
    accels_mps2: np.ndarray, brake_mps2: np.ndarray, t0_s: float,
    reaction_s: np.ndarray | float | None = None, ego_path: np.ndarray | None = None,
) -> np.ndarray:
    """rho (C, N) [m^2 s] between the ego, holding candidate acceleration accels_mps2[c]
    during its reaction time, and every actor row (0 for the ego's own column and for actors
    outside the prune radius or whose claims cannot reach). brake_mps2 (N,) [m/s^2];
    ego_path: the ego's route as a lane sequence. Pass a prepared `LaneTable`."""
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
        x=states.x[sel], y=states.y[sel], yaw=states.yaw[sel], v=states.speed[sel], a=accel,
        length_m=states.length[sel], width_m=states.width[sel], lane=states.lane[sel],
        t0_s=np.full(m, float(t0_s)), reaction_s=react[sel].astype(np.float64),
        brake_mps2=np.asarray(brake_mps2, dtype=np.float64)[sel], margin_m=config.margin_m,
        along_lane=config.procedure == "brake-along-lane" and lanes is not None, lanes=lanes,
        blend_m=config.blend_m, paths=paths,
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
    rho, _ = spacetime_kernel(
        cx, cy, cyaw, rows.half_len[used], rows.half_wid[used], remap[ego], remap[other],
        n_common, dt,
    )
    out[ego - k, near[other]] = rho
    return out
