"""Calibrated claims from the predicted modes: where an actor CAN be, on its lane, up to its stop.

The policy's learned claim of an actor is not its most likely future but a region that holds
the actual future with a calibrated probability, conditioned on what constrains the actor:

1. progress envelope: each mode's path length along its rollout, (B, M, H); over the modes
   with probability >= `p_min` (the most likely one always) the lowest and highest progress,
   widened by `q_mps * t` (t the time after now [s]; `q_mps` [m/s], the conformal quantile
   of the progress error measured on recordings, `calibrate_q`), kept non-decreasing;
2. the car ahead: an actor cannot pass the rear of the actor ahead of it in its lane
   (`leader_caps`: ahead, within `LEADER_LAT_M` laterally, heading within `LEADER_YAW_RAD`);
   the leader's own widened envelope bounds where that rear can be, so a car braking in a
   queue claims no space beyond its leader. The ego is never a leader (its future is the
   decision being made);
3. lights: an actor before the stop line of a red signal on its lane that can still stop
   there at its procedure brake claims nothing past the line (`light_caps`);
4. the actor's own stop: after the predicted horizon every envelope edge brakes from its last
   speed at the actor's procedure brake, so each claim ends in a standstill;
5. lanes: the footprints follow the actor's lane path (the geometry of brake-along-lane,
   `procedure.path_poses`), not the rollout's lateral drift.

The claim of one actor is `ENVELOPE_ROWS` rows spread evenly between the low and high edge,
so the union of their footprints covers the whole interval whenever it spans less than the
rows' box lengths (4 rows of a 4.5 m car with 0.6 m margins: up to 17 m).
"""

from __future__ import annotations

import numpy as np

from sffaudit.log.names import MOVING_MPS
from sffaudit.log.types import LightState
from sffaudit.predictor.modes import rollout_np

ENVELOPE_ROWS = 4
LEADER_LAT_M = 1.2
LEADER_YAW_RAD = 0.6
DEFAULT_P_MIN = 0.1
# widening [m/s] when a checkpoint carries no calibration (claims.q_mps of its .json)
DEFAULT_Q_MPS = 0.5


def mode_progress(accel: np.ndarray, speed0_mps: np.ndarray, dt_s: float) -> np.ndarray:
    """(B, M, H) path length [m] of each mode's rollout at t = (i + 1) dt_s, non-decreasing.
    accel (B, M, H, 2) [m/s^2] in the actor's frame; speed0_mps (B,)."""
    b, m, h, _ = accel.shape
    xy = rollout_np(accel.reshape(b * m, h, 2).astype(np.float64),
                    np.repeat(np.maximum(speed0_mps, 0.0), m), dt_s)
    step = np.diff(np.concatenate([np.zeros((b * m, 1, 2)), xy], axis=1), axis=1)
    return np.cumsum(np.hypot(step[..., 0], step[..., 1]), axis=1).reshape(b, m, h)


def envelope(progress: np.ndarray, prob: np.ndarray, q_mps: float, dt_s: float,
             p_min: float = DEFAULT_P_MIN) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) (B, H) [m]: the widened progress interval over the likely modes (module doc,
    step 1). progress (B, M, H) [m]; prob (B, M); q_mps [m/s] widening per second."""
    keep = (prob >= p_min) | (prob == prob.max(axis=1, keepdims=True))
    t = (np.arange(progress.shape[2]) + 1.0) * dt_s
    hi = np.where(keep[..., None], progress, -np.inf).max(axis=1) + q_mps * t
    lo = np.maximum(np.where(keep[..., None], progress, np.inf).min(axis=1) - q_mps * t, 0.0)
    return np.maximum.accumulate(lo, axis=1), np.maximum.accumulate(hi, axis=1)


def leader_caps(x: np.ndarray, y: np.ndarray, yaw: np.ndarray, length_m: np.ndarray,
                hi: np.ndarray, leader_ok: np.ndarray) -> np.ndarray:
    """(B, H) [m] the most progress each actor can make without passing its leader's rear
    (inf without a leader). x, y [m], yaw [rad], length_m [m], leader_ok (bool: may lead):
    (B,); hi (B, H) [m] every actor's own high edge."""
    dx, dy = x[None, :] - x[:, None], y[None, :] - y[:, None]  # (i, j): j relative to i
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    fwd, lat = c * dx + s * dy, -s * dx + c * dy
    dyaw = np.abs(np.angle(np.exp(1j * (yaw[None, :] - yaw[:, None]))))
    ahead = (fwd > 0) & (np.abs(lat) < LEADER_LAT_M) & (dyaw < LEADER_YAW_RAD) & leader_ok[None, :]
    np.fill_diagonal(ahead, False)
    gap = np.where(ahead, fwd - 0.5 * (length_m[:, None] + length_m[None, :]), np.inf)
    lead = np.argmin(gap, axis=1)
    has = np.isfinite(gap[np.arange(x.shape[0]), lead])
    cap = np.maximum(gap[np.arange(x.shape[0]), lead], 0.0)[:, None] + hi[lead]
    return np.where(has[:, None], cap, np.inf)


