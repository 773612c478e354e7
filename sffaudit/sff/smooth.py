"""The smooth (mollified) safety potential in torch, and its gradients (the safety force).

Each footprint's indicator is replaced by a separable soft box in its own frame,

    phi(x, y) = S((hl - |x|) / eps) * S((hw - |y|) / eps),  S(z) = smootherstep(z + 1/2),

which equals 1 inside the box shrunk by eps/2, 0 outside the box grown by eps/2, integrates to
exactly the box area and tends to the indicator as eps -> 0. The smooth potential is

    rho_eps = sum_k w_k * integral phi_A,k phi_B,k dx dy,

the integral by tensor Gauss-Legendre quadrature (quad_nodes^2 points) over A's support clipped
to the bounding box of B's support in A's frame. Slice weights w_k = dt for t_k <= end and, for
the one slice after the end, dt * (end + dt - t_k) / dt, so rho_eps is continuous in the stop
time (hence in v) too; the exact potential has no such ramp slice. Gradients come from
autograd through the whole claim construction (frame inverse, closed-form profile, lane frame);
the overlap integral of a (pair, slice) cell is one autograd node whose value and pose
derivatives come from one numba pass (`kernels.smooth_overlap`, `_SmoothOverlap`). The
(pair, slice) cells that contribute are picked without gradients by a numba kernel
(`kernels.potential.smooth_hits`). Consecutive cells of a pair at which neither footprint
moved (both standing, or both stopped in the tail) are one run: its poses are evaluated once,
at an arc length whose value is the run's and whose derivative is the weighted mean of the
cells' (`smooth_pair_potential`), so rho_eps and its gradient are those of the cell-by-cell sum
up to rounding (1e-14 relative on a town log) at the cost of one cell per run (51 stacked cars
for 300 steps: 10.1 s -> 3.5 s CPU for the forces; a 5000-step town log: 1.9x less).
"""

from __future__ import annotations

import numpy as np
import torch

from sffaudit.sff import profile
from sffaudit.sff.claims import first_slice
from sffaudit.sff.config import SffConfig
from sffaudit.sff.kernels.claims import lane_args
from sffaudit.sff.kernels.potential import smooth_hits
from sffaudit.sff.kernels.smooth_overlap import overlap_grad
from sffaudit.sff.lanes import LaneTable
from sffaudit.sff.procedure import ProcedureRows, lane_frame, path_poses


