"""Timeline markers: which events become vertical lines, and in which colour."""

from __future__ import annotations

import numpy as np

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


def _steps(n=200, rho=None, accel=None):
    import numpy as np
    import pandas as pd

    t = np.arange(n) * 0.05
    return pd.DataFrame(
        {
            "t_s": t,
            "ego_speed_mps": 5 + np.sin(t),
            "ego_accel_mps2": np.cos(t) if accel is None else accel,
            "decision_nominal_mps2": np.cos(t) * 0.9,
            "ego_max_rho": np.zeros(n) if rho is None else rho,
            "ego_min_margin": np.full(n, np.nan),
        }
    )


def _overlap(a, b) -> bool:
    return not (a.x1 <= b.x0 or b.x1 <= a.x0 or a.y1 <= b.y0 or b.y1 <= a.y0)


def test_the_acceleration_legend_does_not_cover_the_trace():
    from sffaudit.report.timeline import timeline_figure

    fig = timeline_figure(_steps(), [])
    fig.canvas.draw()
    ax = fig.axes[1]
    legend = ax.get_legend()
    assert legend is not None and [t.get_text() for t in legend.get_texts()] == [
        "executed",
        "nominal (policy)",
    ]
    # the legend lies outside the panel's data area, so it covers no trace
    assert not _overlap(legend.get_window_extent(), ax.get_window_extent())


def test_an_all_zero_potential_gets_a_zero_based_axis_and_a_note():
    from sffaudit.report.timeline import timeline_figure

    fig = timeline_figure(_steps(), [])
    ax = fig.axes[2]
    assert ax.get_ylim() == (0.0, 1.0)  # not matplotlib's -0.05 .. 0.05
    assert "0 at every step" in [t.get_text() for t in ax.texts]
    fig = timeline_figure(_steps(rho=np.linspace(0.0, 4.0, 200)), [])
    lo, hi = fig.axes[2].get_ylim()
    assert lo == 0.0 and 4.0 < hi < 4.5


def test_an_empty_panel_says_no_data_and_draws_no_legend():
    import warnings

    from sffaudit.report.timeline import NO_DATA, timeline_figure

    nan = np.full(200, np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # matplotlib's empty-legend warning would raise
        fig = timeline_figure(_steps(accel=nan).assign(decision_nominal_mps2=nan), [])
    for k in (1, 3):  # acceleration (both series NaN) and margin (all NaN)
        ax = fig.axes[k]
        assert [t.get_text() for t in ax.texts] == [NO_DATA]
        assert ax.get_legend() is None and not ax.lines
    assert NO_DATA not in [t.get_text() for t in fig.axes[0].texts]
