"""The collisions section of `report.html`: the blame verdicts as a table and, for a drive
without an ego, one picture per collision centred on the contact, with both vehicles
highlighted and their claimed sets (with an ego, the ego's collisions are pictured among the
moments, beside the ego's decision); for every drive one picture per collision of the logged
paths beside each vehicle's safety procedure from its last avoidable step (`avoid_picture`).

Vehicles are written with the drive's own ids (`actors.vehicle_id`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import partial
from typing import TYPE_CHECKING

import numpy as np

from sffaudit.log.findings import Collision
from sffaudit.report.actors import relabel, vehicle_id
from sffaudit.report.avoid_picture import PathSet, side_by_side_png
from sffaudit.report.fmt import (
    NA,
    avoid_text,
    fault_text,
    first_violator,
    fmt_num,
    margin_text,
)
from sffaudit.report.html_parts import esc, table

if TYPE_CHECKING:
    from sffaudit.audit.result import AuditResult
    from sffaudit.report.html_moments import SceneMaker

# Pictures are drawn for at most this many collisions (the first ones); all are in the table.
# 24 pictures are two screens of a report; drawing them costs about 0.1 s each (matplotlib),
# so a log of stacked cars (50 collisions) no longer spends 7 s on pictures nobody scrolls to.
MAX_COLLISION_SCENES = 24
CLOSE_UP_HALF_WINDOW_M = 22.0  # half the width of a collision picture [m]
VERDICT_HEADER = (
    "step",
    "t [s]",
    "vehicles",
    "geometric class",
    "at fault",
    "first violator",
    "violation margins",
    "avoidable until",
    "basis",
    "verdict",
)


def verdict_rows(result: AuditResult) -> list[tuple[object, ...]]:
    """Unescaped rows of `VERDICT_HEADER`, one per collision, vehicles by the drive's ids."""
    meta = result.log.meta
    name = partial(vehicle_id, meta)
    return [
        (
            c.step,
            fmt_num(c.t_s),
            f"{name(c.a_id)} / {name(c.b_id)}",
            c.geometric_class or NA,
            fault_text(c.at_fault, name),
            first_violator(c, name),
            margin_text(c, name),
            avoid_text(c, name),
            c.basis or NA,
            relabel(c.verdict, meta),
        )
        for c in result.collisions
    ]


def _centre(c: Collision) -> tuple[float, float] | None:
    """The contact point [m] when the audit has one."""
    if c.x is None or c.y is None or not (math.isfinite(c.x) and math.isfinite(c.y)):
        return None
    return float(c.x), float(c.y)


def collision_cards(
    result: AuditResult, maker: SceneMaker, collisions: Sequence[Collision]
) -> list[str]:
    """One card per collision: the picture centred on it and the verdict (HTML)."""
    meta = result.log.meta
    name = partial(vehicle_id, meta)
    cards = []
    for c in collisions:
        drawn = maker.draw(c.step, (c.a_id, c.b_id), _centre(c), CLOSE_UP_HALF_WINDOW_M)
        picture = (
            f"<div><img alt='collision at step {c.step}' src='{drawn[0]}'>"
            f"<div class='muted'>{drawn[1]}</div></div>"
            if drawn is not None
            else "<div class='muted'>no picture (step not in the log)</div>"
        )
        depth = (
            f"; penetration {fmt_num(c.penetration_m)} m"
            if c.penetration_m is not None and math.isfinite(c.penetration_m)
            else ""
        )
        cards.append(
            "<div class='moment collision-card'>" + picture + "<div>"
            f"<h3><span class='tag collision'>collision</span> {esc(name(c.a_id))} and "
            f"{esc(name(c.b_id))}, step {c.step}, t = {esc(fmt_num(c.t_s))} s</h3>"
            f"<div><b>at fault:</b> {esc(fault_text(c.at_fault, name))} "
            f"({esc(c.basis or NA)}); geometric class {esc(c.geometric_class or NA)}"
            f"{esc(depth)}; source {esc(c.source)}</div>"
            f"<div class='rationale'>{esc(relabel(c.verdict, meta))}</div></div></div>"
        )
    return cards


