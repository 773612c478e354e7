"""The audit's findings as typed records: what the audit hands to its readers (the metrics, the
reports, the rerun export). They sit in the data contract beside the log's own types so that the
metrics, which the audit calls, read them without importing the audit.

Each record is frozen and has `to_dict()`, the JSON form written to events.json (field order as
written, lists for tuples).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class AuditEvent:
    """One event of the audit: a logged event (`kind` as on `/sim/events`) or a derived SOTIF
    triggering condition (`kind` "trigger", the condition in `tags`). step, t_s [s]; actor, other:
    actor ids (-1 if n/a); x, y where it happened [m]; detail: free text."""

    step: int
    t_s: float
    kind: str
    actor: int
    other: int = -1
    x: float = 0.0
    y: float = 0.0
    detail: str = ""
    tags: tuple[str, ...] = ()

    def involves(self, actor_id: int) -> bool:
        return actor_id in (self.actor, self.other)

    def to_dict(self) -> dict[str, Any]:
        return {
            "step": self.step,
            "t_s": self.t_s,
            "kind": self.kind,
            "actor": self.actor,
            "other": self.other,
            "x": self.x,
            "y": self.y,
            "detail": self.detail,
            "tags": list(self.tags),
        }


@dataclass(frozen=True)
class Violation:
    """How one actor of a collision kept its SFF constraint against the other in the blame
    window: first_step it left it (None if it never did), min_margin over the window [m^2 s/s]
    (0 when the pair had no positive potential), steps: how many steps it was violated."""

    first_step: int | None
    min_margin: float
    steps: int

    def to_dict(self) -> dict[str, Any]:
        return {"first_step": self.first_step, "min_margin": self.min_margin, "steps": self.steps}


@dataclass(frozen=True)
class Avoidability:
    """Could `actor` still have avoided a collision by `response`, against the logged others?

    response: "procedure" (its safety procedure) or "brake" (maximum braking at once, steering
    inside its lane; `sffaudit.sff.response`). first_step: the earliest start step examined
    (the analysis window, or the actor's spawn); last_step: the last start step from which the
    response leaves no contact with the other vehicle (None: from no step in the window);
    margin_m: the smallest box-to-box distance [m] that response then keeps (NaN if None);
    at_other_violation: whether the response started at the step the OTHER vehicle first left
    the SFF constraint still avoids the contact (None when the other never left it);
    open_steps: start steps without contact whose response was still moving when the
    comparison ended (3 s after the contact), not counted as avoiding.
    """

    actor: int
    response: str
    first_step: int
    last_step: int | None
    margin_m: float
    at_other_violation: bool | None = None
    open_steps: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "actor": self.actor,
            "response": self.response,
            "first_step": self.first_step,
            "last_step": self.last_step,
            "margin_m": self.margin_m,
            "at_other_violation": self.at_other_violation,
            "open_steps": self.open_steps,
        }


@dataclass(frozen=True)
class Collision:
    """One collision (a pair contact episode) with its blame verdict.

    Where and when: row (of the log's states), step, t_s [s], a_id < b_id, penetration_m (NaN
    when only the log reports it), x, y the midpoint [m], source "geometry" | "log" | "both".
    The verdict (`sffaudit.audit.blame`): geometric_class (nuPlan's taxonomy from A's view),
    violation_a / violation_b, red_light_runners, at_fault (actor ids), basis (what decided),
    verdict (one sentence), triggers (SOTIF tags of the conditions in the blame window),
    avoidability: one `Avoidability` per (actor, response) of the two vehicles
    (`sffaudit.audit.avoid`).
    """

    row: int
    step: int
    t_s: float
    a_id: int
    b_id: int
    penetration_m: float = float("nan")
    source: str = "geometry"
    x: float = 0.0
    y: float = 0.0
    geometric_class: str = ""
    violation_a: Violation | None = None
    violation_b: Violation | None = None
    red_light_runners: tuple[int, ...] = ()
    at_fault: tuple[int, ...] = ()
    basis: str = ""
    verdict: str = ""
    triggers: tuple[str, ...] = ()
    avoidability: tuple[Avoidability, ...] = ()

    def avoid(self, actor_id: int, response: str) -> Avoidability | None:
        """The `Avoidability` of `actor_id` by `response`, or None if not analysed."""
        for a in self.avoidability:
            if a.actor == actor_id and a.response == response:
                return a
        return None

    def involves(self, actor_id: int) -> bool:
        return actor_id in (self.a_id, self.b_id)

    def other(self, actor_id: int) -> int:
        """The other party of a collision that involves `actor_id`."""
        return self.b_id if self.a_id == actor_id else self.a_id

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (the key order of events.json)."""
        return {
            "row": self.row,
            "step": self.step,
            "penetration_m": self.penetration_m,
            "source": self.source,
            "t_s": self.t_s,
            "a_id": self.a_id,
            "b_id": self.b_id,
            "x": self.x,
            "y": self.y,
            "geometric_class": self.geometric_class,
            "violation_a": None if self.violation_a is None else self.violation_a.to_dict(),
            "violation_b": None if self.violation_b is None else self.violation_b.to_dict(),
            "red_light_runners": list(self.red_light_runners),
            "at_fault": list(self.at_fault),
            "basis": self.basis,
            "verdict": self.verdict,
            "triggers": list(self.triggers),
            "avoidability": [a.to_dict() for a in self.avoidability],
        }


__all__ = ["AuditEvent", "Avoidability", "Collision", "Violation"]
