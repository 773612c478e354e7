"""Calibrated claims from the predicted modes: where an actor CAN be, on its lane, up to its stop.

The policy's learned claim of an actor is not its most likely future but a region that holds
the actual future with a calibrated probability, conditioned on what constrains the actor:

1. progress envelope: each mode's path length along its rollout, (B, M, H); over the modes
   with probability >= `p_min` (the most likely one always) the lowest and highest progress,
   widened by `q_mps * t` (t the time after now [s]; `q_mps` [m/s], the conformal quantile
   of the progress error measured on recordings, `calibrate_q`), kept non-decreasing; the
   policy's claim also keeps the low edge at or ahead of the actor's own max-brake stop
   (`brake_floor`: no actor stops sooner, so space behind it is not claimed);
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

import math

import numpy as np
from numba import njit

from sffaudit.log.names import MOVING_MPS
from sffaudit.log.types import LightState
from sffaudit.predictor.modes import rollout_np

ENVELOPE_ROWS = 4
LEADER_LAT_M = 1.2
LEADER_YAW_RAD = 0.6
DEFAULT_P_MIN = 0.1
# widening [m/s] when a checkpoint carries no calibration (claims.q_mps of its .json)
DEFAULT_Q_MPS = 0.5
RED_STATE = int(LightState.RED)


def mode_progress(accel: np.ndarray, speed0_mps: np.ndarray, dt_s: float) -> np.ndarray:
    """(B, M, H) path length [m] of each mode's rollout at t = (i + 1) dt_s, non-decreasing.
    accel (B, M, H, 2) [m/s^2] in the actor's frame; speed0_mps (B,)."""
    b, m, h, _ = accel.shape
    xy = rollout_np(accel.reshape(b * m, h, 2).astype(np.float64),
                    np.repeat(np.maximum(speed0_mps, 0.0), m), dt_s)
    step = np.diff(np.concatenate([np.zeros((b * m, 1, 2)), xy], axis=1), axis=1)
    return np.cumsum(np.hypot(step[..., 0], step[..., 1]), axis=1).reshape(b, m, h)


@njit(cache=True)
def envelope(progress: np.ndarray, prob: np.ndarray, q_mps: float, dt_s: float,
             p_min: float = DEFAULT_P_MIN) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) (B, H) [m]: the widened progress interval over the likely modes (module doc,
    step 1). progress (B, M, H) [m]; prob (B, M); q_mps [m/s] widening per second."""
    b, m, h = progress.shape
    lo = np.empty((b, h))
    hi = np.empty((b, h))
    for i in range(b):
        p_max = -np.inf
        for j in range(m):
            p_max = max(p_max, prob[i, j])
        run_lo, run_hi = -np.inf, -np.inf
        for k in range(h):
            top, bottom = -np.inf, np.inf
            for j in range(m):
                if prob[i, j] >= p_min or prob[i, j] == p_max:
                    top = max(top, progress[i, j, k])
                    bottom = min(bottom, progress[i, j, k])
            t = (k + 1.0) * dt_s
            run_hi = max(run_hi, top + q_mps * t)
            run_lo = max(run_lo, max(bottom - q_mps * t, 0.0))
            lo[i, k], hi[i, k] = run_lo, run_hi
    return lo, hi


@njit(cache=True)
def brake_floor(lo: np.ndarray, hi: np.ndarray, speed0_mps: np.ndarray,
                max_brake_mps2: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) (B, H) [m] with the low edge never behind the actor's own max-brake stop: an
    actor at speed0_mps (B,) [m/s] braking its hardest, max_brake_mps2 (B,) [m/s^2], still
    covers min(v t - b t^2 / 2, v^2 / 2b) by t = (i + 1) dt_s, so a claim reaching back
    further claims space the actor cannot be in (module doc, step 1); hi is kept >= lo."""
    b, h = lo.shape
    lo_f = np.empty((b, h))
    hi_f = np.empty((b, h))
    for i in range(b):
        v = max(speed0_mps[i], 0.0)
        br = max(max_brake_mps2[i], 1e-3)
        t_stop = v / br
        for k in range(h):
            t = min((k + 1.0) * dt_s, t_stop)
            lo_f[i, k] = max(lo[i, k], v * t - 0.5 * br * t * t)
            hi_f[i, k] = max(hi[i, k], lo_f[i, k])
    return lo_f, hi_f


@njit(cache=True)
def leader_caps(x: np.ndarray, y: np.ndarray, yaw: np.ndarray, length_m: np.ndarray,
                hi: np.ndarray, leader_ok: np.ndarray) -> np.ndarray:
    """(B, H) [m] the most progress each actor can make without passing its leader's rear
    (inf without a leader). x, y [m], yaw [rad], length_m [m], leader_ok (bool: may lead):
    (B,); hi (B, H) [m] every actor's own high edge. The leader is the actor ahead with the
    smallest gap (the first on ties)."""
    b, h = hi.shape
    out = np.full((b, h), np.inf)
    for i in range(b):
        c, s = math.cos(yaw[i]), math.sin(yaw[i])
        best, lead = np.inf, -1
        for j in range(b):
            if j == i or not leader_ok[j]:
                continue
            dx, dy = x[j] - x[i], y[j] - y[i]
            fwd, lat = c * dx + s * dy, -s * dx + c * dy
            d = yaw[j] - yaw[i]
            dyaw = abs(math.atan2(math.sin(d), math.cos(d)))
            if fwd > 0 and abs(lat) < LEADER_LAT_M and dyaw < LEADER_YAW_RAD:
                gap = fwd - 0.5 * (length_m[i] + length_m[j])
                if gap < best:
                    best, lead = gap, j
        if lead >= 0:
            for k in range(h):
                out[i, k] = max(best, 0.0) + hi[lead, k]
    return out