def smooth_pair_potential(
    rows: ProcedureRows,
    lanes: LaneTable | None,
    config: SffConfig,
    ia: np.ndarray,
    ib: np.ndarray,
    xa: torch.Tensor,
    xb: torch.Tensor,
) -> torch.Tensor:
    """rho_eps (P,) [m^2 s] for row pairs (ia, ib) as a differentiable function of the states
    xa, xb (P, 4) = (px, py, yaw, v) (float64 tensors). Rows of a pair share t0_s. The
    contributing (pair, slice) cells are picked without gradients by `kernels.potential.
    smooth_hits`."""
    p = ia.shape[0]
    if p == 0:
        return torch.zeros(0, dtype=torch.float64)
    dt = config.dt_claim_s
    eps = config.eps_m
    t0 = torch.as_tensor(rows.t0_s[ia])
    k0 = first_slice(rows.t0_s[ia], dt)

    def stop_elapsed(x: torch.Tensor, sel: np.ndarray) -> torch.Tensor:
        v = torch.clamp(x[:, 3], 0.0, None)
        return profile.stop_time(
            v,
            torch.as_tensor(rows.a[sel]),
            torch.as_tensor(rows.reaction_s[sel]),
            torch.as_tensor(rows.brake_mps2[sel]),
        )

    end = torch.minimum(
        t0 + torch.maximum(stop_elapsed(xa, ia), stop_elapsed(xb, ib)) + config.tail_s,
        t0 + config.max_horizon_s,
    )
    end_np = end.detach().numpy()
    k_last = np.floor(end_np / dt + 1e-9).astype(np.int64) + 1  # the ramp slice
    k_count = int(max((k_last - k0 + 1).max(), 1))
    kk = k0[:, None] + np.arange(k_count)[None, :]
    t_k = torch.as_tensor(kk * dt)
    tau = t_k - t0[:, None]
    weight = dt * torch.clamp((end[:, None] - t_k) / dt + 1.0, 0.0, 1.0)
    # slice-pairs whose grown supports overlap, found without gradients
    hit = smooth_hits(
        rows.kernel_rows,
        lane_args(lanes),
        ia,
        ib,
        tau.numpy(),
        (weight > 0).numpy(),
        0.5 * eps,
        config.blend_m,
    )
    pp, qq = np.nonzero(hit)
    if pp.shape[0] == 0:
        return (xa.sum() + xb.sum()) * 0.0 + torch.zeros(p, dtype=torch.float64)
    tabs = lanes.torch_tables() if lanes is not None else None
    pp_t, qq_t = torch.as_tensor(pp), torch.as_tensor(qq)
    sig_a = _arc_m(rows, xa, ia, pp, tau[pp_t, qq_t])
    sig_b = _arc_m(rows, xb, ib, pp, tau[pp_t, qq_t])
    w_cell = weight[pp_t, qq_t]
    # runs: consecutive cells of one pair at the same arc lengths of both rows (both standing
    # still) have the same poses, so one cell of weight W = sum w_k stands for the run, at
    # the arc length s + sum w_k (s_k - s) / W: the same value, and the same first
    # derivative (sum_k w_k ds_k/dx), so rho_eps and its gradient are unchanged
    sa_np, sb_np = sig_a.detach().numpy(), sig_b.detach().numpy()
    first = np.ones(pp.shape[0], dtype=bool)
    first[1:] = (pp[1:] != pp[:-1]) | (sa_np[1:] != sa_np[:-1]) | (sb_np[1:] != sb_np[:-1])
    run_t = torch.as_tensor(np.cumsum(first) - 1)
    n_run = int(run_t[-1]) + 1
    w_run = torch.zeros(n_run, dtype=torch.float64).index_add(0, run_t, w_cell)

    def run_arc(sig: torch.Tensor) -> torch.Tensor:
        rest = sig.detach()[torch.as_tensor(np.flatnonzero(first))]
        moved = torch.zeros(n_run, dtype=torch.float64).index_add(
            0, run_t, w_cell * (sig - sig.detach()))
        return (rest + moved / w_run)[:, None]

    pr = pp[first]
    fa = fb = None
    if lanes is not None:
        fa = tuple(q[pr] for q in lane_frame(rows, lanes, tabs, ia, xa))
        fb = tuple(q[pr] for q in lane_frame(rows, lanes, tabs, ib, xb))
    blend = config.blend_m
    ax, ay, ayaw = path_poses(rows, lanes, blend, run_arc(sig_a), ia[pr], xa[pr], tabs, fa)
    bx, by, byaw = path_poses(rows, lanes, blend, run_arc(sig_b), ib[pr], xb[pr], tabs, fb)
    area = _smooth_overlap(
        ax[:, 0],
        ay[:, 0],
        ayaw[:, 0],
        torch.as_tensor(rows.half_len[ia[pr]]),
        torch.as_tensor(rows.half_wid[ia[pr]]),
        bx[:, 0],
        by[:, 0],
        byaw[:, 0],
        torch.as_tensor(rows.half_len[ib[pr]]),
        torch.as_tensor(rows.half_wid[ib[pr]]),
        eps,
        config.quad_nodes,
    )
    contrib = area * w_run
    pp_t = torch.as_tensor(pr)
    return torch.zeros(p, dtype=torch.float64).index_add(0, pp_t, contrib)


