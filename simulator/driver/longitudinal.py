"""Longitudinal control: the Intelligent Driver Model (Treiber, Hennecke & Helbing 2000).

a = a_max * (1 - (v / v0)^delta - (s* / gap)^2), s* = s0 + max(0, v T + v dv / (2 sqrt(a_max b))),
clipped to [-max_brake, a_max]. The planner supplies the desired speed v0 and the largest
interaction term (s* / gap)^2 over every obstacle (`params.Binding.term`).
"""

from __future__ import annotations

import math

from simulator.driver.params import MIN_GAP_M
from simulator.kernels import helper


@helper
def idm_term(v, dv, gap, amax, b, T, s0):
    """IDM interaction term (s* / gap)^2 [-] for a leader at bumper gap `gap` [m] closing at
    dv [m/s], for a follower at speed v [m/s] with max accel amax and comfortable brake b
    [m/s^2], time headway T [s] and standstill gap s0 [m]; gaps below MIN_GAP_M count as it."""
    sstar = s0 + max(0.0, v * T + v * dv / (2.0 * math.sqrt(amax * b)))
    return (sstar / max(gap, MIN_GAP_M)) ** 2


@helper
def idm_accel(v, v0, term, amax, bmax, delta):
    """IDM acceleration [m/s^2] at speed v [m/s] toward desired speed v0 [m/s] (> 0) with
    interaction term `term`, clipped to [-bmax, amax]."""
    # at standstill (v / v0) ** delta is a signed zero for delta > 0: skip the pow call
    a = amax * (1.0 - (0.0 if v == 0.0 and delta > 0.0 else (v / v0) ** delta) - term)
    return min(max(a, -bmax), amax)
