"""Choosing the SFF policy's acceleration among candidates from their safety potentials.

Every candidate c is an acceleration the ego would hold during its reaction time; rho (C, M) is
the ego's potential with M actors under each candidate (`sffaudit.sff.ego_rho_for_accels`).
The level each pair may keep is

    target_j = min(rho_prev_j, decay * rho_ref_j)   if some candidate reaches rho 0 with j,
    target_j = min_c rho[c, j]                       otherwise,

rho_prev the potential the ego chose with actor j on the previous step (0 for an actor it had
none with), rho_ref the potential of the ego's current acceleration: a potential must not rise
from step to step, a potential that is 0 must stay 0, and a positive one must also shrink by the
factor `decay` against holding the current acceleration; where no candidate can clear the
overlap, the least reachable potential (usually that of full braking, the safety procedure
itself) is the level. A candidate is admissible when no pair exceeds its
target; among the admissible ones the policy takes the one closest to nominal inside the jerk
band around the last command, else the admissible one closest to nominal (the constraint beats
smoothness). When no candidate is admissible (threats from opposite sides, e.g. a car closing
from behind while one brakes ahead), it takes the least total rise over the targets;
accelerating away can be it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Selection:
    """index: chosen candidate; admissible (C,) bool; rise (C,) sum over pairs of the excess
    over the targets [m^2 s]; target (M,) [m^2 s]; binding: column of the pair that stopped the
    policy from taking the nominal candidate (-1 none); smoothed: the jerk band decided."""

    index: int
    admissible: np.ndarray
    rise: np.ndarray
    target: np.ndarray
    binding: int
    smoothed: bool


def candidate_grid(nominal_mps2: float, prev_mps2: float, max_brake_mps2: float,
                   max_accel_mps2: float, jerk_step_mps2: float, n_coarse: int = 9
                   ) -> tuple[np.ndarray, int]:
    """(C,) candidate accelerations [m/s^2] (sorted, unique) and the index of the nominal one:
    a coarse grid over [-max_brake, max_accel], the nominal and its neighbourhood, the last
    command and the edges of the jerk band around it."""
    lo, hi = -max_brake_mps2, max_accel_mps2
    nom = min(max(nominal_mps2, lo), hi)
    prev = min(max(prev_mps2, lo), hi)
    near = nom + np.array([-0.5, -0.2, 0.0, 0.2])
    band = prev + jerk_step_mps2 * np.array([-1.0, 0.0, 1.0])
    grid = np.concatenate([np.linspace(lo, hi, n_coarse), near, band, [nom]])
    grid = np.unique(np.round(np.clip(grid, lo, hi), 6))
    return grid, int(np.argmin(np.abs(grid - round(nom, 6))))


def select(accels: np.ndarray, nominal_index: int, rho: np.ndarray, rho_ref: np.ndarray,
           rho_prev: np.ndarray, prev_mps2: float, jerk_step_mps2: float, decay: float,
           tol: float, behind: np.ndarray | None = None) -> Selection:
    """Pick a candidate (see the module docstring). accels (C,) [m/s^2], ascending (index 0 is
    full braking, the safety procedure); rho (C, M), rho_ref (M,) and rho_prev (M,) [m^2 s];
    prev_mps2: last command; jerk_step_mps2: allowed change per step; behind (M,) bool: actors
    the ego may escape by accelerating, those behind it (default none; the policy adds moving
    actors beside a nearly stopped ego).

    An unavoidable overlap (rho > 0 for every candidate) with an actor that is NOT behind the
    ego forces the safety procedure itself, full braking: the spacetime measure of the overlap
    is smaller when the ego drives through a claim fast than when it stops in it, so "least
    rho" would pick acceleration into an obstacle."""
    c = accels.shape[0]
    if rho.shape[1] == 0:
        rho, rho_ref, rho_prev = np.zeros((c, 1)), np.zeros(1), np.zeros(1)
        behind = None
    behind = np.zeros(rho.shape[1], dtype=bool) if behind is None else behind
    rho_min = rho.min(axis=0)
    stuck = (rho_min > 0.0) & ~behind
    if stuck.any():
        col = int(np.flatnonzero(stuck)[np.argmax(rho[0, stuck])])
        admissible = np.zeros(c, dtype=bool)
        admissible[0] = True
        return Selection(0, admissible, np.zeros(c), rho[0].copy(), col, False)
    # unavoidable overlap: the least reachable potential (the procedure's own) is the level
    target = np.where(rho_min > 0.0, rho_min, np.minimum(rho_prev, decay * rho_ref))
    excess = np.maximum(rho - target[None, :] - tol, 0.0)
    rise = excess.sum(axis=1)
    admissible = rise <= 0.0
    nominal = accels[nominal_index]
    dist = np.abs(accels - nominal) + 1e-9 * accels  # ties: the lower acceleration
    smoothed = False
    if admissible.any():
        in_band = np.abs(accels - prev_mps2) <= jerk_step_mps2 + 1e-9
        pool = admissible & in_band
        if pool.any():
            smoothed = not admissible[nominal_index] or not in_band[nominal_index]
        else:
            pool = admissible
    else:
        pool = rise <= rise.min() + tol
    index = int(np.argmin(np.where(pool, dist, np.inf)))
    binding = -1
    if excess[nominal_index].max() > 0.0:
        binding = int(np.argmax(excess[nominal_index]))
    elif rho[index].max() > 0.0:
        binding = int(np.argmax(rho[index]))
    return Selection(index, admissible, rise, target, binding, smoothed and binding < 0)
