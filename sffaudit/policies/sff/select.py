"""Rule "select": the candidate accelerations and the choice among them from their potentials.

Every candidate c is an acceleration the ego would hold during its reaction time
(`candidate_grid`); rho (C, M) is the ego's potential with M actors under each candidate. The
level each pair may keep (`pair_targets`) is

    target_j = min(rho_prev_j, decay * rho_ref_j)   if some candidate reaches rho 0 with j,
    target_j = min_c rho[c, j]                       otherwise,

rho_prev the potential the ego chose with actor j on the previous step (0 for an actor it had
none with, `previous_rho`), rho_ref the potential of the ego's current acceleration: a
potential must not rise from step to step, a potential that is 0 must stay 0, and a positive
one must also shrink by the factor `decay` against holding the current acceleration; where no
candidate can clear the overlap, the least reachable potential is the level. A candidate is
admissible when its rise, the sum over pairs of the excess over the targets (`rises`), is 0;
among the admissible ones the policy takes the one closest to nominal inside the jerk band
around the last command, else the admissible one closest to nominal (the constraint beats
smoothness); when none is admissible (threats from opposite sides, e.g. a car closing from
behind while one brakes ahead), the one closest to nominal among the least rises (`choose`).
An unavoidable overlap (rho > 0 under every candidate) with an actor that is not escapable
(`escape.escapable`) forces the safety procedure itself, full braking (`stuck_column`).
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np
from numba import njit

from sffaudit.policies.sff.escape import escapable
from sffaudit.policies.sff.tables import Bodies, RuleParams

# Two accelerations [m/s^2] this close count as the same step of the jerk band.
BAND_SLACK_MPS2 = 1e-9


class StepMemory(NamedTuple):
    """What the selection keeps from the previous step."""

    ids: np.ndarray  # (H,) int64 sorted ids of the actors the chosen candidate had rho > 0 with
    rho: np.ndarray  # (H,) [m^2 s] those potentials
    accel_mps2: float  # [m/s^2] the last command


class SelectResult(NamedTuple):
    """The choice among C candidates against M actors."""

    index: int  # the chosen candidate
    admissible: np.ndarray  # (C,) bool: rise 0
    rise: np.ndarray  # (C,) [m^2 s] sum over pairs of the excess over the targets
    target: np.ndarray  # (max(M, 1),) [m^2 s] the level each pair may keep
    binding: int  # column of the pair that kept the policy from its nominal (-1 none)
    smoothed: bool  # the jerk band, not a pair, moved the command off the nominal
    hit_ids: np.ndarray  # (H,) int64 sorted ids of the pairs with rho > 0 under the choice
    hit_rho: np.ndarray  # (H,) [m^2 s] their potentials (the next step's StepMemory)
    rho_nominal: float  # [m^2 s] the largest potential under the nominal candidate
    n_admissible: int  # number of admissible candidates


def candidate_grid(
    nominal_mps2: float,
    prev_mps2: float,
    max_brake_mps2: float,
    max_accel_mps2: float,
    jerk_step_mps2: float,
    n_coarse: int = 9,
) -> tuple[np.ndarray, int]:
    """(C,) candidate accelerations [m/s^2] (sorted, unique, rounded to 1e-6, within
    [-max_brake, max_accel]) and the index of the nominal one: a coarse grid of n_coarse points
    over the limits, the nominal and its neighbourhood (-0.5, -0.2, +0.2), the last command and
    the edges of the jerk band (+-jerk_step_mps2) around it (`grid_kernel` of `grid_inputs`)."""
    args = grid_inputs(
        nominal_mps2, prev_mps2, max_brake_mps2, max_accel_mps2, jerk_step_mps2, n_coarse
    )
    grid, i_nom = grid_kernel(*args)
    return grid, int(i_nom)


def grid_inputs(
    nominal_mps2: float,
    prev_mps2: float,
    max_brake_mps2: float,
    max_accel_mps2: float,
    jerk_step_mps2: float,
    n_coarse: int,
) -> tuple[np.ndarray, float, float, float, float]:
    """`grid_kernel`'s arguments: the coarse grid (numpy's linspace over the limits, cached),
    the nominal and the last command clipped to the limits, the jerk step and the clipped
    nominal rounded to 1e-6 by Python's `round` (the value the nominal index is nearest to)."""
    lo, hi = -max_brake_mps2, max_accel_mps2
    nom = min(max(nominal_mps2, lo), hi)
    prev = min(max(prev_mps2, lo), hi)
    return _coarse(lo, hi, n_coarse), nom, prev, jerk_step_mps2, round(nom, 6)


