"""Triggering conditions on a constructed log: a cut-in is measured along the lane, so a car
that changes into the ego's lane round a corner, far on along the lane but close in a straight
projection on the ego's heading, is not a cut-in."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sffaudit.audit import AuditConfig, audit_file
from sffaudit.log import Event, EventKind
from tests.audit.scenes import DT_S, _map, constant, write_scene


def corner_lane():
    """Lane 0: south along x = 0 from y = 100 to the corner at the origin, then west to
    x = -100 (a polyline, 200 m)."""
    south = np.stack([np.zeros(11), np.linspace(100, 0, 11)], 1)
    west = np.stack([np.linspace(-10, -100, 10), np.zeros(10)], 1)
    return _map([np.concatenate([south, west])], left=[-1], right=[-1], stops=[], n_signals=0)


def test_cut_in_is_measured_along_the_lane(tmp_path: Path) -> None:
    # ego at (0, 30) facing south; #1 changes in 20 m ahead on the straight part; #2 changes in
    # round the corner at (-60, 0): 30 m ahead along the ego's heading, 90 m along the lane
    south, west = -np.pi / 2, np.pi
    actors = [constant(0.0, 30.0, south, 0.0), constant(0.0, 10.0, south, 0.0),
              constant(-60.0, 0.0, west, 0.0)]  # fmt: skip

    def events(k: int, st) -> list[Event]:
        if k != 5:
            return []
        return [Event(k, k * DT_S, EventKind.LANE_CHANGE, a, x=float(st.x[a]), y=float(st.y[a]),
                      detail="1->0") for a in (1, 2)]  # fmt: skip

    log = write_scene(tmp_path / "corner.mcap", corner_lane(), actors, [0, 0, 0], 20,
                      events=events)  # fmt: skip
    result = audit_file(log, AuditConfig(rss=False))
    cuts = [e for e in result.events if e.kind == "trigger" and "cut_in" in e.tags]
    assert [(e.actor, e.step) for e in cuts] == [(1, 5)]
    assert "cut in 20.0 m ahead" in cuts[0].detail
