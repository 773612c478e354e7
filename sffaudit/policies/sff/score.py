"""Rule "score": the candidates, the rows they are scored against, their potentials and the
choice, in one kernel call.

`prepare_step` builds the candidate grid (`select.grid_kernel`, light cap included), appends
the current acceleration and picks the rows the potential is computed for (`near.near_rows`);
`score_step` then computes the potentials of the hand-written claims
(`sffaudit.sff.kernels.ego_rho.ego_rows_rho_gather`, what `EgoPotential.candidates` calls) and
selects (`select.select_step`). One call instead of four pays numba's argument unboxing once.

The learned claims (`claimed_sets="predictor"`, torch) and a row off the lane table (which
needs a projection) cannot be scored inside the kernel: `score_step` then returns
`pending=True` after `prepare_step`, and the caller computes the potentials with
`EgoPotential.candidates` and calls `select_step` itself.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from sffaudit.policies.sff.escape import cap_at_light
from sffaudit.policies.sff.near import NearRows, near_rows, same_as_chain
from sffaudit.policies.sff.select import SelectResult, StepMemory, grid_kernel, select_step
from sffaudit.policies.sff.tables import Bodies, PotentialTables, RuleParams
from sffaudit.sff.kernels.ego_rho import GatherSpec, StateColumns, ego_rows_rho_gather


class GridSpec(NamedTuple):
    """The candidate grid's inputs (`select.candidate_grid`): the coarse grid (n,) [m/s^2]
    over the ego's limits, the nominal and the last command clipped to them [m/s^2], the jerk
    step [m/s^2], the nominal rounded to 1e-6 (Python's `round`), the LightState the nominal
    stops for (-1 none) and whether no candidate may exceed the nominal then."""

    coarse: np.ndarray
    nominal_mps2: float
    prev_mps2: float
    jerk_step_mps2: float
    nominal_rounded: float
    light: int
    light_caps: bool


class Prepared(NamedTuple):
    """`prepare_step`'s result: the grid (C,) [m/s^2], its nominal index, the accelerations
    scored (C + 1,) (the grid, then the current acceleration) and the rows."""

    grid: np.ndarray
    nominal_index: int
    accels: np.ndarray
    near: NearRows


class Scored(NamedTuple):
    """`score_step`'s result: rho_all (C + 1, R) [m^2 s] and the selection, or, with
    `pending`, only `prepared` (rho_all and select then hold nothing)."""

    prepared: Prepared
    rho_all: np.ndarray
    select: SelectResult
    pending: bool


@njit(cache=True, error_model="numpy")
def prepare_step(
    gs: GridSpec, e: int, bodies: Bodies, brake_by_kind: np.ndarray, rules: RuleParams
) -> Prepared:
    """The candidates of the ego (row e of `bodies`) and the rows to score them against."""
    grid, i_nom = grid_kernel(
        gs.coarse, gs.nominal_mps2, gs.prev_mps2, gs.jerk_step_mps2, gs.nominal_rounded
    )
    grid = cap_at_light(grid, i_nom, gs.light, gs.light_caps)
    c = grid.shape[0]
    accels = np.empty(c + 1)
    accels[:c] = grid
    accels[c] = bodies.accel[e]
    near = near_rows(e, accels.max(), bodies, brake_by_kind, rules)
    return Prepared(grid, i_nom, accels, near)


@njit(cache=True, error_model="numpy")
def score_step(
    gs: GridSpec,
    e: int,
    bodies: Bodies,
    cols: StateColumns,
    tables: PotentialTables,
    ego_path: np.ndarray,
    t0_s: float,
    memory: StepMemory,
    rules: RuleParams,
) -> Scored:
    """Candidates, rows, potentials (the ego's claim along `ego_path`, its route lanes, reacting
    in rules.ego_reaction_s; the others' in rules.other_reaction_s; time t0_s [s]) and the
    choice; `cols` are the same rows as `bodies`."""
    prep = prepare_step(gs, e, bodies, tables.brake_by_kind, rules)
    rows = prep.near.rows
    c1 = prep.accels.shape[0]
    rho_all = np.zeros((c1, rows.shape[0]))
    if rows.shape[0] > 1:
        lanes = tables.lanes
        seq = ego_path
        has_route = True
        if same_as_chain(lanes.chain, lanes.nseg.shape[0], cols.lane[e], ego_path):
            seq, has_route = np.empty(0, np.int64), False  # the same claim, cheaper
        spec = GatherSpec(
            tables.brake_by_kind,
            rules.ego_reaction_s,
            rules.other_reaction_s,
            seq,
            has_route,
            tables.along_lane,
            tables.prune_r2,
        )
        rho_all, ok = ego_rows_rho_gather(rows, cols, spec, lanes, prep.accels, t0_s, tables.grid)
        if not ok:
            return Scored(prep, rho_all, _no_selection(), True)
    jerk_step = gs.jerk_step_mps2
    sel = select_step(
        prep.grid, prep.nominal_index, rho_all, rows, bodies, memory, jerk_step, rules
    )
    return Scored(prep, rho_all, sel, False)


@njit(cache=True)
def _no_selection() -> SelectResult:
    """A placeholder `SelectResult` (of `Scored` with pending)."""
    z = np.zeros(0)
    zi = np.zeros(0, np.int64)
    return SelectResult(0, np.zeros(0, np.bool_), z, z.copy(), -1, False, zi, z.copy(), 0.0, 0)