@functools.lru_cache(maxsize=64)
def _coarse(lo: float, hi: float, n: int) -> np.ndarray:
    """numpy's linspace(lo, hi, n) [m/s^2] (the ego's limits rarely change: cached, read-only)."""
    grid = np.linspace(lo, hi, n)
    grid.flags.writeable = False
    return grid


@njit(cache=True)
def grid_kernel(
    coarse: np.ndarray, nom: float, prev: float, jerk_step: float, nom_rounded: float
) -> tuple[np.ndarray, int]:
    """(sorted unique rounded grid, index of the value nearest `nom_rounded`) of the coarse grid
    (n,) [m/s^2], clipped to its ends, with the nominal's and the jerk band's points added. The
    rounding is numpy's `round(x, 6)` (rint(x * 1e6) / 1e6); a -0.0 is stored as +0.0."""
    lo, hi = coarse[0], coarse[-1]
    n = coarse.shape[0]
    values = np.empty(n + 8)
    values[:n] = coarse
    extra = (nom - 0.5, nom - 0.2, nom, nom + 0.2, nom, prev - jerk_step, prev, prev + jerk_step)
    for k in range(8):
        values[n + k] = extra[k]
    for k in range(values.shape[0]):
        values[k] = np.rint(min(max(values[k], lo), hi) * 1e6) / 1e6 + 0.0
    values.sort()
    keep = np.ones(values.shape[0], dtype=np.bool_)
    for k in range(1, values.shape[0]):
        keep[k] = values[k] != values[k - 1]
    grid = values[keep]
    best, i_nom = np.inf, 0
    for k in range(grid.shape[0]):
        d = abs(grid[k] - nom_rounded)
        if d < best:
            best, i_nom = d, k
    return grid, i_nom


@njit(cache=True)
def previous_rho(memory: StepMemory, actor_id: int) -> float:
    """The potential [m^2 s] the ego chose with `actor_id` on the previous step (0 if none)."""
    for q in range(memory.ids.shape[0]):
        if memory.ids[q] == actor_id:
            return memory.rho[q]
    return 0.0


@njit(cache=True)
def stuck_column(rho: np.ndarray, behind: np.ndarray) -> int:
    """The column of the unavoidable overlap (rho > 0 under every candidate) with an actor
    that is not escapable (`behind` False) with the largest potential under full braking
    (candidate 0); -1 none."""
    col, best = -1, -math.inf
    for j in range(rho.shape[1]):
        lo = rho[0, j]
        for i in range(1, rho.shape[0]):
            lo = min(lo, rho[i, j])
        if lo > 0.0 and not behind[j] and rho[0, j] > best:
            col, best = j, rho[0, j]
    return col


@njit(cache=True)
def pair_targets(
    rho: np.ndarray, rho_ref: np.ndarray, rho_prev: np.ndarray, decay: float
) -> np.ndarray:
    """(M,) the level [m^2 s] each pair may keep (see the module docstring)."""
    target = np.empty(rho.shape[1])
    for j in range(rho.shape[1]):
        lo = rho[0, j]
        for i in range(1, rho.shape[0]):
            lo = min(lo, rho[i, j])
        target[j] = lo if lo > 0.0 else min(rho_prev[j], decay * rho_ref[j])
    return target


