"""Safety potential rho_AB >= 0 (exact), broad phase, and the pair kernel shared with the audit.

spacetime: rho = sum over the pair's common slices k of area(A_k cap B_k) * dt_claim_s [m^2 s].
The slices run from the first grid time at or after "now" until both actors have stopped plus
the tail (capped by max_horizon_s). Candidates go through a per-slice bounding-circle test and
only survivors are clipped (`kernels.geometry.rect_area`).
spatial: rho = area(union_k A_k cap union_k B_k) [m^2] (shapely; the seed paper's version).
"""

from __future__ import annotations

import numpy as np
import shapely

from sffaudit.sff.claims import Claims, end_time, n_slices
from sffaudit.sff.config import SffConfig
from sffaudit.sff.kernels.potential import PoseGrid, grid_rho


def candidate_pairs(claims: Claims, config: SffConfig) -> np.ndarray:
    """(P, 2) row pairs i < j whose claims may intersect: centres within prune_radius_m, reach
    discs overlapping and per-claim AABBs (over all slices) overlapping."""
    n = claims.n
    if n < 2:
        return np.zeros((0, 2), dtype=np.int64)
    i, j = np.triu_indices(n, 1)
    r = claims.rows
    dist = np.hypot(r.x[i] - r.x[j], r.y[i] - r.y[j])
    box = claims.aabb
    ok = (dist <= config.prune_radius_m) & (dist < r.reach_m[i] + r.reach_m[j])
    ok &= (box[i, 0] <= box[j, 2]) & (box[j, 0] <= box[i, 2])
    ok &= (box[i, 1] <= box[j, 3]) & (box[j, 1] <= box[i, 3])
    return np.stack([i[ok], j[ok]], axis=1).astype(np.int64)


def pair_slice_counts(claims: Claims, pairs: np.ndarray) -> np.ndarray:
    """(P,) number of common slices of each pair."""
    a, b = pairs[:, 0], pairs[:, 1]
    end = end_time(claims.stop_t_s[a], claims.stop_t_s[b], claims.t0_s, claims.config)
    return np.minimum(n_slices(end, claims.k0, claims.config.dt_claim_s), claims.t_s.shape[0])


def spacetime_kernel(
    cx: np.ndarray, cy: np.ndarray, cyaw: np.ndarray, hl: np.ndarray, hw: np.ndarray,
    ia: np.ndarray, ib: np.ndarray, n_common: np.ndarray, dt_claim_s: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact spacetime potential for pairs of rows.

    cx, cy, cyaw: (R, K) footprint poses of R rows on a shared slice grid; hl, hw (R,) half
    sizes [m]; ia, ib (P,) row indices; n_common (P,) slices in common. Returns rho (P,)
    [m^2 s] and the slice index of the largest overlap per pair (-1 if none). numba kernel
    (`kernels.potential.grid_rho`).
    """
    if ia.shape[0] == 0:
        return np.zeros(0), np.zeros(0, dtype=np.int64)
    f64 = [np.ascontiguousarray(q, dtype=np.float64) for q in (cx, cy, cyaw, hl, hw)]
    return grid_rho(PoseGrid(*f64), np.asarray(ia, np.int64), np.asarray(ib, np.int64),
                    np.asarray(n_common, np.int64), float(dt_claim_s))


def potential(claims: Claims, pairs: np.ndarray, config: SffConfig | None = None) -> np.ndarray:
    """rho (P,) of row pairs (P, 2): [m^2 s] in spacetime mode, [m^2] in spatial mode."""
    config = claims.config if config is None else config
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    if config.mode == "spatial":
        return spatial_potential(claims, pairs)
    n_common = pair_slice_counts(claims, pairs)
    rho, _ = spacetime_kernel(
        claims.center[..., 0], claims.center[..., 1], claims.yaw, claims.half_len,
        claims.half_wid, pairs[:, 0], pairs[:, 1], n_common, claims.config.dt_claim_s,
    )
    return rho


def spatial_potential(claims: Claims, pairs: np.ndarray) -> np.ndarray:
    """area(union_k A_k cap union_k B_k) [m^2] per pair, slices as in the spacetime mode."""
    out = np.zeros(pairs.shape[0])
    for p, (a, b) in enumerate(pairs):  # reporting mode: shapely per pair
        end = end_time(claims.stop_t_s[a], claims.stop_t_s[b], claims.t0_s, claims.config)
        ua, ub = claims.union(int(a), float(end)), claims.union(int(b), float(end))
        out[p] = shapely.area(shapely.intersection(ua, ub))
    return out
