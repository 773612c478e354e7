"""Closed-form longitudinal profile of the safety procedure (numpy arrays or `dual.Dual`s).

Phase 1 (reaction, duration r): the current acceleration a0 holds, speed clamped at >= 0 (an
actor braking to a stop during its reaction time stays stopped). Phase 2: constant braking at
b > 0 until standstill. With r1 = min(r, v0 / -a0) if a0 < 0 else r:

    v1 = v0 + a0 r1,  s1 = v0 r1 + a0 r1^2 / 2,  stop time t_stop = r1 + v1 / b,
    s(tau) = v0 tau1 + a0 tau1^2 / 2 + v1 tau2 - b tau2^2 / 2,
    tau1 = min(tau, r1), tau2 = clip(tau - r1, 0, v1 / b).
"""

from __future__ import annotations

from typing import Any

import numpy as np


def reaction_end(v0: Any, a0: Any, reaction_s: Any) -> Any:
    """r1 [s]: end of phase 1 (earlier than the reaction time if a0 < 0 stops the actor)."""
    neg = a0 < 0
    t_zero = v0 / np.where(neg, -a0, 1.0)
    return np.where(neg, np.minimum(reaction_s, t_zero), reaction_s)


def stop_time(v0: Any, a0: Any, reaction_s: Any, brake_mps2: Any) -> Any:
    """Elapsed time [s] until standstill, (...) like the inputs."""
    r1 = reaction_end(v0, a0, reaction_s)
    v1 = v0 + a0 * r1
    return r1 + v1 / brake_mps2


def distance(v0: Any, a0: Any, reaction_s: Any, brake_mps2: Any, tau_s: Any) -> Any:
    """Arc length [m] travelled after elapsed time tau_s [s] (broadcasts over tau_s)."""
    r1 = reaction_end(v0, a0, reaction_s)
    v1 = v0 + a0 * r1
    tau1 = np.minimum(tau_s, r1)
    tau2 = np.clip(tau_s - r1, 0.0, None)
    tau2 = np.minimum(tau2, v1 / brake_mps2)
    return v0 * tau1 + 0.5 * a0 * tau1 * tau1 + v1 * tau2 - 0.5 * brake_mps2 * tau2 * tau2


def speed(v0: Any, a0: Any, reaction_s: Any, brake_mps2: Any, tau_s: Any) -> Any:
    """Speed [m/s] after elapsed time tau_s [s]."""
    r1 = reaction_end(v0, a0, reaction_s)
    v1 = v0 + a0 * r1
    in1 = tau_s < r1
    return np.where(in1, v0 + a0 * tau_s, np.clip(v1 - brake_mps2 * (tau_s - r1), 0.0, None))
