"""Kinematic bicycle model referenced at the box centre, vectorised over actors.

Slip angle beta = atan(lr / L * tan(steer)) with lr = L / 2 (L the wheelbase); the centre moves
along yaw + beta and yaw turns at v * sin(beta) / lr. Controls are clipped to each actor's
limits and speed stays >= 0 (a brake command never reverses). Position and heading use the
mean of the old and new speed.
"""

from __future__ import annotations

import math

import numpy as np

from simulator.kernels import helper


def bicycle_step(
    x: np.ndarray,
    y: np.ndarray,
    yaw: np.ndarray,
    speed: np.ndarray,
    accel_cmd: np.ndarray,
    steer_cmd: np.ndarray,
    wheelbase_m: np.ndarray,
    max_accel_mps2: np.ndarray,
    max_brake_mps2: np.ndarray,
    max_steer_rad: np.ndarray,
    dt_s: float,
) -> tuple[np.ndarray, ...]:
    """Advance every actor by dt_s. All arrays (N,); returns new (x, y, yaw, speed, accel,
    steer): accel is the realised acceleration (speed change / dt) [m/s^2], steer the clipped
    front-wheel angle [rad]. Inputs are not modified."""
    out = [np.array(a, dtype=np.float64, copy=True) for a in (x, y, yaw, speed)]
    acc = np.zeros_like(out[0])
    st = np.zeros_like(out[0])
    bicycle_step_inplace(
        *out,
        acc,
        st,
        np.asarray(accel_cmd, np.float64),
        np.asarray(steer_cmd, np.float64),
        np.asarray(wheelbase_m, np.float64),
        np.asarray(max_accel_mps2, np.float64),
        np.asarray(max_brake_mps2, np.float64),
        np.asarray(max_steer_rad, np.float64),
        float(dt_s),
    )
    return (*out, acc, st)


@helper
def bicycle_step_inplace(x, y, yaw, v, accel, steer, a_cmd, st_cmd, wb, amax, bmax, smax, dt):
    """In-place version of `bicycle_step` (writes x, y, yaw, v, accel, steer)."""
    for i in range(x.shape[0]):
        a = min(max(a_cmd[i], -bmax[i]), amax[i])
        if not math.isfinite(a):
            a = -bmax[i]
        st = min(max(st_cmd[i], -smax[i]), smax[i])
        if not math.isfinite(st):
            st = 0.0
        v_new = max(v[i] + a * dt, 0.0)
        beta = math.atan(0.5 * math.tan(st))
        vm = 0.5 * (v[i] + v_new)
        h = yaw[i] + beta
        x[i] += vm * math.cos(h) * dt
        y[i] += vm * math.sin(h) * dt
        yw = yaw[i] + vm * math.sin(beta) / (0.5 * wb[i]) * dt
        yaw[i] = (yw + math.pi) % (2.0 * math.pi) - math.pi
        accel[i] = (v_new - v[i]) / dt
        v[i] = v_new
        steer[i] = st
