"""Public single-step entry points for the safety force and the smooth potential."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from sffaudit.log.roadmap import RoadMap
from sffaudit.log.types import ActorStates
from sffaudit.sff.claims import claimed_sets, procedure_rows
from sffaudit.sff.config import SffConfig
from sffaudit.sff.lanes import LaneTable
from sffaudit.sff.potential import potential
from sffaudit.sff.smooth import smooth_grads


def force(
    states: ActorStates, road_map: RoadMap | LaneTable | None, config: SffConfig,
    pairs: np.ndarray, *, brake_mps2: np.ndarray, wheelbase_m: np.ndarray, t0_s: float,
    reaction_s: np.ndarray | float | None = None, paths: Mapping[int, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact rho (P,) of row pairs (P, 2) and the smooth-potential gradients grad_a, grad_b
    (P, 4) = d rho_eps / d x for x = (px, py, yaw, v); the safety force on A is F_AB = -grad_a.
    Spacetime mode only (the gradient of the smooth spacetime potential)."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    claims = claimed_sets(
        states, road_map, config, brake_mps2=brake_mps2, wheelbase_m=wheelbase_m, t0_s=t0_s,
        reaction_s=reaction_s, paths=paths,
    )
    rho = potential(claims, pairs, config)
    _, ga, gb = smooth_grads(claims.rows, claims.lanes, config, pairs[:, 0], pairs[:, 1])
    return rho, ga, gb


def smooth_potential(
    states: ActorStates, road_map: RoadMap | LaneTable | None, config: SffConfig,
    pairs: np.ndarray, *, brake_mps2: np.ndarray, t0_s: float,
    reaction_s: np.ndarray | float | None = None, paths: Mapping[int, np.ndarray] | None = None,
) -> np.ndarray:
    """rho_eps (P,) [m^2 s], the mollified spacetime potential whose gradient is the force."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    rows, lanes = procedure_rows(
        states, road_map, config, brake_mps2=brake_mps2, t0_s=t0_s, reaction_s=reaction_s,
        paths=paths,
    )
    rho, _, _ = smooth_grads(rows, lanes, config, pairs[:, 0], pairs[:, 1])
    return rho
