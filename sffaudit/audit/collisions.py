"""Collisions of a log: the geometric contacts the audit finds itself (oriented-box overlap of
the logged states), merged with the collision events the log reports."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from sffaudit.audit.geometry import contact_onsets, detect_contacts
from sffaudit.log.findings import Collision
from sffaudit.log.types import StateSeries


def find_collisions(
    series: StateSeries,
    log_events: pd.DataFrame,
    *,
    min_penetration_m: float = 0.02,
    match_steps: int = 2,
) -> list[Collision]:
    """One `Collision` per pair contact episode, without a verdict yet (see `blame`), sorted by
    (step, a_id, b_id): row, step, t_s, a_id < b_id, penetration_m, x, y (midpoint), source
    "geometry" | "log" | "both".

    A log collision event and a geometric contact onset of the same pair within `match_steps`
    steps are one collision, dated at the earlier of the two. Touching without penetration
    beyond `min_penetration_m` (grazing corners) is not a collision.
    """
    onsets = contact_onsets(detect_contacts(series, min_penetration_m))
    # pair -> [row, step, penetration_m, source] of each contact found so far
    found: dict[tuple[int, int], list[list[Any]]] = {}
    for r, a, b, pen in zip(
        onsets["row"], onsets["a"], onsets["b"], onsets["penetration_m"], strict=True
    ):
        ia, ib = int(series.ids[a]), int(series.ids[b])
        key = (min(ia, ib), max(ia, ib))
        found.setdefault(key, []).append([int(r), int(series.steps[r]), float(pen), "geometry"])
    if not log_events.empty:
        coll = log_events[log_events["kind"] == "collision"]
        for step, a, b in zip(coll["step"], coll["actor"], coll["other"], strict=True):
            key = (int(min(a, b)), int(max(a, b)))
            hits = [c for c in found.get(key, []) if abs(c[1] - int(step)) <= match_steps]
            if hits:
                for c in hits:
                    c[3] = "both"
                    if int(step) < c[1]:
                        c[0], c[1] = int(np.searchsorted(series.steps, step)), int(step)
                continue
            row = int(min(np.searchsorted(series.steps, step), series.n_steps - 1))
            found.setdefault(key, []).append([row, int(step), float("nan"), "log"])
    out = []
    for (ia, ib), items in found.items():
        ca, cb = series.column(ia), series.column(ib)
        for r, step, pen, source in items:
            out.append(
                Collision(
                    row=r,
                    step=step,
                    t_s=float(series.t_s[r]),
                    a_id=ia,
                    b_id=ib,
                    penetration_m=pen,
                    source=source,
                    x=float(0.5 * (series.x[r, ca] + series.x[r, cb])),
                    y=float(0.5 * (series.y[r, ca] + series.y[r, cb])),
                )
            )
    return sorted(out, key=lambda c: (c.step, c.a_id, c.b_id))