def _avoid_picture(result: AuditResult, c: Collision) -> str | None:
    """PNG data URI: the logged paths of both vehicles beside, for each vehicle that could
    still avoid the contact, its safety procedure from its last avoidable step (the other
    replaying the log), boxes at the logged contact; None without an analysis."""
    from sffaudit.audit.avoid import response_path
    from sffaudit.audit.run import sff_config_for

    if not c.avoidability:
        return None
    log, s = result.log, result.log.states
    ca, cb = s.column(c.a_id), s.column(c.b_id)
    avoid = [c.avoid(x, "procedure") for x in (c.a_id, c.b_id)]
    starts = [int(np.searchsorted(s.steps, a.last_step)) for a in avoid if a and a.last_step
              is not None]
    lo = max(0, min([*starts, c.row - 40]) - 5)
    rows = np.arange(lo, min(s.n_steps, c.row + 21))

    def logged(col: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ok = s.valid[rows, col]
        return tuple(np.where(ok, getattr(s, f)[rows, col], np.nan) for f in ("x", "y", "yaw"))

    def size(col: int) -> tuple[float, float]:
        return float(s.length[c.row, col]), float(s.width[c.row, col])

    box = c.row - lo
    worlds = [PathSet([logged(ca), logged(cb)], [size(ca), size(cb)], box, "logged")]
    sff = sff_config_for(result.config)
    for (me, other, actor), a in zip(((ca, cb, c.a_id), (cb, ca, c.b_id)), avoid, strict=True):
        if a is None or a.last_step is None:
            continue
        start = int(np.searchsorted(s.steps, a.last_step))
        x, y, yaw = response_path(s, log.road_map, log.meta.specs, sff, me, start, rows)
        worlds.append(PathSet([(x, y, yaw), logged(other)], [size(me), size(other)], box,
                              f"#{actor}: procedure from step {a.last_step}"))
    return side_by_side_png(log.road_map, worlds, caption=f"collision at step {c.step}")


def avoid_cards(result: AuditResult, collisions: Sequence[Collision]) -> list[str]:
    """One picture per collision of logged and counterfactual paths (HTML)."""
    meta = result.log.meta
    name = partial(vehicle_id, meta)
    cards = []
    for c in collisions:
        uri = _avoid_picture(result, c)
        if uri is None:
            continue
        cards.append(
            f"<div class='moment'><img alt='avoidability at step {c.step}' src='{uri}'>"
            f"<div class='rationale'>{esc(avoid_text(c, name))}</div></div>"
        )
    return cards


def collisions_section(result: AuditResult, maker: SceneMaker) -> str:
    """The blame verdicts table and, without an ego, a picture per collision."""
    n = len(result.collisions)
    parts = [
        f"<section id='blame'><h2>Collisions and blame verdicts ({n})</h2>",
        table(VERDICT_HEADER, verdict_rows(result), num_cols=(0, 1)),
    ]
    if int(result.log.meta.ego_id) < 0 and n:
        shown = result.collisions[:MAX_COLLISION_SCENES]
        parts.append(
            "<h3>Each collision, centred on the contact</h3>"
            + "".join(collision_cards(result, maker, shown))
        )
        if n > len(shown):
            parts.append(f"<p class='muted'>{n - len(shown)} more collisions in the table.</p>")
    if n:
        parts.append(
            "<h3>Could it have been avoided? Logged paths and each vehicle's safety procedure "
            "from its last avoidable step</h3>"
            + "".join(avoid_cards(result, result.collisions[:MAX_COLLISION_SCENES]))
        )
        if n > MAX_COLLISION_SCENES:
            parts.append(f"<p class='muted'>Pictures of the first {MAX_COLLISION_SCENES}; the "
                         f"other {n - MAX_COLLISION_SCENES} collisions are in the table.</p>")
    parts.append("</section>")
    return "".join(parts)
