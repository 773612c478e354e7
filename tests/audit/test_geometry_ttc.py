"""The audit's per-step ego criticality sees crossing conflicts (box-to-box TTC)."""

from __future__ import annotations

import numpy as np
import pytest

from sffaudit.audit.geometry import ego_ttc
from sffaudit.log.types import StateSeries


def _crossing(n_steps: int = 60, dt_s: float = 0.05) -> StateSeries:
    """Ego (id 7) eastbound at 10 m/s from (-20, 0); actor 9 northbound at 10 m/s from
    (0, -25); actor 4 parked far away. Boxes 4 x 2 m."""
    t = np.arange(n_steps) * dt_s
    shape = (n_steps, 3)
    x = np.stack([-20 + 10 * t, np.zeros_like(t), np.full_like(t, 200.0)], 1)
    y = np.stack([np.zeros_like(t), -25 + 10 * t, np.full_like(t, 200.0)], 1)
    yaw = np.broadcast_to([0.0, np.pi / 2, 0.0], shape).copy()
    speed = np.broadcast_to([10.0, 10.0, 0.0], shape).copy()
    return StateSeries(
        steps=np.arange(n_steps), t_s=t, ids=np.array([7, 9, 4]), valid=np.ones(shape, bool),
        kind=np.zeros(shape, np.int8), x=x, y=y, yaw=yaw, speed=speed, accel=np.zeros(shape),
        steer=np.zeros(shape), length=np.full(shape, 4.0), width=np.full(shape, 2.0),
        lane=np.full(shape, -1, np.int32), flags=np.zeros(shape, np.uint32),
    )  # fmt: skip


def test_crossing_conflict_has_finite_ttc_down_to_zero() -> None:
    s = _crossing()
    out = ego_ttc(s, ego_col=0, horizon_s=10.0)
    t = s.t_s
    # side impact at t = 2.2 s (tests/metrics/test_criticality.py): TTC = 2.2 - t before it
    before = t < 2.2 - 1e-9
    assert out["min_ttc_s"][before] == pytest.approx(2.2 - t[before], abs=1e-9)
    assert np.all(out["ttc_actor"][before] == 9)
    contact = int(before.sum())  # the first step at or after 2.2 s: the boxes overlap
    assert out["min_ttc_s"][contact] == 0.0 and out["ttc_actor"][contact] == 9
    assert np.all(out["drac_mps2"][before] > 0)
    assert set(out) == {
        "min_ttc_s", "ttc_actor", "min_ttc_ca_s", "ttc_ca_actor", "min_thw_s", "thw_actor",
        "drac_mps2",
    }  # fmt: skip


def test_nothing_on_course_is_inf_with_no_actor() -> None:
    s = _crossing()
    s.x[:, 1] += 100.0  # the crossing car far to the east
    out = ego_ttc(s, ego_col=0, horizon_s=10.0)
    assert np.all(np.isinf(out["min_ttc_s"])) and np.all(out["ttc_actor"] == -1)
    assert np.all(out["drac_mps2"] == 0.0)
