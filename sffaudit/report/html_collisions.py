"""The collisions section of `report.html`: the blame verdicts as a table and, for a drive
without an ego, one picture per collision centred on the contact, with both vehicles
highlighted and their claimed sets (with an ego, the ego's collisions are pictured among the
moments, beside the ego's decision).

Vehicles are written with the drive's own ids (`actors.vehicle_id`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import partial
from typing import TYPE_CHECKING

from sffaudit.log.findings import Collision
from sffaudit.report.actors import relabel, vehicle_id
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
MAX_COLLISION_SCENES = 60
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
    parts.append("</section>")
    return "".join(parts)
