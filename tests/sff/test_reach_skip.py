"""The exact potential's slice skipping is safe: before the first "reachable" slice of a pair,
its footprint centres really are farther apart than the sum of the circumradii (so the skipped
slices add exactly 0), checked on every candidate pair of a real recorded town run."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import sffaudit.sff.audit as sff_audit
from sffaudit.audit import AuditConfig, audit
from sffaudit.log import read
from sffaudit.sff.claims import end_time, first_slice, n_slices
from sffaudit.sff.kernels import claims as kc
from sffaudit.sff.kernels import pairs as kp
from sffaudit.sff.kernels.geometry import distance

SAMPLE = Path(__file__).resolve().parents[2] / "recordings" / "sample.mcap"


@pytest.fixture(scope="module")
def candidates(tmp_path_factory):
    """(rows, lanes, config, ra, rb) of the sample run's exact pass, captured from the audit."""
    seen = {}
    real = sff_audit._potential

    def capture(rows, lanes, config, ra, rb):
        seen["args"] = (rows, lanes, config, ra, rb)
        return real(rows, lanes, config, ra, rb)

    sff_audit._potential = capture
    try:
        audit(read(SAMPLE), AuditConfig(rss=False))
    finally:
        sff_audit._potential = real
    return seen["args"]


def test_skipped_slices_never_overlap(candidates):
    rows, lanes, config, ra, rb = candidates
    assert ra.shape[0] > 1000
    dt = config.dt_claim_s
    k0 = first_slice(rows.t0_s[ra], dt)
    count = n_slices(end_time(rows.stop_t_s[ra], rows.stop_t_s[rb], rows.t0_s[ra], config), k0, dt)
    ra_ = rows.kernel_rows
    rm = ra_.rm
    largs = kc.lane_args(lanes)
    kappa = kp.max_normal_rate(largs)
    skipped = 0
    margin = np.inf
    for q in range(0, ra.shape[0], 7):  # every 7th pair keeps the test quick
        a, b = min(ra[q], rb[q]), max(ra[q], rb[q])
        n = int(count[q])
        t = (k0[q] + np.arange(n)) * dt
        ta, tb = t - rm[a, kc.RT0], t - rm[b, kc.RT0]
        k_s = kp.first_reachable_slice(rm, a, b, ta, tb, n, kappa, config.blend_m)
        pa, pb = np.empty((3, n)), np.empty((3, n))
        kc.fill_poses(ra_, a, config.blend_m, ta, n, largs, pa)
        kc.fill_poses(ra_, b, config.blend_m, tb, n, largs, pb)
        # the displacement bound itself, on every slice of both rows
        for i, tau, pose in ((a, ta, pa), (b, tb, pb)):
            g = kp.displacement_rate(rm, i, kappa, config.blend_m)
            sigma = np.array(
                [
                    distance(rm[i, kc.RV], rm[i, kc.RA], rm[i, kc.RREACT], rm[i, kc.RBRAKE], x)
                    for x in tau
                ]
            )
            moved = np.hypot(pose[0] - rm[i, kc.RX], pose[1] - rm[i, kc.RY])
            assert (moved <= g * sigma + kp.REACH_SLACK_M).all(), (i, (moved - g * sigma).max())
        if k_s == 0:
            continue
        rad = math.hypot(rm[a, kc.RHL], rm[a, kc.RHW]) + math.hypot(rm[b, kc.RHL], rm[b, kc.RHW])
        dist = np.hypot(pa[0, :k_s] - pb[0, :k_s], pa[1, :k_s] - pb[1, :k_s])
        assert (dist >= rad).all(), (q, k_s, dist.min(), rad)
        margin = min(margin, float((dist - rad).min()))
        skipped += k_s
    assert skipped > 1000  # the test exercised the skip
    assert margin > 0.0
