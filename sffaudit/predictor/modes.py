"""Predicted modes as claimed-set footprints on SFF's absolute slice grid (numpy, batched).

The shared core of the predictor audit (`sffaudit.audit.predictor_claims`) and the policy's
fast path (`sffaudit.predictor.claims.predictor_rho_for_accels`). A claim row is one (actor,
mode): its predicted accelerations (H, 2) in the actor's frame at "now" are rolled out from
the row's current state (x, y, yaw, v), exactly like `model.rollout` / `model.headings`, so the
same accelerations can be rolled out again from a perturbed state (finite-difference forces).
Footprint poses at the slice times t_k = k * dt_claim_s >= t0 are linear interpolations of the
rollout points, held at the last point after the predicted horizon; the row counts as stopped
from the end of its last moving interval (speed > MOVING_MPS) or from the horizon's end, the
semantics of `claims.predictor_claims`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from sffaudit.log.names import MOVING_MPS
from sffaudit.predictor.model import ClaimPredictor
from sffaudit.sff.claims import end_time, first_slice, n_slices
from sffaudit.sff.config import SffConfig

HEADING_MIN_STEP_M = 0.05
INFER_BATCH = 256


def stopped_after_s(speed0_mps: np.ndarray, step_speed_mps: np.ndarray, dt_s: float) -> np.ndarray:
    """(R,) time after now [s] from which a rollout stays stopped: the end of its last interval
    faster than `MOVING_MPS`, 0 if it never moves. speed0_mps (R,) the speed now; step_speed_mps
    (R, H) the mean speed of each of the H intervals of `dt_s`."""
    moving = np.concatenate([(speed0_mps > MOVING_MPS)[:, None], step_speed_mps > MOVING_MPS],
                            axis=1)
    h = step_speed_mps.shape[1]
    last_moving = np.where(moving.any(1), h - np.argmax(moving[:, ::-1], axis=1), 0)
    return np.minimum(last_moving, h) * dt_s


def rollout_np(accel: np.ndarray, speed0: np.ndarray, dt_s: float) -> np.ndarray:
    """`model.rollout` in float64 numpy: accel (R, H, 2) [m/s^2], speed0 (R,) [m/s] along +x.
    Returns positions (R, H, 2) [m] at t = (i + 1) * dt_s in the frame at t = 0."""
    v0 = np.zeros((speed0.shape[0], 1, 2))
    v0[:, 0, 0] = speed0
    v = v0 + dt_s * np.cumsum(accel, axis=1)
    v_prev = np.concatenate([v0, v[:, :-1]], axis=1)
    return np.cumsum(0.5 * dt_s * (v_prev + v), axis=1)


def headings_np(xy: np.ndarray, min_step_m: float = HEADING_MIN_STEP_M) -> np.ndarray:
    """`model.headings` in numpy: (R, H) [rad] along paths (R, H, 2) from the origin facing +x,
    holding the last heading where a step moves less than `min_step_m`."""
    prev = np.concatenate([np.zeros_like(xy[:, :1]), xy[:, :-1]], axis=1)
    d = xy - prev
    moving = np.hypot(d[..., 0], d[..., 1]) > min_step_m
    raw = np.arctan2(d[..., 1], d[..., 0])
    h = raw.shape[1]
    last = np.maximum.accumulate(np.where(moving, np.arange(1, h + 1)[None, :], 0), axis=1)
    padded = np.concatenate([np.zeros_like(raw[:, :1]), raw], axis=1)
    return np.take_along_axis(padded, last, axis=1)


@dataclass(frozen=True)
class ModeSlices:
    """R claim rows on per-row slice grids t = (k0 + j) * dt_claim_s, j < K.

    cx, cy, cyaw (R, K) footprint poses [m, rad]; stop_t_s (R,) absolute standstill time [s];
    end_t_s (R,) own last claimed instant [s]; reach_m (R,) radius around the current centre
    holding every footprint [m]; aabb (R, 4) xmin, ymin, xmax, ymax over the own slices [m];
    k0 (R,) index of each row's first slice."""

    cx: np.ndarray
    cy: np.ndarray
    cyaw: np.ndarray
    stop_t_s: np.ndarray
    end_t_s: np.ndarray
    reach_m: np.ndarray
    aabb: np.ndarray
    k0: np.ndarray


def own_slice_count(config: SffConfig, horizon: int, label_dt_s: float) -> int:
    """Slices that hold every predictor-only pair: horizon plus tail, plus the partial slice."""
    span = min(horizon * label_dt_s + config.tail_s, config.max_horizon_s)
    return int(np.floor(span / config.dt_claim_s + 1e-9)) + 2


