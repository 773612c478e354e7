"""The early-out of `exact_pair_rho` is sound: whenever `cannot_meet` says two brake-straight
claims cannot meet, the independent oracle's potential is exactly 0."""

from __future__ import annotations

import exact_oracle as oracle
import numpy as np
from exact_cases import FAMILIES, cases

from sffaudit.sff import SffConfig
from sffaudit.sff.claims import end_time
from sffaudit.sff.exact import box_rows
from sffaudit.sff.kernels.claims import lane_args
from sffaudit.sff.kernels.exact import cannot_meet, exact_pair_rho


def test_cannot_meet_implies_zero():
    rng = np.random.default_rng(12)
    n_pruned = n_kept_zero = n_kept_pos = 0
    for fam in FAMILIES:
        for a, b, r, m in cases(fam, 80, seed=13):
            shift = rng.uniform(0, 45) * np.array([np.cos(th := rng.uniform(0, 6.3)),
                                                   np.sin(th)])
            b = {**b, "x_m": b["x_m"] + shift[0], "y_m": b["y_m"] + shift[1]}
            cfg = SffConfig(procedure="brake-straight", reaction_s=r, margin_m=m)
            rows = box_rows(a, b, cfg)
            end = np.array([float(end_time(rows.stop_t_s[0], rows.stop_t_s[1], 0.0, cfg))])
            i0, i1, lt = np.array([0]), np.array([1]), lane_args(None)
            skip = cannot_meet(rows.kernel_rows, lt, i0, i1, np.zeros(1), end, 4.0)[0]
            rho = exact_pair_rho(rows.kernel_rows, lt, i0, i1, np.zeros(1), end, 4.0, 1e-9)[0]
            if skip:
                n_pruned += 1
                ma, mb = oracle.Motion.of(a, r, m), oracle.Motion.of(b, r, m)
                # the integral itself, not the oracle's swept-set shortcut
                assert oracle.integral(ma, mb, 0.0, float(end[0]))[0] == 0.0
                assert rho[0] == 0.0
            elif rho[0] > 0:
                n_kept_pos += 1
            else:
                n_kept_zero += 1
    # the bound prunes many pairs, keeps every positive one, and is not trivially tight
    assert n_pruned >= 100 and n_kept_pos >= 30 and n_kept_zero >= 30, (
        n_pruned, n_kept_pos, n_kept_zero)


def test_the_bound_is_tight_for_a_head_on_pair():
    """Two cars head-on: pruned just beyond the sum of both stopping reaches and circumradii,
    kept just inside it (the footprints then touch with positive area)."""
    cfg = SffConfig(procedure="brake-straight", reaction_s=0.0, margin_m=0.0)
    box = {"y_m": 0.0, "v_mps": 10.0, "length_m": 4.0, "width_m": 2.0, "brake_mps2": 5.0}
    reach = 10.0**2 / (2 * 5.0)  # each
    for gap, pruned in ((2 * reach + 2 * np.hypot(2, 1) + 0.01, True), (2 * reach + 3.9, False)):
        a = {**box, "x_m": 0.0, "yaw_rad": 0.0}
        b = {**box, "x_m": gap, "yaw_rad": np.pi}
        rows = box_rows(a, b, cfg)
        end = np.array([float(end_time(rows.stop_t_s[0], rows.stop_t_s[1], 0.0, cfg))])
        skip = cannot_meet(rows.kernel_rows, lane_args(None), np.array([0]), np.array([1]),
                           np.zeros(1), end, 4.0)[0]
        assert skip == pruned
        if not pruned:
            assert oracle.potential(a, b) > 0
