"""Triggering conditions reach the reviewer: report.html's section (with a scene picture),
the timeline's marker and trace.md's table, with every log string escaped."""

from __future__ import annotations

import dataclasses

from sffaudit.log.findings import AuditEvent
from sffaudit.report.html_report import render_html
from sffaudit.report.timeline import collect_markers
from sffaudit.report.trace_md import render_trace
from sffaudit.report.triggers import ego_triggers


def _with_triggers(result):
    ego = int(result.log.meta.ego_id)
    s = result.log.states
    other = int(next(i for i in s.ids if int(i) != ego))
    k = s.n_steps // 2
    trig = AuditEvent(
        step=int(s.steps[k]),
        t_s=float(s.t_s[k]),
        kind="trigger",
        actor=other,
        other=ego,
        x=0.0,
        y=0.0,
        detail="#x <b>cut</b> in",
        tags=("cut_in",),
    )
    unrelated = dataclasses.replace(trig, actor=other, other=-1, tags=("sudden_braking_ahead",))
    return dataclasses.replace(result, events=[*result.events, trig, unrelated]), trig


def test_the_ego_triggers_are_listed_with_a_picture_and_marked(result):
    res, trig = _with_triggers(result)
    assert ego_triggers(res) == [trig]  # the one without the ego is not the ego's
    page = render_html(res, {}, "test")
    section = page[page.index("<section id='triggers'>") :]
    section = section[: section.index("</section>")]
    assert "Triggering conditions (1)" in section
    assert "cut-in" in section and f"step {trig.step}" in section
    assert "<img alt='scene at step" in section
    assert "<b>cut</b>" not in section and "&lt;b&gt;cut&lt;/b&gt;" in section
    markers = collect_markers(res.events, [], [], int(res.log.meta.ego_id), res.log.dt_s)
    assert any(m.kind == "trigger" for m in markers)
    trace = render_trace(res)
    assert "## Triggering conditions (1)" in trace and "cut-in" in trace
    assert "<b>" not in trace


def test_no_trigger_says_so(result):
    res = dataclasses.replace(result, events=[e for e in result.events if e.kind != "trigger"])
    assert "No triggering condition was found." in render_html(res, {}, "test")
    assert "No triggering condition was found." in render_trace(res)
