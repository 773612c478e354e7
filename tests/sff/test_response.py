"""The closed-form responses of `sffaudit.sff.response` on a straight lane."""

from __future__ import annotations

import numpy as np

from sffaudit.sff import build_lane_table
from sffaudit.sff.procedure import build_rows, poses
from sffaudit.sff.response import lateral_targets_m, rollout
from tests.audit.scenes import straight_road


def _rows(lanes, d0: float, reaction_s: float):
    one = np.ones(1)
    return build_rows(
        x=0.0 * one, y=d0 * one, yaw=0.0 * one, v=10.0 * one, a=0.0 * one, length_m=4.7 * one,
        width_m=1.85 * one, lane=np.zeros(1, np.int64), t0_s=0.0 * one,
        reaction_s=reaction_s * one, brake_mps2=8.0 * one, margin_m=0.0, along_lane=True,
        lanes=lanes,
    )


def test_procedure_rollout_is_the_procedure_and_stops_at_the_braking_distance() -> None:
    lanes = build_lane_table(straight_road())
    rows = _rows(lanes, 0.4, 0.5)
    tau = np.linspace(0.0, 4.0, 81)[None, :]
    x, y, yaw, v = rollout(rows, lanes, tau, blend_m=4.0)
    px, py, pyaw = poses(rows, lanes, 4.0, tau)
    assert np.allclose(x, px) and np.allclose(y, py) and np.allclose(yaw, pyaw)
    assert abs(x[0, -1] - (10.0 * 0.5 + 100.0 / 16.0)) < 1e-9  # v r + v^2 / (2 b)
    assert v[0, -1] == 0.0


def test_brake_reaches_its_lateral_target_inside_the_lane() -> None:
    road = straight_road()
    lanes = build_lane_table(road)
    rows = _rows(lanes, 0.0, 0.0)
    targets = lateral_targets_m(rows, road.width_m[rows.lane], np.array([1.85]))[0]
    assert np.allclose(targets, [0.0, 0.825, -0.825])  # (3.5 - 1.85) / 2 either side
    tau = np.linspace(0.0, 3.0, 61)[None, :]
    for d_t in targets:
        x, y, _, v = rollout(rows, lanes, tau, blend_m=4.0, lateral_m=np.array([d_t]),
                             steer_blend_m=2.0)
        sigma = x[0, -1]
        assert abs(sigma - 6.25) < 1e-9  # full braking at once: v^2 / (2 b)
        assert abs(y[0, -1] - d_t * (1.0 - np.exp(-sigma / 2.0))) < 1e-9
        assert np.all(np.abs(y) <= 0.825 + 1e-9)
