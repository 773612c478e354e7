"""The smooth (mollified) safety potential and its gradients (the safety force).

Each footprint's indicator is replaced by a separable soft box in its own frame,

    phi(x, y) = S((hl - |x|) / eps) * S((hw - |y|) / eps),  S(z) = smootherstep(z + 1/2),

which equals 1 inside the box shrunk by eps/2, 0 outside the box grown by eps/2, integrates to
exactly the box area and tends to the indicator as eps -> 0. The smooth potential is

    rho_eps = sum_k w_k * integral phi_A,k phi_B,k dx dy,

the integral by tensor Gauss-Legendre quadrature (quad_nodes^2 points) over A's support clipped
to the bounding box of B's support in A's frame. Slice weights w_k = dt for t_k <= end and, for
the one slice after the end, dt * (end + dt - t_k) / dt, so rho_eps is continuous in the stop
time (hence in v) too; the exact potential has no such ramp slice. Gradients come from
forward-mode differentiation (`dual.Dual`, four tangents: the actor's px, py, yaw, v) through
the whole claim construction (frame inverse, closed-form profile, lane frame, slice weights),
chained with the overlap integral's value and pose derivatives from one numba pass
(`kernels.smooth_overlap`); no autograd engine is loaded. The
(pair, slice) cells that contribute are picked without gradients by a numba kernel
(`kernels.potential.smooth_hits`). Consecutive cells of a pair at which neither footprint
moved (both standing, or both stopped in the tail) are one run: its poses are evaluated once,
at an arc length whose value is the run's and whose derivative is the weighted mean of the
cells' (`smooth_grads`), so rho_eps and its gradient are those of the cell-by-cell sum
up to rounding (1e-14 relative on a town log) at the cost of one cell per run (51 stacked cars
for 300 steps: 10.1 s -> 3.5 s CPU for the forces; a 5000-step town log: 1.9x less).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sffaudit.sff import profile
from sffaudit.sff.claims import end_time, first_slice
from sffaudit.sff.config import SffConfig
from sffaudit.sff.dual import Dual, primal, seed, tangent_of
from sffaudit.sff.kernels.claims import lane_args
from sffaudit.sff.kernels.potential import smooth_hits
from sffaudit.sff.kernels.smooth_overlap import overlap_grad
from sffaudit.sff.lanes import LaneTable
from sffaudit.sff.procedure import ProcedureRows, lane_frame, path_poses


def smooth_grads(
    rows: ProcedureRows,
    lanes: LaneTable | None,
    config: SffConfig,
    ia: np.ndarray,
    ib: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """rho_eps (P,) [m^2 s] of row pairs (ia, ib) (rows of a pair share t0_s), and its
    gradients d rho_eps / d x_A, d rho_eps / d x_B (P, 4) with respect to the states
    x = (px [m], py [m], yaw [rad], v [m/s]). The contributing (pair, slice) cells are picked
    without derivatives by `kernels.potential.smooth_hits`."""
    p = ia.shape[0]
    zeros = (np.zeros(p), np.zeros((p, 4)), np.zeros((p, 4)))
    if p == 0:
        return zeros
    dt = config.dt_claim_s
    # poses depend on the whole state, arc lengths and slice weights on the speed alone: the
    # former carry four tangents (px, py, yaw, v), the latter one (v)
    da, db = seed(_states(rows, ia)), seed(_states(rows, ib))
    va, vb = Dual(rows.v[ia], np.ones((1, p))), Dual(rows.v[ib], np.ones((1, p)))
    t0 = rows.t0_s[ia]
    k0 = first_slice(t0, dt)
    end_a = _end_s(rows, config, ia, ib, t0, va, vb.value)  # Dual in v_A
    end_b = _end_s(rows, config, ia, ib, t0, va.value, vb)  # Dual in v_B
    end = primal(end_a)
    k_last = np.floor(end / dt + 1e-9).astype(np.int64) + 1  # the ramp slice
    k_count = int(max((k_last - k0 + 1).max(), 1))
    t_k = (k0[:, None] + np.arange(k_count)[None, :]) * dt
    tau = t_k - t0[:, None]
    weight_a = dt * np.clip((end_a[:, None] - t_k) / dt + 1.0, 0.0, 1.0)
    weight_b = dt * np.clip((end_b[:, None] - t_k) / dt + 1.0, 0.0, 1.0)
    weight = primal(weight_a)
    # slice-pairs whose grown supports overlap, found without derivatives
    hit = smooth_hits(rows.kernel_rows, lane_args(lanes), ia, ib, tau, weight > 0,
                      0.5 * config.eps_m, config.blend_m)
    pp, qq = np.nonzero(hit)
    if pp.shape[0] == 0:
        return zeros
    sig_a = _arc_m(rows, va, ia, pp, tau[pp, qq])  # Dual in v
    sig_b = _arc_m(rows, vb, ib, pp, tau[pp, qq])
    w_cell = weight[pp, qq]
    # runs: consecutive cells of one pair at the same arc lengths of both rows (both standing
    # still) have the same poses, so one cell of weight W = sum w_k stands for the run, at
    # the arc length s + sum w_k (s_k - s) / W: the same value, and the same first
    # derivative (sum_k w_k ds_k/dx), so rho_eps and its gradient are unchanged
    first = np.ones(pp.shape[0], dtype=bool)
    first[1:] = ((pp[1:] != pp[:-1]) | (sig_a.value[1:] != sig_a.value[:-1])
                 | (sig_b.value[1:] != sig_b.value[:-1]))  # fmt: skip
    run = np.cumsum(first) - 1
    n_run = int(run[-1]) + 1

    def run_sum(values: np.ndarray) -> np.ndarray:
        return np.bincount(run, values, minlength=n_run)

    w_run = run_sum(w_cell)

    def run_arc(sig: Dual) -> Dual:
        """The run's arc length (R, 1), a Dual in (px, py, yaw, v)."""
        tangent = np.zeros((4, n_run, 1))
        tangent[3, :, 0] = run_sum(w_cell * sig.tangent[0]) / w_run
        return Dual(sig.value[first][:, None], tangent)

    pr = pp[first]
    fa = fb = None
    if lanes is not None:
        fa = tuple(q[pr] for q in lane_frame(rows, lanes, ia, da))
        fb = tuple(q[pr] for q in lane_frame(rows, lanes, ib, db))
    blend = config.blend_m
    pose_a = path_poses(rows, lanes, blend, run_arc(sig_a), ia[pr], da[pr], fa)
    pose_b = path_poses(rows, lanes, blend, run_arc(sig_b), ib[pr], db[pr], fb)
    nodes, node_w = np.polynomial.legendre.leggauss(config.quad_nodes)

    def half(sel: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(np.stack([rows.half_len[sel], rows.half_wid[sel]], 1))

    area, d_area = overlap_grad(
        np.ascontiguousarray(np.stack([primal(q)[:, 0] for q in pose_a], 1)),
        np.ascontiguousarray(np.stack([primal(q)[:, 0] for q in pose_b], 1)),
        half(ia[pr]), half(ib[pr]), config.eps_m, nodes, node_w,
    )  # fmt: skip
    rho = np.bincount(pr, area * w_run, minlength=p)

    def grad(pose: tuple[Any, Any, Any], cols: slice, weight_x: Dual) -> np.ndarray:
        # d/dx sum_runs w_run * area(pose(x)) = w_run * (d area/d pose . d pose/dx)
        #                                         + area * d w_run/dx
        d_pose = np.stack([tangent_of(q, 4)[:, :, 0] for q in pose], -1)  # (4, R, 3)
        t = w_run * np.einsum("jrc,rc->jr", d_pose, d_area[:, cols])
        t[3] += area * run_sum(weight_x.tangent[0][pp, qq])  # the slice weights: v only
        return np.stack([np.bincount(pr, tj, minlength=p) for tj in t], 1)

    return rho, grad(pose_a, slice(0, 3), weight_a), grad(pose_b, slice(3, 6), weight_b)


def _states(rows: ProcedureRows, sel: np.ndarray) -> np.ndarray:
    """(R, 4) states (px, py, yaw, v) of rows sel."""
    return np.stack([rows.x[sel], rows.y[sel], rows.yaw[sel], rows.v[sel]], 1)


def _end_s(rows: ProcedureRows, config: SffConfig, ia: np.ndarray, ib: np.ndarray,
           t0: np.ndarray, va: Any, vb: Any) -> Any:
    """End [s] of each pair's smooth window (`claims.end_time`, the exact potential's rule) for
    speeds va, vb (P,) [m/s]; a Dual if a speed is one."""

    def stop_at(v: Any, sel: np.ndarray) -> Any:
        v = np.clip(v, 0.0, None)
        return t0 + profile.stop_time(v, rows.a[sel], rows.reaction_s[sel], rows.brake_mps2[sel])

    return end_time(stop_at(va, ia), stop_at(vb, ib), t0, config)


def _arc_m(rows: ProcedureRows, v: Dual, sel: np.ndarray, pp: np.ndarray, tau_s: np.ndarray
           ) -> Dual:
    """Arc length [m] of rows sel[pp] (Q,) at elapsed times tau_s (Q,) [s], differentiable in
    the speed v[pp] (P,) [m/s] (clamped at 0, as `procedure.poses` does)."""
    v = np.clip(v[pp], 0.0, None)
    rs = sel[pp]
    return profile.distance(v, rows.a[rs], rows.reaction_s[rs], rows.brake_mps2[rs], tau_s)
