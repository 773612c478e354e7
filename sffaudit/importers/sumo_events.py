"""Events of one imported SUMO step: SUMO's collision records and the red lights run."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sffaudit.importers.sumo_collisions import SumoCollision
from sffaudit.importers.sumo_fcd import FcdStep
from sffaudit.importers.sumo_net import SumoNet
from sffaudit.log.types import ActorStates, Event, EventKind, LightState


def red_light_events(
    raw: FcdStep,
    lanes: np.ndarray,
    prev_lanes: np.ndarray,
    continuing: np.ndarray,
    lights: np.ndarray | None,
    net: SumoNet,
) -> tuple[Event, ...]:
    """A `red_light` event per vehicle whose front entered a signalised junction lane between
    the previous step and this one while that link showed red. `lanes`, `prev_lanes` (M,) our
    lane indices now and at the previous step, `continuing` (M,) present at both, `lights`
    (T, G) LightState of every signal group at every step (None: no events)."""
    if lights is None or raw.step == 0 or lights.shape[1] == 0:
        return ()
    group = np.where(lanes >= 0, net.entry_group[np.maximum(lanes, 0)], -1)
    entered = continuing & (lanes != prev_lanes) & (group >= 0)
    red = entered & (lights[raw.step - 1, np.maximum(group, 0)] == LightState.RED)
    return tuple(
        Event(
            step=raw.step,
            t_s=raw.t_s,
            kind=EventKind.RED_LIGHT,
            actor=int(raw.ids[r]),
            x=float(raw.x_front_m[r]),
            y=float(raw.y_front_m[r]),
            detail=f"tl {net.signal_links[group[r]]['tl']} lane {raw.lanes[r]}",
        )
        for r in np.flatnonzero(red)
    )


def collision_events(
    step: int,
    t_s: float,
    states: ActorStates,
    records: Sequence[tuple[int, int, SumoCollision]],
) -> tuple[Event, ...]:
    """One `collision` event per SUMO record of this step (collider, victim as our ids), at the
    collider's front bumper, or the pair's midpoint when SUMO wrote no position."""
    out = []
    for a, b, c in records:
        x, y = c.x_m, c.y_m
        if not np.isfinite(x):
            rows = [r for r in (states.index_of(a), states.index_of(b)) if r >= 0]
            x = float(np.mean(states.x[rows])) if rows else 0.0
            y = float(np.mean(states.y[rows])) if rows else 0.0
        out.append(
            Event(
                step=step,
                t_s=t_s,
                kind=EventKind.COLLISION,
                actor=a,
                other=b,
                x=float(x),
                y=float(y),
                detail=f"sumo type={c.kind} lane={c.lane}",
            )
        )
    return tuple(out)
