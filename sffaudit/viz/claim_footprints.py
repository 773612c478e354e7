"""Claimed sets for the viewers: every actor's safety-procedure footprints, sampled in time.

The claim is the audit's: `sffaudit.sff.procedure_rows` (the same rows `claimed_sets` and
`audit_pairs` build: procedure, margin, reaction time, the vehicle specs' maximum braking) and
`sffaudit.sff.procedure.poses` at elapsed times 0, every_s, 2 every_s, ... up to each actor's
own end of claim (standstill + tail, capped by the horizon), the last sample at that end.
Footprints are `claims.rect_corners` boxes of the margin-expanded size: the drawn rectangles
are exact members of the claimed set (a spacetime set, so each box belongs to one instant).
Vectorised over actors x samples; no per-actor Python loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sffaudit.log.types import ActorKind, ActorStates
from sffaudit.sff.claims import procedure_rows, rect_corners
from sffaudit.sff.config import SffConfig
from sffaudit.sff.lanes import LaneTable
from sffaudit.sff.procedure import poses

DEFAULT_EVERY_S = 0.5


@dataclass(frozen=True)
class Footprints:
    """corners (N, J, 4, 2) [m] CCW box corners per actor row and sample (samples past an
    actor's own count repeat its last box); count (N,) valid samples per row (>= 1);
    tau_s (N, J) elapsed time of each sample [s]; ids (N,) actor ids."""

    corners: np.ndarray
    count: np.ndarray
    tau_s: np.ndarray
    ids: np.ndarray

    def valid(self) -> np.ndarray:
        """(N, J) bool: sample j of row i is one of its own."""
        return np.arange(self.corners.shape[1])[None, :] < self.count[:, None]


def brake_lut(specs: Any) -> np.ndarray:
    """(K,) maximum braking [m/s^2, > 0] indexed by `ActorKind` value, as the audit's
    `spec_tables` gives (its defaults for kinds the specs do not describe)."""
    from sffaudit.audit.sff_replay import spec_tables

    table, _ = spec_tables(specs, np.array([int(k) for k in ActorKind]))
    lut = np.zeros(max(table) + 1)
    lut[list(table)] = list(table.values())
    return lut


def claim_footprints(
    states: ActorStates,
    lanes: LaneTable | None,
    config: SffConfig,
    *,
    brake_by_kind: np.ndarray,
    t0_s: float,
    every_s: float = DEFAULT_EVERY_S,
) -> Footprints:
    """Sampled claimed sets of every actor of `states` at time t0_s [s] (see module doc);
    brake_by_kind: `brake_lut(specs)` of the run's vehicle specs."""
    n = states.n
    if n == 0:
        empty = np.zeros((0, 1))
        return Footprints(np.zeros((0, 1, 4, 2)), np.zeros(0, np.int64), empty, states.id)
    rows, lanes = procedure_rows(
        states, lanes, config, brake_mps2=brake_by_kind[states.kind.astype(np.int64)], t0_s=t0_s
    )
    own_s = np.minimum(rows.stop_t_s + config.tail_s, t0_s + config.max_horizon_s) - t0_s
    own_s = np.maximum(own_s, 0.0)
    count = np.floor(own_s / every_s + 1e-9).astype(np.int64) + 1
    count += (count - 1) * every_s < own_s - 1e-9  # the end itself as the last sample
    j = np.arange(int(count.max()))
    tau = np.minimum(j[None, :] * every_s, own_s[:, None])
    cx, cy, cyaw = poses(rows, lanes, config.blend_m, tau)
    hl = np.broadcast_to(rows.half_len[:, None], cx.shape)
    hw = np.broadcast_to(rows.half_wid[:, None], cx.shape)
    return Footprints(rect_corners(cx, cy, cyaw, hl, hw), count, tau, states.id)
