"""Collisions of a log: the geometric contacts the audit finds itself (oriented-box overlap of
the logged states), merged with the collision events the log reports."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from sffaudit.audit.geometry import contact_onsets, detect_contacts
from sffaudit.log.types import StateSeries


def find_collisions(
    series: StateSeries,
    log_events: pd.DataFrame,
    *,
    min_penetration_m: float = 0.02,
    match_steps: int = 2,
) -> list[dict[str, Any]]:
    """One dict per collision (pair contact episode): step, row, t_s, a_id, b_id (a < b),
    penetration_m, x, y (midpoint), source "geometry" | "log" | "both".

    A log collision event and a geometric contact onset of the same pair within `match_steps`
    steps are one collision, dated at the earlier of the two. Touching without penetration
    beyond `min_penetration_m` (grazing corners) is not a collision.
    """
    onsets = contact_onsets(detect_contacts(series, min_penetration_m))
    found: dict[tuple[int, int], list[dict[str, Any]]] = {}
    for r, a, b, pen in zip(
        onsets["row"], onsets["a"], onsets["b"], onsets["penetration_m"], strict=True
    ):
        ia, ib = int(series.ids[a]), int(series.ids[b])
        key = (min(ia, ib), max(ia, ib))
        found.setdefault(key, []).append(
            {
                "row": int(r),
                "step": int(series.steps[r]),
                "penetration_m": float(pen),
                "source": "geometry",
            }
        )
    if not log_events.empty:
        coll = log_events[log_events["kind"] == "collision"]
        for step, a, b in zip(coll["step"], coll["actor"], coll["other"], strict=True):
            key = (int(min(a, b)), int(max(a, b)))
            hits = [c for c in found.get(key, []) if abs(c["step"] - int(step)) <= match_steps]
            if hits:
                for c in hits:
                    c["source"] = "both"
                    if int(step) < c["step"]:
                        c["step"] = int(step)
                        c["row"] = int(np.searchsorted(series.steps, step))
                continue
            row = int(min(np.searchsorted(series.steps, step), series.n_steps - 1))
            found.setdefault(key, []).append(
                {"row": row, "step": int(step), "penetration_m": float("nan"), "source": "log"}
            )
    out = []
    for (ia, ib), items in found.items():
        ca, cb = series.column(ia), series.column(ib)
        for c in items:
            r = c["row"]
            out.append(
                {
                    **c,
                    "t_s": float(series.t_s[r]),
                    "a_id": ia,
                    "b_id": ib,
                    "x": float(0.5 * (series.x[r, ca] + series.x[r, cb])),
                    "y": float(0.5 * (series.y[r, ca] + series.y[r, cb])),
                }
            )
    return sorted(out, key=lambda c: (c["step"], c["a_id"], c["b_id"]))
