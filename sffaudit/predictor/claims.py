"""Claimed sets from the learned predictor.

`predict_trajectories` rolls every predicted mode's accelerations out from the current state
(world positions and headings over the horizon). `predictor_claims` puts those rollouts on
SFF's absolute slice grid in the shape of `sffaudit.sff.claims.Claims`, one row per (actor,
mode): the actor's claimed set is the union of its mode rows' footprints (box plus the SFF
margin). Consumers aggregate a pair's potential over the mode rows of two different actors
(`ModeClaims.actor_row` tells whose a row is; rows of one actor never form a pair).
After the predicted horizon the last pose is held as long as SFF's tail claims a stopped actor.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import torch

from sffaudit.log.roadmap import RoadMap
from sffaudit.log.types import ActorStates
from sffaudit.predictor.features import KindTable, state_features
from sffaudit.predictor.model import ClaimPredictor, headings, rollout
from sffaudit.predictor.raster import (
    RasterConfig,
    StaticLayers,
    build_static_layers,
    rasterize_states,
)
from sffaudit.sff.claims import Claims, first_slice, n_slices
from sffaudit.sff.config import SffConfig
from sffaudit.sff.procedure import build_rows

STOPPED_MPS = 0.2


def predict_trajectories(
    model: ClaimPredictor,
    raster: RasterConfig | StaticLayers,
    states: ActorStates,
    road_map: RoadMap,
    lights: np.ndarray | None = None,
    light_ids: np.ndarray | None = None,
    kinds: KindTable | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Every actor's predicted modes at this instant.

    raster: the checkpoint's RasterConfig, or StaticLayers built from it once (faster when
    called every step); lights (G,) states of signal groups light_ids (G,). Returns modes
    (N, M, H, 3) world x, y [m], yaw [rad] at t = (i + 1) * label_dt_s after now, and mode
    probabilities (N, M).
    """
    static = raster if isinstance(raster, StaticLayers) else build_static_layers(road_map, raster)
    cfg = model.config
    n = states.n
    if n == 0:
        return np.zeros((0, cfg.n_modes, cfg.horizon, 3)), np.zeros((0, cfg.n_modes))
    crops = rasterize_states(static, states, lights=lights, light_ids=light_ids)
    feats = state_features(
        states.kind, states.speed, states.accel, states.steer, states.length, states.width,
        states.lane, states.flags, road_map, kinds or KindTable.from_specs(None),
    )
    with torch.no_grad():
        accel, logits = model(torch.from_numpy(crops), torch.from_numpy(feats))
        speed = torch.from_numpy(states.speed.astype(np.float32))[:, None].expand(-1, cfg.n_modes)
        local = rollout(accel, speed, cfg.label_dt_s)  # (N, M, H, 2) vehicle frame
        dyaw = headings(local)
        probs = torch.softmax(logits, dim=1).numpy().astype(np.float64)
    lx, ly = local.numpy().astype(np.float64)[..., 0], local.numpy().astype(np.float64)[..., 1]
    c, s = np.cos(states.yaw)[:, None, None], np.sin(states.yaw)[:, None, None]
    wx = states.x[:, None, None] + c * lx - s * ly
    wy = states.y[:, None, None] + s * lx + c * ly
    wyaw = states.yaw[:, None, None] + dyaw.numpy().astype(np.float64)
    return np.stack([wx, wy, wyaw], axis=-1), probs


@dataclass(frozen=True, eq=False)
class ModeClaims:
    """Predicted claims: `claims` has R = N * M rows ordered actor-major; actor_row (R,) the
    row of `states` each belongs to, mode (R,), prob (R,) the mode's probability."""

    claims: Claims
    actor_row: np.ndarray
    mode: np.ndarray
    prob: np.ndarray


def _stop_time(traj: np.ndarray, speed0: np.ndarray, dt: float) -> np.ndarray:
    """(R,) time after now [s] from which a rollout (R, H, 3) stays below STOPPED_MPS."""
    prev = np.concatenate([np.zeros_like(traj[:, :1, :2]), traj[:, :-1, :2]], axis=1)
    step_speed = np.linalg.norm(traj[:, :, :2] - prev, axis=-1) / dt  # (R, H)
    moving = np.concatenate([(speed0 > STOPPED_MPS)[:, None], step_speed > STOPPED_MPS], axis=1)
    h = traj.shape[1]
    last_moving = np.where(moving.any(1), h - np.argmax(moving[:, ::-1], axis=1), 0)
    return np.minimum(last_moving, h) * dt


