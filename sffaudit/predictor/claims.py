"""Claimed sets from the learned predictor.

`predict_trajectories` rolls every predicted mode's accelerations out from the current state
(world positions and headings over the horizon). `predictor_claims` puts those rollouts on
SFF's absolute slice grid in the shape of `sffaudit.sff.claims.Claims`, one row per (actor,
mode): the actor's claimed set is the union of its mode rows' footprints (box plus the SFF
margin). Consumers aggregate a pair's potential over the mode rows of two different actors
(`ModeClaims.actor_row` tells whose a row is; rows of one actor never form a pair).
After the predicted horizon the last pose is held as long as SFF's tail claims a stopped actor.
`predictor_rho_for_accels` / `learned_rows_rho`: the ego's potential against the calibrated
claims (`envelope`) of its neighbours, one numba call (`kernel.learned_rho_rows`); the policy's
per-step source with its prediction cache is `sffaudit.predictor.online.PredictorClaims`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import torch

from sffaudit.log.roadmap import RoadMap
from sffaudit.log.types import ActorStates, LightState
from sffaudit.predictor.envelope import DEFAULT_Q_MPS, mode_progress
from sffaudit.predictor.features import KindTable, state_features
from sffaudit.predictor.kernel import EnvelopeInputs, LearnedRows, learned_rho_rows
from sffaudit.predictor.model import ClaimPredictor, headings, rollout
from sffaudit.predictor.modes import infer, stopped_after_s
from sffaudit.predictor.raster import RasterConfig, StaticLayers, build_static_layers
from sffaudit.predictor.raster_states import rasterize_states
from sffaudit.sff.claims import Claims, first_slice, n_slices
from sffaudit.sff.config import SffConfig
from sffaudit.sff.fast import state_columns
from sffaudit.sff.kernels.claims import lane_args, route_lanes
from sffaudit.sff.kernels.ego_rho import slice_grid
from sffaudit.sff.lanes import LaneTable
from sffaudit.sff.procedure import build_rows, frame_lanes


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
    """(R,) time after now [s] from which a rollout (R, H, 3) stays below MOVING_MPS."""
    prev = np.concatenate([np.zeros_like(traj[:, :1, :2]), traj[:, :-1, :2]], axis=1)
    step_speed = np.linalg.norm(traj[:, :, :2] - prev, axis=-1) / dt  # (R, H)
    return stopped_after_s(speed0, step_speed, dt)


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
        margin_m=config.margin_m, along_lane=False, lanes=None,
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
        sampled=True,
    )
    return ModeClaims(claims=claims, actor_row=actor_row, mode=mode, prob=probs.reshape(-1))


def predictor_rho_for_accels(
    states: ActorStates, lanes: LaneTable | None, config: SffConfig, *, ego_row: int,
    accels_mps2: np.ndarray, brake_mps2: np.ndarray, t0_s: float,
    reaction_s: np.ndarray | float | None = None, ego_path: np.ndarray | None = None,
    model: ClaimPredictor, static: StaticLayers, road_map: RoadMap,
    kinds: KindTable | None = None, lights: np.ndarray | None = None,
    light_ids: np.ndarray | None = None, q_mps: float = DEFAULT_Q_MPS,
    predicted: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """`sffaudit.sff.ego_rho_for_accels` with the OTHER actors' claims from the predictor.

    rho (C, N) [m^2 s] between the ego's braking procedure holding candidate acceleration
    accels_mps2[c] during its reaction time (along `lanes` and `ego_path` for brake-along-lane,
    as in `ego_rho_for_accels`) and each other actor's calibrated claim within prune_radius_m
    (`sffaudit.predictor.envelope`: the likely modes' progress widened by q_mps [m/s] per
    second, its low edge no further back than the actor's max-brake stop, capped at the car
    ahead and at red stop lines, braking to a stop at the actor's brake_mps2 after the
    horizon, along its lane), the largest over the actor's claim rows.
    0 for the ego's column and actors out of reach. brake_mps2 (N,) [m/s^2]; reaction_s (N,)
    or scalar [s] (the ego's is read); static: the checkpoint's `StaticLayers` of `road_map`;
    kinds: per-kind table (wheelbases feed the yaw-rate feature); lights (G,) states of
    light_ids (G,); predicted: (progress (N, M, H) [m], prob (N, M)) if already inferred
    (rows of `states`; only the nearby ones are read), else one raster + CNN pass over the
    nearby actors."""
    acc = np.ascontiguousarray(accels_mps2, dtype=np.float64).reshape(-1)
    n = states.n
    out = np.zeros((acc.shape[0], n))
    near = nearby(states, ego_row, np.arange(n), config.prune_radius_m)
    if near.shape[0] == 0 or acc.shape[0] == 0:
        return out
    kinds = kinds or KindTable.from_specs(None)
    if predicted is None:
        progress, prob = predict_progress(model, static, road_map, kinds, states, near, lights,
                                          light_ids)
    else:
        progress, prob = predicted[0][near], predicted[1][near]
    react = np.broadcast_to(np.asarray(config.reaction_s if reaction_s is None else reaction_s,
                                       dtype=np.float64), (n,))
    brake = np.broadcast_to(np.asarray(brake_mps2, dtype=np.float64), (n,))
    stops = (road_map.stop_lane.astype(np.int64), road_map.stop_s.astype(np.float64),
             stop_light_states(road_map, lights, light_ids))
    env = envelope_inputs(states, near, progress, prob, kinds, float(q_mps),
                          model.config.label_dt_s, stops)
    out[:, near] = learned_rows_rho(states, near, ego_row, lanes, config, brake,
                                    float(react[ego_row]), ego_path, env, acc, float(t0_s))
    return out


def predict_progress(model: ClaimPredictor, static: StaticLayers, road_map: RoadMap,
                     kinds: KindTable, states: ActorStates, rows: np.ndarray,
                     lights: np.ndarray | None, light_ids: np.ndarray | None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """One raster + CNN pass over the rows (B,) of `states`: the predicted modes' progress
    (B, M, H) [m] at t = (i + 1) label_dt_s and their probabilities (B, M)."""
    crops = rasterize_states(static, states, rows=rows, lights=lights, light_ids=light_ids)
    feats = state_features(
        states.kind[rows], states.speed[rows], states.accel[rows], states.steer[rows],
        states.length[rows], states.width[rows], states.lane[rows], states.flags[rows],
        road_map, kinds,
    )
    accel, prob = infer(model, crops, feats)
    return mode_progress(accel, states.speed[rows], model.config.label_dt_s), prob


def envelope_inputs(states: ActorStates, near: np.ndarray, progress: np.ndarray,
                    prob: np.ndarray, kinds: KindTable, q_mps: float, label_dt_s: float,
                    stops: tuple[np.ndarray, np.ndarray, np.ndarray]) -> EnvelopeInputs:
    """The `EnvelopeInputs` of the rows `near` (K,) of `states` from their predictions
    (progress (K, M, H) [m], prob (K, M)); stops: the map's stop lanes, arc lengths [m] and
    the LightState of their signals now (`stop_light_states`)."""
    return EnvelopeInputs(
        np.ascontiguousarray(progress, dtype=np.float64),
        np.ascontiguousarray(prob, dtype=np.float64),
        states.length[near].astype(np.float64),
        np.ascontiguousarray(kinds.brake_for(states.kind[near]), dtype=np.float64),
        float(q_mps), float(label_dt_s), *stops,
    )


def nearby(states: ActorStates, ego_row: int, rows: np.ndarray, radius_m: float) -> np.ndarray:
    """Positions (K,) in `rows` (R,) of the rows other than ego_row within radius_m [m] of
    the ego."""
    dx, dy = states.x[rows] - states.x[ego_row], states.y[rows] - states.y[ego_row]
    return np.flatnonzero((dx * dx + dy * dy <= radius_m**2) & (rows != ego_row))


def learned_rows_rho(states: ActorStates, near: np.ndarray, ego_row: int,
                     lanes: LaneTable | None, config: SffConfig, brake: np.ndarray,
                     ego_reaction_s: float, ego_path: np.ndarray | None,
                     env: EnvelopeInputs, accels: np.ndarray, t0_s: float) -> np.ndarray:
    """rho (C, K) [m^2 s] of the ego (row ego_row of `states`) against the claims `env` of
    the K rows `near`: `kernel.learned_rho_rows` on the state columns, the ego braking along
    its lane (`ego_path`, brake-along-lane) with reaction ego_reaction_s [s]; brake (N,)
    [m/s^2] every row's procedure brake. Rows off the lane table are projected first
    (`procedure.frame_lanes`, as `build_rows` does; rare)."""
    sel = np.append(near, ego_row)
    lane = states.lane[sel].astype(np.int64)
    ego_along = config.procedure == "brake-along-lane" and lanes is not None
    n_path = 1 if lanes is None else lanes.chain.shape[1]
    route = np.full(n_path, -1, dtype=np.int64)
    if lanes is not None:
        framed = frame_lanes(lanes, lane, states.x[sel], states.y[sel], states.yaw[sel])
        framed[-1] = framed[-1] if ego_along else lane[-1]  # the ego's, only braking along
        lane = framed
        if ego_path is not None and ego_along and lane[-1] >= 0:
            route = route_lanes(np.asarray(ego_path, np.int64), int(lane[-1]), lanes.chain)
    rows = LearnedRows(sel.astype(np.int64), lane, np.ascontiguousarray(brake[sel]),
                       float(ego_reaction_s), ego_along, route,
                       ego_path is not None and ego_along)
    return learned_rho_rows(rows, state_columns(states), lane_args(lanes), env, accels,
                            float(t0_s), slice_grid(config))


def stop_light_states(road_map: RoadMap, lights: np.ndarray | None,
                      light_ids: np.ndarray | None) -> np.ndarray:
    """(S,) LightState of each stop line's signal group (OFF when unsignalised or unknown)."""
    sig = road_map.stop_signal.astype(np.int64)
    out = np.full(sig.shape[0], int(LightState.OFF), dtype=np.int64)
    if lights is None or light_ids is None or sig.shape[0] == 0 or len(light_ids) == 0:
        return out
    ids = np.asarray(light_ids, dtype=np.int64)
    table = np.full(max(int(ids.max()), int(sig.max())) + 1, int(LightState.OFF), np.int64)
    table[ids] = np.asarray(lights, dtype=np.int64)
    return np.where(sig >= 0, table[np.maximum(sig, 0)], out)
