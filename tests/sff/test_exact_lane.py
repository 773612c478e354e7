"""The along-lane part of `exact_pair_rho` (adaptive Gauss-Kronrod) and the early-out for
lane rows, on the crossroad (conftest `lanes`).

On a straight lane, an actor on the centre line heading along it moves exactly as under
brake-straight, so the adaptive rule must reproduce the exact event method; on the left-turn
connector it is checked against a dense composite rule on shapely areas of the poses from
`procedure.poses` (the numpy face of the same claim).
"""

from __future__ import annotations

import numpy as np
import shapely
from _sff_roads import make_states

from sffaudit.sff import SffConfig, procedure_rows
from sffaudit.sff.claims import end_time, rect_corners
from sffaudit.sff.kernels.claims import lane_args
from sffaudit.sff.kernels.exact import cannot_meet, exact_pair_rho
from sffaudit.sff.lanes import frame_pose
from sffaudit.sff.procedure import poses

BRAKE = np.array([4.0, 6.0])


def _rows(lanes, rng, kind: str, procedure: str, on_centre: bool):
    """Two actors: 'cross' (lane 0 west-east vs lane 3 south-north), 'follow' (lane 0), 'turn'
    (the first turns left onto lane 5 through connector 6)."""
    d = np.zeros(2) if on_centre else rng.uniform(-0.6, 0.6, 2)
    e = np.zeros(2) if on_centre else rng.uniform(-0.1, 0.1, 2)
    if kind == "follow":
        s_a = rng.uniform(5, 30)
        lane, s = np.array([0, 0]), np.array([s_a, s_a + rng.uniform(3, 25)])
    else:
        lane = np.array([0, 3])
        s = lanes.length_m[0] - rng.uniform(0, 14, 2)
    x, y, h = frame_pose(lanes, lane, s, d)
    v, a = rng.uniform(0.0, 13.0, 2), rng.uniform(-3.0, 2.0, 2)
    states = make_states(x, y, h + e, v, a, lane)
    cfg = SffConfig(procedure=procedure, reaction_s=float(rng.uniform(0, 0.8)),
                    margin_m=float(rng.uniform(0, 0.4)))
    paths = {0: np.array([0, 6, 5])} if kind == "turn" else None
    rows, lt = procedure_rows(states, lanes, cfg, brake_mps2=BRAKE, t0_s=0.0, paths=paths)
    end = np.array([float(end_time(rows.stop_t_s[0], rows.stop_t_s[1], 0.0, cfg))])
    return rows, lt, cfg, end


def _rho(rows, lt, cfg, end, rel_tol=1e-9):
    rho, tw = exact_pair_rho(rows.kernel_rows, lane_args(lt), np.array([0]), np.array([1]),
                             np.zeros(1), end, cfg.blend_m, rel_tol)
    return float(rho[0]), float(tw[0])


def _dense(rows, lt, cfg, end: float, n: int = 6001) -> float:
    """Composite trapezoid rule on n shapely areas over [0, end]."""
    t = np.linspace(0.0, end, n)
    cx, cy, cyaw = poses(rows, lt, cfg.blend_m, np.broadcast_to(t, (2, n)))
    box = [shapely.polygons(rect_corners(cx[i], cy[i], cyaw[i], np.full(n, rows.half_len[i]),
                                         np.full(n, rows.half_wid[i]))) for i in range(2)]
    area = shapely.area(shapely.intersection(box[0], box[1]))
    return float(np.sum(0.5 * (area[1:] + area[:-1]) * np.diff(t)))


def test_on_a_straight_lane_the_adaptive_rule_is_exact(lanes):
    rng = np.random.default_rng(5)
    n_pos = 0
    for trial in range(60):
        kind = ("cross", "follow")[trial % 2]
        seed = int(rng.integers(2**31))
        along = _rows(lanes, np.random.default_rng(seed), kind, "brake-along-lane", True)
        straight = _rows(lanes, np.random.default_rng(seed), kind, "brake-straight", True)
        assert along[0].along.all() and not straight[0].along.any()
        got, tw = _rho(*along)
        ref, _ = _rho(*straight)
        assert abs(got - ref) <= 1e-7 * ref + 1e-9, (trial, kind, got, ref)
        assert np.isnan(tw) == (got == 0)
        n_pos += ref > 0
    assert n_pos >= 8


def test_on_the_turn_it_matches_a_dense_rule(lanes):
    rng = np.random.default_rng(8)
    n_pos = 0
    for trial in range(24):
        kind = ("turn", "follow", "cross")[trial % 3]
        rows, lt, cfg, end = _rows(lanes, rng, kind, "brake-along-lane", False)
        got, _ = _rho(rows, lt, cfg, end)
        ref = _dense(rows, lt, cfg, float(end[0]))
        assert abs(got - ref) <= 1e-4 * ref + 1e-6, (trial, got, ref)
        n_pos += ref > 0
    assert n_pos >= 4


def test_a_loose_tolerance_stays_close(lanes):
    rng = np.random.default_rng(9)
    for _ in range(10):
        rows, lt, cfg, end = _rows(lanes, rng, "turn", "brake-along-lane", False)
        tight, _ = _rho(rows, lt, cfg, end, 1e-10)
        loose, _ = _rho(rows, lt, cfg, end, 1e-4)
        assert abs(tight - loose) <= 1e-3 * tight + 1e-9


def test_lane_early_out_is_sound(lanes):
    """Wherever the bound says the claims cannot meet, the dense rule finds no overlap."""
    rng = np.random.default_rng(10)
    n_pruned = 0
    for trial in range(120):
        rows, lt, cfg, end = _rows(lanes, rng, ("turn", "cross", "follow")[trial % 3],
                                   "brake-along-lane", False)
        skip = cannot_meet(rows.kernel_rows, lane_args(lt), np.array([0]), np.array([1]),
                           np.zeros(1), end, cfg.blend_m)[0]
        if skip:
            n_pruned += 1
            assert _dense(rows, lt, cfg, float(end[0]), 801) == 0.0
            assert _rho(rows, lt, cfg, end)[0] == 0.0
    assert n_pruned >= 10