def light_caps(lane: np.ndarray, s0_m: np.ndarray, speed_mps: np.ndarray, length_m: np.ndarray,
               brake_mps2: np.ndarray, stop_lane: np.ndarray, stop_s_m: np.ndarray,
               stop_light: np.ndarray) -> np.ndarray:
    """(B,) [m] the most progress of each actor before the stop line of a red signal ahead on
    its lane, if it can still stop there at brake_mps2 (inf otherwise). lane, s0_m (arc
    length on it), speed_mps, length_m, brake_mps2: (B,); stop_lane, stop_s_m, stop_light (S,)
    the stop lines and the LightState of their signal (OFF when unsignalised)."""
    red = stop_light == int(LightState.RED)
    dist = stop_s_m[None, :] - s0_m[:, None] - 0.5 * length_m[:, None]  # (B, S)
    hit = (lane[:, None] == stop_lane[None, :]) & red[None, :] & (dist >= 0.0)
    can_stop = speed_mps[:, None] ** 2 / (2.0 * brake_mps2[:, None]) <= dist
    return np.where(hit & can_stop, dist, np.inf).min(axis=1, initial=np.inf)


def edge_profiles(lo: np.ndarray, hi: np.ndarray, cap: np.ndarray, speed0_mps: np.ndarray,
                  brake_mps2: np.ndarray, dt_s: float, tau_s: np.ndarray,
                  rows: int = ENVELOPE_ROWS) -> tuple[np.ndarray, np.ndarray]:
    """Progress of the claim rows at elapsed times, with the actor's own stop.

    lo, hi, cap (B, H) [m]; speed0_mps, brake_mps2 (B,); tau_s (K,) [s] elapsed times >= 0.
    Returns sigma (B, rows, K) [m] (row j at lo + j / (rows - 1) (hi - lo), capped, braking
    at brake_mps2 from its last speed after the horizon) and stop_after_s (B, rows) [s], the
    time after now from which the row stands still."""
    b, h = hi.shape
    hi_c = np.minimum(hi, cap)
    lo_c = np.minimum(lo, hi_c)
    frac = np.linspace(0.0, 1.0, rows)[None, :, None]
    prof = lo_c[:, None, :] + frac * (hi_c - lo_c)[:, None, :]  # (B, rows, H)
    prof = np.concatenate([np.zeros((b, rows, 1)), prof], axis=2)  # t = 0 .. H dt
    v_end = np.maximum((prof[..., -1] - prof[..., -2]) / dt_s, 0.0)  # (B, rows)
    brake = np.maximum(brake_mps2, 1e-3)[:, None]
    # a capped edge is clamped where it would pass the cap: it has stopped there
    v_end = np.where(np.isfinite(cap[:, -1])[:, None]
                     & (hi[:, None, -1] > cap[:, None, -1] + 1e-9), 0.0, v_end)
    t_hor = h * dt_s
    tau = np.asarray(tau_s, dtype=np.float64)
    idx = np.clip(tau / dt_s, 0.0, h)
    i0 = np.minimum(np.floor(idx).astype(np.int64), h - 1)
    f = idx - i0
    inside = prof[..., i0] * (1.0 - f) + prof[..., i0 + 1] * f  # (B, rows, K)
    after = np.clip(tau - t_hor, 0.0, None)[None, None, :]
    tb = np.minimum(after, (v_end / brake)[..., None])
    sigma = inside + v_end[..., None] * tb - 0.5 * brake[..., None] * tb**2
    step_speed = np.diff(prof, axis=2) / dt_s  # (B, rows, H)
    moving = np.concatenate([(speed0_mps > MOVING_MPS)[:, None, None].repeat(rows, 1),
                             step_speed > MOVING_MPS], axis=2)
    last = np.where(moving.any(2), h - np.argmax(moving[..., ::-1], axis=2), 0)
    stop_after = np.where(v_end > MOVING_MPS, t_hor + v_end / brake, np.minimum(last, h) * dt_s)
    return sigma, stop_after


def calibrate_q(progress: np.ndarray, prob: np.ndarray, actual: np.ndarray, dt_s: float,
                level: float = 0.95, p_min: float = DEFAULT_P_MIN) -> float:
    """The smallest widening q [m/s] under which the actual progress (S, H) [m] stays inside
    `envelope(progress, prob, q)` at every step for a `level` share of the S samples (split
    conformal: the level-quantile of each sample's worst excess divided by its time)."""
    lo, hi = envelope(progress, prob, 0.0, dt_s, p_min)
    t = (np.arange(progress.shape[2]) + 1.0) * dt_s
    excess = np.maximum(actual - hi, lo - actual) / t  # (S, H) [m/s]
    score = np.maximum(excess.max(axis=1), 0.0)
    if score.shape[0] == 0:
        return 0.0
    k = min(int(np.ceil(level * (score.shape[0] + 1))) - 1, score.shape[0] - 1)
    return float(np.sort(score)[k])


def coverage(progress: np.ndarray, prob: np.ndarray, actual: np.ndarray, q_mps: float,
             dt_s: float, p_min: float = DEFAULT_P_MIN) -> np.ndarray:
    """(S,) bool: the actual progress (S, H) [m] stays inside the widened envelope throughout."""
    lo, hi = envelope(progress, prob, q_mps, dt_s, p_min)
    return np.all((actual >= lo - 1e-9) & (actual <= hi + 1e-9), axis=1)
