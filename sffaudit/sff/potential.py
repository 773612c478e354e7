"""Safety potential rho_AB >= 0 (exact), broad phase, and the pair kernel shared with the audit.

spacetime [m^2 s], as the audit computes it (`SffConfig.integration`): "exact" = integral over
t in [t0, t_end) of area(A(t) cap B(t)) dt in continuous time (`kernels.exact`), t_end = both
stopped plus the tail (capped by max_horizon_s); "grid" = sum over the pair's common slices k of
area(A_k cap B_k) * dt_claim_s, slices from the first grid time at or after "now" to t_end, each
clipped after a bounding-circle test (`kernels.geometry.rect_area`). Claims known only by their
slices (`Claims.sampled`, e.g. the predictor's) always take the grid sum.
spatial: rho = area(S_A cap S_B) [m^2], S the set each footprint sweeps from now through its
slices (`Claims.swept`; shapely; the seed paper's version, without the tunnelling of a union of
sampled slices).
"""

from __future__ import annotations

import numpy as np
import shapely

from sffaudit.sff.claims import Claims, end_time, n_slices
from sffaudit.sff.config import SffConfig
from sffaudit.sff.kernels.claims import lane_args
from sffaudit.sff.kernels.exact import exact_pair_rho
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
    if pairs.shape[0] and config.integration == "exact" and not claims.sampled:
        a, b = pairs[:, 0], pairs[:, 1]
        t0 = np.full(a.shape[0], float(claims.t0_s))
        end = end_time(claims.stop_t_s[a], claims.stop_t_s[b], t0, claims.config)
        rho, _ = exact_pair_rho(claims.rows.kernel_rows, lane_args(claims.lanes), a, b, t0,
                                np.asarray(end, np.float64), config.blend_m, config.quad_rel_tol)
        return rho
    n_common = pair_slice_counts(claims, pairs)
    rho, _ = spacetime_kernel(
        claims.center[..., 0], claims.center[..., 1], claims.yaw, claims.half_len,
        claims.half_wid, pairs[:, 0], pairs[:, 1], n_common, claims.config.dt_claim_s,
    )
    return rho


def spatial_potential(claims: Claims, pairs: np.ndarray) -> np.ndarray:
    """area(S_a cap S_b) [m^2] per pair, S the swept sets (`Claims.swept`) until the pair's
    end time."""
    out = np.zeros(pairs.shape[0])
    for p, (a, b) in enumerate(pairs):  # reporting mode: shapely per pair
        end = end_time(claims.stop_t_s[a], claims.stop_t_s[b], claims.t0_s, claims.config)
        ua, ub = claims.swept(int(a), float(end)), claims.swept(int(b), float(end))
        out[p] = shapely.area(shapely.intersection(ua, ub))
    return out