def predictor_claims(
    model: ClaimPredictor,
    raster: RasterConfig | StaticLayers,
    states: ActorStates,
    road_map: RoadMap,
    config: SffConfig,
    *,
    t0_s: float,
    lights: np.ndarray | None = None,
    light_ids: np.ndarray | None = None,
    kinds: KindTable | None = None,
) -> ModeClaims:
    """Claims of every actor from the predictor's modes, on SFF's slice grid from t0_s [s]."""
    modes, probs = predict_trajectories(model, raster, states, road_map, lights, light_ids, kinds)
    n, m, h, _ = modes.shape
    dt_lab = model.config.label_dt_s
    actor_row = np.repeat(np.arange(n), m)
    mode = np.tile(np.arange(m), n)
    rows_states = states.take(actor_row)
    kinds = kinds or KindTable.from_specs(None)
    rows = build_rows(
        x=rows_states.x, y=rows_states.y, yaw=rows_states.yaw, v=rows_states.speed,
        a=rows_states.accel, length_m=rows_states.length, width_m=rows_states.width,
        lane=rows_states.lane, t0_s=np.full(n * m, float(t0_s)),
        reaction_s=np.zeros(n * m), brake_mps2=kinds.brake_for(rows_states.kind),
        margin_m=config.margin_m, along_lane=False, lanes=None, blend_m=config.blend_m,
    )
    # rollout with the current pose first: (R, H + 1, 3)
    now = np.stack([rows_states.x, rows_states.y, rows_states.yaw], axis=-1)[:, None]
    traj = np.concatenate([now, modes.reshape(n * m, h, 3)], axis=1)
    stop_after = _stop_time(traj[:, 1:] - now * [1, 1, 0], rows_states.speed, dt_lab)
    stop_t = t0_s + stop_after
    dt = config.dt_claim_s
    k0 = int(first_slice(t0_s, dt))
    own_end = np.minimum(stop_t + config.tail_s, t0_s + config.max_horizon_s)
    k_count = max(int(n_slices(own_end.max(initial=t0_s), k0, dt)), 1)
    t_s = (k0 + np.arange(k_count)) * dt
    tau = np.clip((t_s - t0_s) / dt_lab, 0.0, h)  # fractional rollout index, held at the end
    i0 = np.minimum(np.floor(tau).astype(np.int64), h - 1)
    f = (tau - i0)[None, :]
    yaw_u = np.unwrap(traj[:, :, 2], axis=1)
    cx = traj[:, i0, 0] * (1 - f) + traj[:, i0 + 1, 0] * f
    cy = traj[:, i0, 1] * (1 - f) + traj[:, i0 + 1, 1] * f
    cyaw = yaw_u[:, i0] * (1 - f) + yaw_u[:, i0 + 1] * f
    hd = rows.half_diag_m
    reach = np.max(np.hypot(cx - now[:, 0, 0:1], cy - now[:, 0, 1:2]), axis=1) + hd
    rows = dataclasses.replace(rows, stop_t_s=stop_t, reach_m=reach)
    k_own = np.minimum(n_slices(own_end, k0, dt), k_count)
    live = np.arange(k_count)[None, :] < np.maximum(k_own, 1)[:, None]
    hdc = hd[:, None]
    aabb = np.stack(
        [
            np.where(live, cx - hdc, np.inf).min(1), np.where(live, cy - hdc, np.inf).min(1),
            np.where(live, cx + hdc, -np.inf).max(1), np.where(live, cy + hdc, -np.inf).max(1),
        ],
        axis=1,
    )
    claims = Claims(
        t_s=t_s, center=np.stack([cx, cy], -1), yaw=cyaw, half_len=rows.half_len,
        half_wid=rows.half_wid, stop_t_s=stop_t, end_t_s=own_end, reach_m=reach, aabb=aabb,
        ids=rows_states.id, rows=rows, k0=k0, t0_s=float(t0_s), config=config, lanes=None,
    )
    return ModeClaims(claims=claims, actor_row=actor_row, mode=mode, prob=probs.reshape(-1))
