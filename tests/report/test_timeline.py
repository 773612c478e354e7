"""Timeline markers: which events become vertical lines, and in which colour."""

from __future__ import annotations

from sffaudit.log.findings import AuditEvent
from sffaudit.report.timeline import MARKER_COLORS, collect_markers, timeline_png


def test_markers_keep_ego_events_and_hard_brakes(result):
    ev = [*result.events, AuditEvent(step=10, t_s=0.5, kind="collision", actor=5, other=6)]
    markers = collect_markers(ev, result.collisions, result.moments, 0, 0.05)
    kinds = {m.kind for m in markers}
    assert kinds == {"collision", "red_light", "arrival", "hard_brake"}
    # the NPC-only collision at t=0.5 is not drawn; the ego's collision appears once
    assert [m.t_s for m in markers if m.kind == "collision"] == [10.0]
    assert MARKER_COLORS["collision"] == "#d62728" and MARKER_COLORS["arrival"] == "#2ca02c"


def test_without_ego_every_event_counts(result):
    ev = [AuditEvent(step=10, t_s=0.5, kind="red_light", actor=5)]
    markers = collect_markers(ev, [], [], -1, 0.05)
    assert [(m.kind, m.t_s) for m in markers] == [("red_light", 0.5)]


def test_timeline_is_a_png(result):
    assert timeline_png(result.steps, []).startswith("data:image/png;base64,")