@njit(cache=True)
def rises(rho: np.ndarray, target: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """(excess (C, M), rise (C,)): excess = max(rho - target - tol, 0) per pair [m^2 s] and
    rise, its sum over the pairs in column order (0 exactly when every excess is 0)."""
    c, m = rho.shape
    excess = np.empty((c, m))
    rise = np.zeros(c)
    for i in range(c):
        total = 0.0
        for j in range(m):
            excess[i, j] = max(rho[i, j] - target[j] - tol, 0.0)
            total += excess[i, j]
        rise[i] = total
    return excess, rise


@njit(cache=True)
def choose(
    grid: np.ndarray,
    nominal_index: int,
    admissible: np.ndarray,
    rise: np.ndarray,
    prev_mps2: float,
    jerk_step_mps2: float,
    tol: float,
) -> tuple[int, bool]:
    """(index, smoothed): the candidate closest to the nominal (ties: the lower acceleration)
    among the admissible ones within the jerk band around prev_mps2 (smoothed: the band kept
    the nominal out), else among all admissible ones, else among the least rises (+ tol)."""
    c = grid.shape[0]
    pool = np.empty(c, np.bool_)
    smoothed = False
    if admissible.any():
        for i in range(c):
            in_band = abs(grid[i] - prev_mps2) <= jerk_step_mps2 + BAND_SLACK_MPS2
            pool[i] = admissible[i] and in_band
        if pool.any():
            in_band = abs(grid[nominal_index] - prev_mps2) <= jerk_step_mps2 + BAND_SLACK_MPS2
            smoothed = not admissible[nominal_index] or not in_band
        else:
            pool[:] = admissible
    else:
        low = rise.min()
        for i in range(c):
            pool[i] = rise[i] <= low + tol
    nominal = grid[nominal_index]
    best, index = math.inf, 0
    for i in range(c):
        d = abs(grid[i] - nominal) + 1e-9 * grid[i] if pool[i] else math.inf
        if d < best:
            best, index = d, i
    return index, smoothed


@njit(cache=True)
def binding_column(excess: np.ndarray, rho: np.ndarray, nominal_index: int, index: int) -> int:
    """The pair that kept the policy from its nominal: the largest excess under the nominal
    candidate, else the largest potential under the chosen one; -1 when both are 0."""
    ex = excess[nominal_index]
    if ex.max() > 0.0:
        return np.argmax(ex)
    if rho[index].max() > 0.0:
        return np.argmax(rho[index])
    return -1


@njit(cache=True, error_model="numpy")
def select_step(
    grid: np.ndarray,
    nominal_index: int,
    rho_all: np.ndarray,
    rows: np.ndarray,
    bodies: Bodies,
    memory: StepMemory,
    jerk_step_mps2: float,
    params: RuleParams,
) -> SelectResult:
    """One step's choice: rho_all (C + 1, R) [m^2 s] the potentials of the grid's C candidates
    and (last row) of the current acceleration with the R rows `rows` of `bodies` (the ego
    first, its own column ignored)."""
    c = grid.shape[0]
    m = rows.shape[0] - 1
    mm = max(m, 1)  # an empty neighbourhood is one column of zeros
    e = rows[0]
    rho = np.zeros((c, mm))
    rho_ref = np.zeros(mm)
    rho_prev = np.zeros(mm)
    behind = np.zeros(mm, np.bool_)
    for j in range(m):
        rho[:, j] = rho_all[:c, j + 1]
        rho_ref[j] = rho_all[c, j + 1]
        r = rows[j + 1]
        rho_prev[j] = previous_rho(memory, bodies.id[r])
        behind[j] = escapable(bodies, e, r, params)
    admissible = np.zeros(c, np.bool_)
    rise = np.zeros(c)
    stuck = stuck_column(rho, behind)
    if stuck >= 0:  # unavoidable overlap ahead: the safety procedure itself
        index, binding, smoothed = 0, stuck, False
        admissible[0] = True
        target = rho[0].copy()
    else:
        target = pair_targets(rho, rho_ref, rho_prev, params.decay)
        excess, rise = rises(rho, target, params.tol)
        admissible = rise <= 0.0
        index, smoothed = choose(
            grid, nominal_index, admissible, rise, memory.accel_mps2, jerk_step_mps2, params.tol
        )
        binding = binding_column(excess, rho, nominal_index, index)
        smoothed = smoothed and binding < 0
    hit_ids = np.empty(m, np.int64)
    hit_rho = np.empty(m)
    h = 0
    for j in range(m):  # the chosen candidate's positive pairs, sorted by id, for the next step
        if rho[index, j] > 0.0:
            hit_ids[h], hit_rho[h] = bodies.id[rows[j + 1]], rho[index, j]
            h += 1
    order = np.argsort(hit_ids[:h])
    rho_nominal = rho[nominal_index, :m].max() if m > 0 else 0.0
    return SelectResult(
        index,
        admissible,
        rise,
        target,
        binding,
        smoothed,
        hit_ids[:h][order],
        hit_rho[:h][order],
        rho_nominal,
        int(admissible.sum()),
    )
