"""Collisions of a log: the geometric contacts the audit finds itself (oriented-box overlap of
the logged states), merged with the collision events the log reports."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from sffaudit.audit.geometry import contact_onsets, detect_contacts
from sffaudit.errors import LogFormatError
from sffaudit.log.findings import Collision
from sffaudit.log.types import StateSeries

IMPACT_ROWS = 1  # the impact depth is the deepest overlap of an episode's first 1 + this rows
MAX_CONTACT_EPISODES = 10_000
"""At most this many pair contact episodes per log. A real drive has a handful (a 5000-step
benchmark run ends at the ego's first collision; the SUMO fixture has 7); tens of thousands are
vehicles stacked on each other (1,000 on one spot are 499,500 episodes), which a per-collision
blame and avoidability cannot audit in bounded time: such a log is refused."""
MAX_CONTACT_PAIR_STEPS = 100_000
"""At most this many overlapping pair-steps per log (the sum of the episodes' durations). A
real collision overlaps for a few steps (SUMO's `--collision.action warn` drives on through a
few dozen): measured 0-240 in 5000-step benchmark runs (NPC-NPC contacts included), 1 in a
`none` run (it ends at its crash), 56 in the SUMO fixture (7 collisions). 51 cars stacked on
one spot for 60 steps are 76,500 and audited; for 300 steps (382,500, the issue's finding 16)
the log is refused in about 3 s, before the SFF stage, whose pair tables grow with them (about
400 B per pair-step: 382,500 of them took an audit over 500 MB in a fresh install)."""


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

    Every log collision event of a pair that falls within one of its geometric contact
    episodes (extended by `match_steps` steps on both sides) is that collision, dated at the
    earlier of the two; several records of one episode are one collision. `penetration_m` is
    the deepest overlap over the episode's first `IMPACT_ROWS` + 1 rows: the depth of the
    impact, not of the bodies passing through each other afterwards (SUMO with
    `--collision.action warn` lets them drive on). Touching without penetration beyond
    `min_penetration_m` anywhere in its episode (grazing corners) is not a collision unless the
    log reports one there. More than `MAX_CONTACT_EPISODES` episodes or
    `MAX_CONTACT_PAIR_STEPS` overlapping pair-steps: `LogFormatError`.
    """
    contacts = detect_contacts(series, 0.0, max_contacts=MAX_CONTACT_PAIR_STEPS)
    if contacts["row"].size > MAX_CONTACT_PAIR_STEPS:
        raise LogFormatError(
            f"more than {MAX_CONTACT_PAIR_STEPS:,} overlapping vehicle pair-steps: vehicles "
            "stacked on each other for long, not a drive the audit can judge (a real "
            "collision overlaps for a few steps)"
        )
    onsets = contact_onsets(contacts)
    if len(onsets["row"]) > MAX_CONTACT_EPISODES:
        raise LogFormatError(
            f"{len(onsets['row']):,} vehicle contact episodes (more than "
            f"{MAX_CONTACT_EPISODES:,}): vehicles overlap en masse, not a drive the audit can "
            "judge collision by collision"
        )
    depth = _impact_depth(series, contacts, onsets, IMPACT_ROWS)
    # pair -> [row, step, penetration_m, source, last_step, deepest_m] of each contact episode
    found: dict[tuple[int, int], list[list[Any]]] = {}
    for r, last, a, b, pen, deepest in zip(
        onsets["row"],
        onsets["last_row"],
        onsets["a"],
        onsets["b"],
        depth,
        onsets["penetration_m"],
        strict=True,
    ):
        ia, ib = int(series.ids[a]), int(series.ids[b])
        key = (min(ia, ib), max(ia, ib))
        found.setdefault(key, []).append(
            [int(r), int(series.steps[r]), float(pen), "geometry", int(series.steps[last]), deepest]
        )
    if not log_events.empty:
        coll = log_events[log_events["kind"] == "collision"]
        for step, a, b in zip(coll["step"], coll["actor"], coll["other"], strict=True):
            key, step = (int(min(a, b)), int(max(a, b))), int(step)
            hits = [
                c for c in found.get(key, []) if c[1] - match_steps <= step <= c[4] + match_steps
            ]
            if hits:
                c = min(hits, key=lambda h: abs(h[1] - step))
                c[3] = "both" if c[3] != "log" else "log"
                if step < c[1]:
                    c[0], c[1] = int(np.searchsorted(series.steps, step)), step
                continue
            row = int(min(np.searchsorted(series.steps, step), series.n_steps - 1))
            found.setdefault(key, []).append([row, step, float("nan"), "log", step, 0.0])
    out = []
    for (ia, ib), items in found.items():
        ca, cb = series.column(ia), series.column(ib)
        for r, step, pen, source, _last, deepest in items:
            if source == "geometry" and not deepest > min_penetration_m:
                continue  # grazing: touching boxes nobody reported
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


def _impact_depth(
    series: StateSeries,
    contacts: dict[str, np.ndarray],
    onsets: dict[str, np.ndarray],
    first_rows: int,
) -> np.ndarray:
    """Deepest penetration [m] (E,) of each episode over its rows onset .. onset + first_rows."""
    if onsets["row"].size == 0:
        return np.zeros(0)
    n = np.int64(series.n_actors)
    pair = contacts["a"].astype(np.int64) * n + contacts["b"]
    ep_pair = onsets["a"].astype(np.int64) * n + onsets["b"]
    order = np.lexsort((contacts["row"], pair))
    pair_s, row_s, pen_s = pair[order], contacts["row"][order], contacts["penetration_m"][order]
    # episode of each contact: the last onset of its pair at or before its row
    ep_order = np.lexsort((onsets["row"], ep_pair))
    ep_key = np.stack([ep_pair[ep_order], onsets["row"][ep_order]], axis=1)
    idx = (
        np.searchsorted(
            ep_key[:, 0] * (series.n_steps + 1) + ep_key[:, 1],
            pair_s * (series.n_steps + 1) + row_s,
            side="right",
        )
        - 1
    )
    ep = ep_order[idx]
    early = row_s <= onsets["row"][ep] + first_rows
    out = np.zeros(onsets["row"].size)
    np.maximum.at(out, ep[early], pen_s[early])
    return out
