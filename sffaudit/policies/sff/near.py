"""Which actors and which claim of the ego the potential is computed for (pruning).

`near_rows` keeps the actors whose claimed set may reach the ego's under any candidate: each
claim reaches at most its braking-procedure distance (`sffaudit.sff.kernels.geometry`) plus
its half diagonal (the ego's with its expanded margin) plus prune_slack_m from the centre.
Conservative: a pair dropped here has potential 0. `same_as_chain` tells when the route path
is the ego lane's default chain, so that the cheaper call without a route gives the same claim.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from sffaudit.policies.sff.tables import Bodies, RuleParams
from sffaudit.sff.kernels.geometry import distance, stop_time


class NearRows(NamedTuple):
    """The actors the potential is computed for."""

    rows: np.ndarray  # (R,) int64 rows, the ego first
    n_within: int  # actors within the prune radius (whether kept or not)


@njit(cache=True, error_model="numpy")
def claim_reach_m(
    v_mps: float, a_mps2: float, reaction_s: float, brake_mps2: float, half_diag_m: float
) -> float:
    """How far [m] from an actor's centre its claimed set can reach: the stopping distance of
    its safety procedure (holding a_mps2 for reaction_s, then braking at brake_mps2) plus its
    half diagonal half_diag_m."""
    v = max(v_mps, 0.0)
    t_stop = stop_time(v, a_mps2, reaction_s, brake_mps2)
    return distance(v, a_mps2, reaction_s, brake_mps2, t_stop) + half_diag_m


@njit(cache=True, error_model="numpy")
def near_rows(
    e: int, a_max: float, bodies: Bodies, brake_by_kind: np.ndarray, params: RuleParams
) -> NearRows:
    """The rows (ego `e` first) within prune_radius_m of the ego whose claim may reach the
    ego's (the ego holding max(a_max, its acceleration) [m/s^2] during its reaction time, the
    others their acceleration; brake_by_kind: procedure braking [m/s^2] by ActorKind)."""
    n = bodies.x.shape[0]
    reach = np.empty(n)
    for i in range(n):
        b = brake_by_kind[np.int64(bodies.kind[i])]
        r = params.ego_reaction_s if i == e else params.other_reaction_s
        a = max(a_max, bodies.accel[e]) if i == e else bodies.accel[i]
        half = math.hypot(0.5 * bodies.length[i], 0.5 * bodies.width[i]) + params.margin_m
        reach[i] = claim_reach_m(bodies.speed[i], a, r, b, half) + params.prune_slack_m
    rows = np.empty(n, np.int64)
    rows[0] = e
    k = 1
    n_within = 0
    for i in range(n):
        if i == e:
            continue
        dist = math.hypot(bodies.x[i] - bodies.x[e], bodies.y[i] - bodies.y[e])
        if dist <= params.prune_radius_m:
            n_within += 1
            if dist < reach[i] + reach[e]:
                rows[k] = i
                k += 1
    return NearRows(rows[:k].copy(), n_within)


@njit(cache=True)
def same_as_chain(chain: np.ndarray, n_lanes: int, lane: int, path: np.ndarray) -> bool:
    """Whether `path` starts at `lane` and agrees with its default chain (chain (L, K), the
    lane table's) as far as both go: then the claim is the same without the route."""
    if lane < 0 or lane >= n_lanes or path.shape[0] == 0 or path[0] != lane:
        return False
    for q in range(min(path.shape[0], chain.shape[1])):  # noqa: SIM110 (numba)
        if chain[lane, q] != path[q]:
            return False
    return True