def mode_slices(
    x: np.ndarray, y: np.ndarray, yaw: np.ndarray, v: np.ndarray, accel: np.ndarray,
    t0_s: np.ndarray, half_diag_m: np.ndarray, label_dt_s: float, config: SffConfig,
    k_count: int,
) -> ModeSlices:
    """Footprint poses of R claim rows. x, y [m], yaw [rad], v [m/s], t0_s [s], half_diag_m
    [m] (of the margin-expanded box): (R,); accel (R, H, 2) [m/s^2] in each row's frame."""
    r, h, _ = accel.shape
    v = np.maximum(v, 0.0)
    local = rollout_np(accel.astype(np.float64), v, label_dt_s)  # (R, H, 2)
    dyaw = headings_np(local)
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    px = np.concatenate([np.zeros((r, 1)), local[..., 0]], axis=1)  # (R, H + 1) incl. now
    py = np.concatenate([np.zeros((r, 1)), local[..., 1]], axis=1)
    pyaw = np.concatenate([np.zeros((r, 1)), np.unwrap(dyaw, axis=1)], axis=1)
    # stopped from the end of the last moving interval (or from now if never moving)
    step_speed = np.hypot(np.diff(px, axis=1), np.diff(py, axis=1)) / label_dt_s  # (R, H)
    stop_t = t0_s + stopped_after_s(v, step_speed, label_dt_s)
    dt = config.dt_claim_s
    k0 = first_slice(t0_s, dt)
    tau = np.clip(((k0[:, None] + np.arange(k_count)[None, :]) * dt - t0_s[:, None])
                  / label_dt_s, 0.0, h)
    i0 = np.minimum(np.floor(tau).astype(np.int64), h - 1)
    f = tau - i0
    take = np.take_along_axis
    lx = take(px, i0, 1) * (1 - f) + take(px, i0 + 1, 1) * f
    ly = take(py, i0, 1) * (1 - f) + take(py, i0 + 1, 1) * f
    cyaw = yaw[:, None] + take(pyaw, i0, 1) * (1 - f) + take(pyaw, i0 + 1, 1) * f
    cx = x[:, None] + c * lx - s * ly
    cy = y[:, None] + s * lx + c * ly
    end_t = np.minimum(stop_t + config.tail_s, t0_s + config.max_horizon_s)
    reach = np.max(np.hypot(lx, ly), axis=1) + half_diag_m
    k_own = np.minimum(n_slices(end_t, k0, dt), k_count)
    live = np.arange(k_count)[None, :] < np.maximum(k_own, 1)[:, None]
    hd = half_diag_m[:, None]
    aabb = np.stack(
        [np.where(live, cx - hd, np.inf).min(1), np.where(live, cy - hd, np.inf).min(1),
         np.where(live, cx + hd, -np.inf).max(1), np.where(live, cy + hd, -np.inf).max(1)],
        axis=1,
    )
    return ModeSlices(cx=cx, cy=cy, cyaw=cyaw, stop_t_s=stop_t, end_t_s=end_t, reach_m=reach,
                      aabb=aabb, k0=k0)


def pair_common_slices(stop_a: np.ndarray, stop_b: np.ndarray, t0_s: np.ndarray,
                       config: SffConfig) -> np.ndarray:
    """(P,) slices two rows of one instant have in common (both stopped plus the tail)."""
    end = end_time(stop_a, stop_b, t0_s, config)
    return n_slices(end, first_slice(t0_s, config.dt_claim_s), config.dt_claim_s)


def aabb_overlap(box: np.ndarray, ia: np.ndarray, ib: np.ndarray) -> np.ndarray:
    """(P,) whether the AABBs (R, 4) of rows ia and ib overlap."""
    return ((box[ia, 0] <= box[ib, 2]) & (box[ib, 0] <= box[ia, 2])
            & (box[ia, 1] <= box[ib, 3]) & (box[ib, 1] <= box[ia, 3]))


def infer(model: ClaimPredictor, crops: np.ndarray, feats: np.ndarray,
          batch: int = INFER_BATCH, threads: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The model on (B, C, P, P) crops and (B, F) features in batches: accel (B, M, H, 2)
    float32 [m/s^2] and mode probabilities (B, M) float64. Runs on `threads` torch threads
    (restored afterwards): one thread was 3-5x faster than two on a shared 2-core machine."""
    cfg = model.config
    acc = np.zeros((crops.shape[0], cfg.n_modes, cfg.horizon, 2), dtype=np.float32)
    prob = np.zeros((crops.shape[0], cfg.n_modes))
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        with torch.inference_mode():
            for a in range(0, crops.shape[0], batch):
                out_a, logits = model(torch.from_numpy(crops[a : a + batch]),
                                      torch.from_numpy(feats[a : a + batch]))
                acc[a : a + batch] = out_a.numpy()
                prob[a : a + batch] = torch.softmax(logits.double(), dim=1).numpy()
    finally:
        torch.set_num_threads(before)
    return acc, prob
