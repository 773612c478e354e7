"""The SFF constraint, the procedure control s_A and the effect of controls on rho_dot.

Constraint for A with respect to B (d/dt along A's own motion):

    grad_xA rho_AB . f(x_A, u_A) <= grad_xA rho_AB . f(x_A, s_A) + tol,

returned as margin = grad . f(x_A, s_A) - grad . f(x_A, u_A) + tol, so margin >= 0 means
satisfied; unit m^2 (rho [m^2 s] per second). If both actors obey, the chain rule
rho_dot = grad_A . f_A + grad_B . f_B gives rho_dot <= the value under both procedures.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sffaudit.sff.dynamics import control_jacobian, dynamics, steer_for_curvature
from sffaudit.sff.lanes import LaneTable, frame_curvature
from sffaudit.sff.procedure import ProcedureRows


def procedure_control(
    rows: ProcedureRows, lanes: LaneTable | None, wheelbase_m: np.ndarray, blend_m: float
) -> np.ndarray:
    """(M, 2) control s_A = (accel [m/s^2], steer [rad]) of the safety procedure at "now".

    accel = -brake_mps2 while moving (0 at standstill, where braking has nothing left to do);
    steer = 0 for brake-straight, else the steer whose yaw rate per metre equals the procedure
    path's d(yaw)/d(sigma) at sigma = 0: lane curvature minus e0 / blend_m.
    """
    accel = np.where(rows.v > 0, -rows.brake_mps2, 0.0)
    steer = np.zeros(rows.m)
    if lanes is not None and np.any(rows.along):
        curv = frame_curvature(lanes, rows.lane, rows.s0) - rows.e0 / blend_m
        steer = np.where(rows.along, steer_for_curvature(curv, wheelbase_m), 0.0)
    return np.stack([accel, steer], axis=1)


def constraint_margin(
    grad_a: np.ndarray, x_a: np.ndarray, control_a: np.ndarray, procedure_a: np.ndarray,
    wheelbase_a: Any, tol: float = 1e-6,
) -> np.ndarray:
    """margin (P,) [m^2] = grad . f(x, s) - grad . f(x, u) + tol; >= 0 means the constraint holds.

    grad_a (P, 4) d rho / d x_A; x_a (P, 4) (px, py, yaw, v); control_a (P, 2) the actor's
    control u_A (accel, steer); procedure_a (P, 2) the procedure control s_A; wheelbase_a (P,).
    """
    f_u = dynamics(x_a, control_a, wheelbase_a)
    f_s = dynamics(x_a, procedure_a, wheelbase_a)
    return np.einsum("pi,pi->p", grad_a, f_s - f_u) + tol


def rho_dot(
    grad_a: np.ndarray, x_a: np.ndarray, u_a: np.ndarray, wheelbase_a: Any,
    grad_b: np.ndarray, x_b: np.ndarray, u_b: np.ndarray, wheelbase_b: Any,
) -> np.ndarray:
    """(P,) chain-rule rate of rho [m^2] (explicit time dependence of the slice grid excluded)."""
    return np.einsum("pi,pi->p", grad_a, dynamics(x_a, u_a, wheelbase_a)) + np.einsum(
        "pi,pi->p", grad_b, dynamics(x_b, u_b, wheelbase_b)
    )


def rho_dot_control_gradient(
    grad_a: np.ndarray, x_a: np.ndarray, u_a: np.ndarray, wheelbase_a: Any
) -> np.ndarray:
    """(P, 2) d rho_dot / d u_A = grad_xA rho . d f / d u at (x_A, u_A): the accel component
    [m^2 / (m/s^2)] and the steer component [m^2 / rad]."""
    return np.einsum("pi,piu->pu", grad_a, control_jacobian(x_a, u_a, wheelbase_a))