@njit(cache=True)
def light_caps(lane: np.ndarray, s0_m: np.ndarray, speed_mps: np.ndarray, length_m: np.ndarray,
               brake_mps2: np.ndarray, stop_lane: np.ndarray, stop_s_m: np.ndarray,
               stop_light: np.ndarray) -> np.ndarray:
    """(B,) [m] the most progress of each actor before the stop line of a red signal ahead on
    its lane, if it can still stop there at brake_mps2 (inf otherwise). lane, s0_m (arc
    length on it), speed_mps, length_m, brake_mps2: (B,); stop_lane, stop_s_m, stop_light (S,)
    the stop lines and the LightState of their signal (OFF when unsignalised)."""
    b = lane.shape[0]
    out = np.full(b, np.inf)
    for i in range(b):
        for q in range(stop_lane.shape[0]):
            if lane[i] != stop_lane[q] or stop_light[q] != RED_STATE:
                continue
            dist = stop_s_m[q] - s0_m[i] - 0.5 * length_m[i]
            if dist >= 0.0 and speed_mps[i] ** 2 / (2.0 * brake_mps2[i]) <= dist:
                out[i] = min(out[i], dist)
    return out


@njit(cache=True)
def edge_profiles(lo: np.ndarray, hi: np.ndarray, cap: np.ndarray, speed0_mps: np.ndarray,
                  brake_mps2: np.ndarray, dt_s: float, tau_s: np.ndarray,
                  rows: int = ENVELOPE_ROWS) -> tuple[np.ndarray, np.ndarray]:
    """Progress of the claim rows at elapsed times, with the actor's own stop.

    lo, hi, cap (B, H) [m]; speed0_mps, brake_mps2 (B,); tau_s (K,) [s] elapsed times >= 0.
    Returns sigma (B, rows, K) [m] (row j at lo + j / (rows - 1) (hi - lo), capped, braking
    at brake_mps2 from its last speed after the horizon; a capped edge that would pass its
    cap has stopped there) and stop_after_s (B, rows) [s], the time after now from which the
    row stands still (the end of its last interval faster than MOVING_MPS, or its stop after
    the horizon)."""
    b, h = hi.shape
    n_tau = tau_s.shape[0]
    t_hor = h * dt_s
    sigma = np.empty((b, rows, n_tau))
    stop_after = np.empty((b, rows))
    prof = np.empty(h + 1)
    for i in range(b):
        brake = max(brake_mps2[i], 1e-3)
        clamped = math.isfinite(cap[i, h - 1]) and hi[i, h - 1] > cap[i, h - 1] + 1e-9
        for r in range(rows):
            frac = r / (rows - 1.0) if rows > 1 else 0.0
            prof[0] = 0.0
            last = 0  # the end of the last moving interval (0: none moves)
            for k in range(h):
                hi_c = min(hi[i, k], cap[i, k])
                lo_c = min(lo[i, k], hi_c)
                prof[k + 1] = lo_c + frac * (hi_c - lo_c)
                if (prof[k + 1] - prof[k]) / dt_s > MOVING_MPS:
                    last = k + 1
            v_end = 0.0 if clamped else max((prof[h] - prof[h - 1]) / dt_s, 0.0)
            for q in range(n_tau):
                idx = min(max(tau_s[q] / dt_s, 0.0), float(h))
                i0 = min(int(math.floor(idx)), h - 1)
                f = idx - i0
                inside = prof[i0] * (1.0 - f) + prof[i0 + 1] * f
                tb = min(max(tau_s[q] - t_hor, 0.0), v_end / brake)
                sigma[i, r, q] = inside + v_end * tb - 0.5 * brake * tb * tb
            if v_end > MOVING_MPS:
                stop_after[i, r] = t_hor + v_end / brake
            else:
                stop_after[i, r] = min(last, h) * dt_s
    return sigma, stop_after


@njit(cache=True)
def shift_progress(progress: np.ndarray, elapsed_s: np.ndarray, dt_s: float) -> np.ndarray:
    """Progress profiles (B, M, H) [m] at t = (i + 1) dt_s after an inference, re-based to
    elapsed_s (B,) [s] later: P(elapsed + t) - P(elapsed), linear between the points (P(0) =
    0) and continued at the last interval's speed past the horizon."""
    b, m, h = progress.shape
    out = np.empty((b, m, h))
    p = np.empty(h + 1)
    for i in range(b):
        for j in range(m):
            p[0] = 0.0
            for k in range(h):
                p[k + 1] = progress[i, j, k]
            v_end = (p[h] - p[h - 1]) / dt_s
            base = _progress_at(p, v_end, elapsed_s[i], dt_s)
            for k in range(h):
                out[i, j, k] = _progress_at(p, v_end, (k + 1.0) * dt_s + elapsed_s[i],
                                            dt_s) - base
    return out


@njit(cache=True, inline="always")
def _progress_at(p: np.ndarray, v_end: float, t: float, dt_s: float) -> float:
    """Progress [m] of the profile p (H + 1,) (p[0] = 0 now) at time t [s]: linear between
    the points, continued at v_end [m/s] past the horizon."""
    h = p.shape[0] - 1
    idx = min(max(t / dt_s, 0.0), float(h))
    i0 = min(int(math.floor(idx)), h - 1)
    f = idx - i0
    return p[i0] * (1.0 - f) + p[i0 + 1] * f + v_end * max(t - h * dt_s, 0.0)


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
