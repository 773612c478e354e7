"""Centre-referenced kinematic bicycle, for numpy arrays (and `dual.Dual`s)."""

from __future__ import annotations

from typing import Any

import numpy as np


def dynamics(x: Any, u: Any, wheelbase_m: Any) -> Any:
    """dx/dt = f(x, u) of the centre-referenced kinematic bicycle.

    x: (..., 4) state (px [m], py [m], yaw [rad], v [m/s]); u: (..., 2) control (a [m/s^2],
    steer [rad]); wheelbase_m: (...) or scalar [m]. Returns (..., 4): (px', py', yaw', v') with
    beta = atan(0.5 tan steer), px' = v cos(yaw + beta), py' = v sin(yaw + beta),
    yaw' = v cos(beta) tan(steer) / wheelbase, v' = a.
    """
    yaw, v = x[..., 2], x[..., 3]
    a, steer = u[..., 0], u[..., 1]
    tan_d = np.tan(steer)
    beta = np.arctan(0.5 * tan_d)
    dpx = v * np.cos(yaw + beta)
    dpy = v * np.sin(yaw + beta)
    dyaw = v * np.cos(beta) * tan_d / wheelbase_m
    return np.stack([dpx, dpy, dyaw, a + 0.0 * v], -1)


def control_jacobian(x: np.ndarray, u: np.ndarray, wheelbase_m: Any) -> np.ndarray:
    """d f / d u of `dynamics`, numpy. Shapes x (..., 4), u (..., 2) -> (..., 4, 2)."""
    yaw, v = x[..., 2], x[..., 3]
    steer = u[..., 1]
    tan_d = np.tan(steer)
    sec2 = 1.0 + tan_d**2
    beta = np.arctan(0.5 * tan_d)
    dbeta = 0.5 * sec2 / (1.0 + 0.25 * tan_d**2)
    jac = np.zeros((*x.shape[:-1], 4, 2))
    jac[..., 3, 0] = 1.0
    jac[..., 0, 1] = -v * np.sin(yaw + beta) * dbeta
    jac[..., 1, 1] = v * np.cos(yaw + beta) * dbeta
    jac[..., 2, 1] = v / wheelbase_m * (-np.sin(beta) * dbeta * tan_d + np.cos(beta) * sec2)
    return jac


def steer_for_curvature(curvature_per_m: Any, wheelbase_m: Any) -> Any:
    """Front-wheel angle [rad] whose yaw rate per metre travelled equals `curvature_per_m`.

    Inverts yaw'/v = cos(beta) tan(steer) / wheelbase: tan(steer) = k L / sqrt(1 - (k L / 2)^2);
    |k L| is clipped below 2 (the bicycle's limit).
    """
    kl = np.clip(curvature_per_m * wheelbase_m, -1.99, 1.99)
    return np.arctan(kl / np.sqrt(1.0 - 0.25 * kl * kl))
