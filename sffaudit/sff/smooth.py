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
the soft step S is one autograd node with its closed-form derivative (`_SoftStep`). The
(pair, slice) cells that contribute are picked without gradients by a numba kernel
(`kernels.potential.smooth_hits`).
"""

from __future__ import annotations

import numpy as np
import torch

from sffaudit.sff import profile
from sffaudit.sff.claims import first_slice
from sffaudit.sff.config import SffConfig
from sffaudit.sff.kernels.claims import lane_args
from sffaudit.sff.kernels.potential import smooth_hits
from sffaudit.sff.lanes import LaneTable
from sffaudit.sff.procedure import ProcedureRows, lane_frame, poses


class _SoftStep(torch.autograd.Function):
    """S(z / eps + 1/2), S the clamped smootherstep, with its closed-form derivative
    S'(t) = 30 t^2 (1 - t)^2 / eps: one graph node instead of eight elementwise ones on the
    (Q, n, n) quadrature tensors (the backward pass dominated the force's cost)."""

    @staticmethod
    def forward(ctx: torch.autograd.function.FunctionCtx, z: torch.Tensor, eps: float
                ) -> torch.Tensor:
        t = torch.clamp(z / eps + 0.5, 0.0, 1.0)
        ctx.save_for_backward(t)
        ctx.eps = eps
        return t * t * t * (10.0 + t * (-15.0 + 6.0 * t))

    @staticmethod
    def backward(ctx: torch.autograd.function.FunctionCtx, grad: torch.Tensor
                 ) -> tuple[torch.Tensor, None]:
        (t,) = ctx.saved_tensors
        u = t * (1.0 - t)
        return grad * (30.0 / ctx.eps) * u * u, None


def _soft_step(z: torch.Tensor, eps: float) -> torch.Tensor:
    return _SoftStep.apply(z, eps)


def smooth_pair_potential(
    rows: ProcedureRows, lanes: LaneTable | None, config: SffConfig, ia: np.ndarray,
    ib: np.ndarray, xa: torch.Tensor, xb: torch.Tensor,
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
            v, torch.as_tensor(rows.a[sel]), torch.as_tensor(rows.reaction_s[sel]),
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
    hit = smooth_hits(rows.kernel_rows, lane_args(lanes), ia, ib, tau.numpy(),
                      (weight > 0).numpy(), 0.5 * eps, config.blend_m)
    pp, qq = np.nonzero(hit)
    if pp.shape[0] == 0:
        return (xa.sum() + xb.sum()) * 0.0 + torch.zeros(p, dtype=torch.float64)
    tabs = lanes.torch_tables() if lanes is not None else None
    tq = tau[pp, qq][:, None]
    fa = fb = None
    if lanes is not None:
        fa = tuple(q[pp] for q in lane_frame(rows, lanes, tabs, ia, xa))
        fb = tuple(q[pp] for q in lane_frame(rows, lanes, tabs, ib, xb))
    ax, ay, ayaw = poses(rows, lanes, config.blend_m, tq, sel=ia[pp], x=xa[pp], tabs=tabs, frame=fa)
    bx, by, byaw = poses(rows, lanes, config.blend_m, tq, sel=ib[pp], x=xb[pp], tabs=tabs, frame=fb)
    area = _smooth_overlap(
        ax[:, 0], ay[:, 0], ayaw[:, 0], torch.as_tensor(rows.half_len[ia[pp]]),
        torch.as_tensor(rows.half_wid[ia[pp]]), bx[:, 0], by[:, 0], byaw[:, 0],
        torch.as_tensor(rows.half_len[ib[pp]]), torch.as_tensor(rows.half_wid[ib[pp]]),
        eps, config.quad_nodes,
    )
    pp_t, qq_t = torch.as_tensor(pp), torch.as_tensor(qq)
    contrib = area * weight[pp_t, qq_t]
    return torch.zeros(p, dtype=torch.float64).index_add(0, pp_t, contrib)


def _smooth_overlap(
    ax: torch.Tensor, ay: torch.Tensor, ayaw: torch.Tensor, ahl: torch.Tensor, ahw: torch.Tensor,
    bx: torch.Tensor, by: torch.Tensor, byaw: torch.Tensor, bhl: torch.Tensor, bhw: torch.Tensor,
    eps: float, nodes: int,
) -> torch.Tensor:
    """integral phi_A phi_B [m^2] for Q box pairs (all inputs (Q,))."""
    ca, sa = torch.cos(ayaw), torch.sin(ayaw)
    rx, ry = bx - ax, by - ay
    dx = ca * rx + sa * ry  # B's centre in A's frame
    dy = -sa * rx + ca * ry
    dth = byaw - ayaw
    cb, sb = torch.cos(dth), torch.sin(dth)
    gx = torch.abs(cb) * (bhl + eps / 2) + torch.abs(sb) * (bhw + eps / 2)
    gy = torch.abs(sb) * (bhl + eps / 2) + torch.abs(cb) * (bhw + eps / 2)
    xa_max, ya_max = ahl + eps / 2, ahw + eps / 2
    x0 = torch.maximum(-xa_max, dx - gx)
    x1 = torch.minimum(xa_max, dx + gx)
    y0 = torch.maximum(-ya_max, dy - gy)
    y1 = torch.minimum(ya_max, dy + gy)
    hx = torch.clamp(0.5 * (x1 - x0), 0.0, None)
    hy = torch.clamp(0.5 * (y1 - y0), 0.0, None)
    g, w = np.polynomial.legendre.leggauss(nodes)
    g, w = torch.as_tensor(g), torch.as_tensor(w)
    px = (0.5 * (x0 + x1))[:, None, None] + hx[:, None, None] * g[None, :, None]
    py = (0.5 * (y0 + y1))[:, None, None] + hy[:, None, None] * g[None, None, :]
    phi_a = _soft_step(ahl[:, None, None] - torch.abs(px), eps) * _soft_step(
        ahw[:, None, None] - torch.abs(py), eps
    )
    qx, qy = px - dx[:, None, None], py - dy[:, None, None]
    ux = cb[:, None, None] * qx + sb[:, None, None] * qy
    uy = -sb[:, None, None] * qx + cb[:, None, None] * qy
    phi_b = _soft_step(bhl[:, None, None] - torch.abs(ux), eps) * _soft_step(
        bhw[:, None, None] - torch.abs(uy), eps
    )
    ww = w[:, None] * w[None, :]
    return hx * hy * torch.einsum("qij,ij->q", phi_a * phi_b, ww)


def smooth_grads(
    rows: ProcedureRows, lanes: LaneTable | None, config: SffConfig, ia: np.ndarray,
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
