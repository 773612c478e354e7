"""The closed form of `exact_pair_rho` for two standing rows (no speed, an acceleration that
cannot start them: `kernels.exact_parts.standing`), against shapely.

Neither footprint ever moves, so rho = area(A cap B) * (t_end - t0), the window's horizon rule
unchanged (a standing row's reaction time still counts towards its claimed stop time). The
kernel takes the rest-phase branch for these pairs instead of the quadrature of a reaction phase
in which nothing moves; here the answer is the shapely area of the two boxes at their poses
(`procedure.poses` at tau = 0, the numpy face of the claim) times the window, on random
overlapping, touching and disjoint pairs, brake-straight and brake-along-lane (crossroad lanes,
off-centre and rotated against the lane, the turn connector included).
"""

from __future__ import annotations

import numpy as np
import shapely
from _sff_roads import make_states

from sffaudit.sff import SffConfig, procedure_rows
from sffaudit.sff.claims import end_time, rect_corners
from sffaudit.sff.kernels.claims import lane_args
from sffaudit.sff.kernels.exact import exact_pair_rho
from sffaudit.sff.lanes import frame_pose
from sffaudit.sff.procedure import poses


def _standing_pair(lanes, rng, procedure: str):
    """Two standing cars near each other on random lanes of the crossroad (accel 0 or < 0)."""
    lane = rng.integers(0, 7, 2)
    s = rng.uniform(0.0, 1.0, 2) * lanes.length_m[lane]
    d = rng.uniform(-0.8, 0.8, 2)
    x, y, h = frame_pose(lanes, lane, s, d)
    x[1], y[1] = x[0] + rng.uniform(-5.0, 5.0), y[0] + rng.uniform(-3.0, 3.0)
    yaw = h + rng.uniform(-0.6, 0.6, 2)
    accel = np.where(rng.random(2) < 0.5, 0.0, -rng.uniform(0.1, 3.0, 2))
    states = make_states(x, y, yaw, np.zeros(2), accel, lane)
    cfg = SffConfig(procedure=procedure, reaction_s=float(rng.uniform(0.0, 1.0)),
                    margin_m=float(rng.uniform(0.0, 0.4)), tail_s=float(rng.uniform(0.2, 2.0)))
    rows, lt = procedure_rows(states, lanes, cfg, brake_mps2=np.array([6.0, 8.0]), t0_s=0.0)
    return rows, lt, cfg


def _shapely_area(rows, lt, cfg) -> float:
    cx, cy, cyaw = poses(rows, lt, cfg.blend_m, np.zeros((2, 1)))
    box = [shapely.polygons(rect_corners(cx[i], cy[i], cyaw[i], rows.half_len[i:i + 1],
                                         rows.half_wid[i:i + 1]))[0] for i in range(2)]
    return float(shapely.area(shapely.intersection(box[0], box[1])))


def test_standing_pairs_are_area_times_window(lanes):
    rng = np.random.default_rng(11)
    n_pos = {"brake-straight": 0, "brake-along-lane": 0}
    for trial in range(240):
        procedure = ("brake-straight", "brake-along-lane")[trial % 2]
        rows, lt, cfg = _standing_pair(lanes, rng, procedure)
        end = float(end_time(rows.stop_t_s[0], rows.stop_t_s[1], 0.0, cfg))
        rho, t_worst = exact_pair_rho(rows.kernel_rows, lane_args(lt), np.array([0]),
                                      np.array([1]), np.zeros(1), np.array([end]),
                                      cfg.blend_m, cfg.quad_rel_tol)
        ref = _shapely_area(rows, lt, cfg) * end
        assert abs(rho[0] - ref) <= 1e-9 * ref + 1e-12, (trial, procedure, rho[0], ref)
        assert np.isnan(t_worst[0]) == (rho[0] == 0.0)
        n_pos[procedure] += ref > 0
    assert min(n_pos.values()) >= 30, n_pos  # the closed form is exercised on both paths


def test_reaction_time_of_a_standing_pair_only_lengthens_the_window(lanes):
    """A standing row's reaction time moves no footprint: the potential grows with the window
    (stop time = reaction time, plus the tail), at the same area."""
    rng = np.random.default_rng(3)
    rows, lt, cfg = _standing_pair(lanes, rng, "brake-along-lane")
    while _shapely_area(rows, lt, cfg) == 0.0:
        rows, lt, cfg = _standing_pair(lanes, rng, "brake-along-lane")
    area = _shapely_area(rows, lt, cfg)
    for reaction_s in (0.0, 0.35, 1.7):
        c = SffConfig(procedure=cfg.procedure, reaction_s=reaction_s, margin_m=cfg.margin_m,
                      tail_s=cfg.tail_s)
        states = make_states(rows.x, rows.y, rows.yaw, rows.v, np.zeros(2), rows.lane)
        r, t = procedure_rows(states, lanes, c, brake_mps2=rows.brake_mps2, t0_s=0.0)
        end = float(end_time(r.stop_t_s[0], r.stop_t_s[1], 0.0, c))
        assert end == reaction_s + c.tail_s
        rho, _ = exact_pair_rho(r.kernel_rows, lane_args(t), np.array([0]), np.array([1]),
                                np.zeros(1), np.array([end]), c.blend_m, c.quad_rel_tol)
        assert abs(rho[0] - area * end) <= 1e-9 * area * end