def _arc_m(
    rows: ProcedureRows, x: torch.Tensor, sel: np.ndarray, pp: np.ndarray, tau_s: torch.Tensor
) -> torch.Tensor:
    """Arc length [m] of rows sel[pp] (Q,) at elapsed times tau_s (Q,) [s], differentiable in
    the speed x[pp, 3] (clamped at 0, as `procedure.poses` does)."""
    v = torch.clamp(x[torch.as_tensor(pp), 3], 0.0, None)
    rs = sel[pp]
    return profile.distance(v, torch.as_tensor(rows.a[rs]), torch.as_tensor(rows.reaction_s[rs]),
                            torch.as_tensor(rows.brake_mps2[rs]), tau_s)


class _SmoothOverlap(torch.autograd.Function):
    """integral phi_A phi_B [m^2] of Q box pairs as one graph node: forward and the derivative
    with respect to the six pose inputs from one numba pass (`kernels.smooth_overlap`)."""

    @staticmethod
    def forward(
        ctx: torch.autograd.function.FunctionCtx,
        pose_a: torch.Tensor,
        pose_b: torch.Tensor,
        half_a: np.ndarray,
        half_b: np.ndarray,
        eps: float,
        nodes: int,
    ) -> torch.Tensor:
        g, w = np.polynomial.legendre.leggauss(nodes)
        area, grad = overlap_grad(
            np.ascontiguousarray(pose_a.detach().numpy()),
            np.ascontiguousarray(pose_b.detach().numpy()),
            half_a,
            half_b,
            eps,
            g,
            w,
        )
        ctx.save_for_backward(torch.from_numpy(grad))
        return torch.from_numpy(area)

    @staticmethod
    def backward(
        ctx: torch.autograd.function.FunctionCtx, out: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, None, None, None, None]:
        (grad,) = ctx.saved_tensors
        g = out[:, None] * grad
        return g[:, :3], g[:, 3:], None, None, None, None


def _smooth_overlap(
    ax: torch.Tensor,
    ay: torch.Tensor,
    ayaw: torch.Tensor,
    ahl: torch.Tensor,
    ahw: torch.Tensor,
    bx: torch.Tensor,
    by: torch.Tensor,
    byaw: torch.Tensor,
    bhl: torch.Tensor,
    bhw: torch.Tensor,
    eps: float,
    nodes: int,
) -> torch.Tensor:
    """integral phi_A phi_B [m^2] for Q box pairs (all inputs (Q,); the half sizes carry no
    gradient)."""
    half_a = np.ascontiguousarray(torch.stack([ahl, ahw], 1).detach().numpy())
    half_b = np.ascontiguousarray(torch.stack([bhl, bhw], 1).detach().numpy())
    pose_a = torch.stack([ax, ay, ayaw], 1)
    pose_b = torch.stack([bx, by, byaw], 1)
    return _SmoothOverlap.apply(pose_a, pose_b, half_a, half_b, eps, nodes)


def smooth_grads(
    rows: ProcedureRows,
    lanes: LaneTable | None,
    config: SffConfig,
    ia: np.ndarray,
    ib: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """rho_eps (P,), d rho_eps / d x_A (P, 4), d rho_eps / d x_B (P, 4), x = (px, py, yaw, v)."""

    def state(sel: np.ndarray) -> torch.Tensor:
        x = np.stack([rows.x[sel], rows.y[sel], rows.yaw[sel], rows.v[sel]], 1)
        return torch.tensor(x, dtype=torch.float64, requires_grad=True)

    xa, xb = state(ia), state(ib)
    rho = smooth_pair_potential(rows, lanes, config, ia, ib, xa, xb)
    if ia.shape[0] == 0:
        return np.zeros(0), np.zeros((0, 4)), np.zeros((0, 4))
    ga, gb = torch.autograd.grad(rho.sum(), (xa, xb), allow_unused=True)
    ga = torch.zeros_like(xa) if ga is None else ga
    gb = torch.zeros_like(xb) if gb is None else gb
    return rho.detach().numpy(), ga.numpy(), gb.numpy()
