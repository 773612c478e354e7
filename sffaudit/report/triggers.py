"""The ego's SOTIF triggering conditions (ISO 21448) in the report: readable names, the rows of
`trace.md`'s table and `report.html`'s section with a picture of each condition's scene.

A triggering condition is an audit event of kind "trigger" (`sffaudit.audit.triggers`): the
other actor in `actor`, the ego in `other`, the condition in `tags`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from sffaudit.log.findings import AuditEvent
from sffaudit.report.actors import actor_name, relabel
from sffaudit.report.fmt import fmt_num
from sffaudit.report.html_parts import esc

if TYPE_CHECKING:
    from sffaudit.audit.result import AuditResult
    from sffaudit.report.html_moments import SceneMaker

TRIGGER_LABELS = {
    "red_light_runner": "red-light runner",
    "cut_in": "cut-in",
    "forced_lane_change": "forced lane change",
    "sudden_braking_ahead": "sudden braking ahead",
    "junction_conflict": "junction conflict",
}
# Pictures are drawn for at most this many conditions (the first ones); all are listed.
MAX_TRIGGER_SCENES = 12


def ego_triggers(result: AuditResult) -> list[AuditEvent]:
    """The triggering conditions that concern the ego (all of them without an ego), by step."""
    ego_id = int(result.log.meta.ego_id)
    return [e for e in result.events if e.kind == "trigger" and (ego_id < 0 or e.involves(ego_id))]


def condition_name(event: AuditEvent) -> str:
    """The readable name of a trigger's condition(s)."""
    return ", ".join(TRIGGER_LABELS.get(t, t.replace("_", " ")) for t in event.tags) or "trigger"


def trigger_rows(result: AuditResult, triggers: Sequence[AuditEvent]) -> list[list[str]]:
    """Unescaped table rows: step, t [s], condition, actor, detail."""
    meta, states = result.log.meta, result.log.states
    return [
        [
            str(e.step),
            fmt_num(e.t_s),
            condition_name(e),
            actor_name(meta, states, e.actor),
            relabel(e.detail, meta),
        ]
        for e in triggers
    ]


def triggers_section(result: AuditResult, maker: SceneMaker) -> str:
    """`report.html`'s section: one card per condition (the first MAX_TRIGGER_SCENES with the
    scene of the ego and the actor and their claimed sets), the rest as a table."""
    triggers = ego_triggers(result)
    head = f"<section id='triggers'><h2>Triggering conditions ({len(triggers)})</h2>"
    if not triggers:
        return head + "<p class='muted'>No triggering condition was found.</p></section>"
    cards = []
    rows = trigger_rows(result, triggers)
    for e, row in zip(triggers[:MAX_TRIGGER_SCENES], rows, strict=False):
        ego_id = int(result.log.meta.ego_id)
        drawn = maker.draw(e.step, (ego_id, e.actor) if ego_id >= 0 else (e.actor, e.other))
        picture = (
            f"<div><img alt='scene at step {e.step}' src='{drawn[0]}'>"
            f"<div class='muted'>{drawn[1]}</div></div>"
            if drawn is not None
            else "<div class='muted'>no picture (step not in the log)</div>"
        )
        cards.append(
            "<div class='moment'>" + picture + "<div>"
            f"<h3><span class='tag trigger'>{esc(row[2])}</span> step {esc(row[0])}, "
            f"t = {esc(row[1])} s</h3>"
            f"<div><b>actor:</b> {esc(row[3])}</div><div>{esc(row[4])}</div></div></div>"
        )
    rest = ""
    if len(triggers) > MAX_TRIGGER_SCENES:
        from sffaudit.report.html_parts import table

        rest = (
            f"<p class='muted'>{len(triggers) - MAX_TRIGGER_SCENES} more, without pictures:</p>"
            + table(
                ("step", "t [s]", "condition", "actor", "detail"),
                rows[MAX_TRIGGER_SCENES:],
                num_cols=(0, 1),
            )
        )
    return head + "".join(cards) + rest + "</section>"
