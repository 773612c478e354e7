"""Rule "creep": against deadlock, a stopped ego blocked only by stopped actors creeps forward.

`blocked_time` counts how long the ego has stood while the nominal wanted to go and only
stopped actors held it (any motion or a moving blocker resets it). After creep_after_s,
`creep_index` allows the smallest candidate >= creep_accel_mps2 whose rise comes only from
stopped actors (never from a moving one) and whose claim, with the audit-size footprint margin
(SffConfig's default, smaller than the policy's expanded one), overlaps nobody's.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sffaudit.log import ActorStates
from sffaudit.policies.sff.potential import EgoPotential
from sffaudit.policies.sff.select import SelectResult
from sffaudit.policies.sff.tables import MOVING_MPS


def creep_index(
    st: ActorStates,
    rows: np.ndarray,
    grid: np.ndarray,
    rho: np.ndarray,
    chosen: int,
    target: np.ndarray,
    potential: EgoPotential,
    t0_s: float,
    ego_path: np.ndarray,
    creep_accel_mps2: float,
    lights: Any,
) -> tuple[int, bool]:
    """(index, True) of the creeping candidate of `grid` (C,) [m/s^2], or (chosen, False).

    st: the states `rows` (R,) index (ego first; cut-in ghosts appended); rho (C, R - 1)
    [m^2 s] the candidates' potentials with rows[1:]; target: the selection's pair targets;
    ego_path: the ego's route path lanes; lights: the observation's TrafficLights (the claim
    source may read them)."""
    moving = st.speed[rows[1:]] > MOVING_MPS
    ok = np.flatnonzero(grid >= creep_accel_mps2 - 1e-9)
    if ok.size == 0:
        return chosen, False
    i = int(ok[0])
    excess = np.maximum(rho[i] - target - potential.config.tol, 0.0)
    if np.any(excess[moving] > 0.0):
        return chosen, False
    if not potential.creep_clear(st, rows, float(grid[i]), t0_s, ego_path, lights):
        return chosen, False
    return i, True


def creep_step(
    st: ActorStates,
    rows: np.ndarray,
    grid: np.ndarray,
    rho: np.ndarray,
    sel: SelectResult,
    potential: EgoPotential,
    t0_s: float,
    ego_path: np.ndarray,
    creep_accel_mps2: float,
    lights: Any,
) -> tuple[int, bool, np.ndarray, np.ndarray]:
    """(index, creeping, hit_ids, hit_rho): `creep_index` applied to the selection `sel`, with
    the positive pairs (ids sorted, potentials) of the creeping candidate when it creeps."""
    index, creeping = creep_index(
        st, rows, grid, rho, sel.index, sel.target, potential, t0_s, ego_path, creep_accel_mps2,
        lights,
    )
    if not creeping:
        return sel.index, False, sel.hit_ids, sel.hit_rho
    ids = st.id[rows[1:]]
    hit = rho[index] > 0.0
    order = np.argsort(ids[hit])
    return index, True, ids[hit][order], rho[index][hit][order]


def blocked_time(
    blocked_s: float,
    dt_s: float,
    v_mps: float,
    a_nom: float,
    a: float,
    blocker_moving: bool | None,
    creep_speed_mps: float,
) -> float:
    """The time [s] the ego has been blocked after this step: + dt_s while it stands (v_mps <
    MOVING_MPS), the nominal a_nom wants to go, the command `a` does not and a stopped actor
    binds (blocker_moving False; None: nobody binds); reset to 0 once it moves at
    creep_speed_mps, a moving actor binds or the nominal does not want to go."""
    moving = bool(blocker_moving)
    stopped_blocker = blocker_moving is not None and not moving
    if v_mps < MOVING_MPS and a_nom > 0.0 and a <= 0.0 and stopped_blocker:
        return blocked_s + dt_s
    if v_mps >= creep_speed_mps or moving or a_nom <= 0.0:
        return 0.0
    return blocked_s
