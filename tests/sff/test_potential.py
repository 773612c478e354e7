"""rho >= 0, symmetric, equal to shapely's per-slice areas * dt on the grid; the spatial mode's
swept sets; the SFF theorem on the grid."""

import numpy as np
import shapely
from _sff_roads import make_states
from hypothesis import example, given, settings
from hypothesis import strategies as st

from sffaudit.sff import SffConfig, candidate_pairs, claimed_sets, potential, procedure_rows
from sffaudit.sff.claims import end_time
from sffaudit.sff.lanes import frame_pose
from sffaudit.sff.procedure import execute

BRAKE = np.array([4.0, 6.0])
WB = np.array([2.8, 2.8])


def _scenario(lanes, kind, rng):
    """Two actors: 'follow' (same lane), 'cross' (crossing roads), 'turn' (left turn vs crossing
    traffic). Random offsets, heading errors, speeds, accelerations."""
    d = rng.uniform(-0.8, 0.8, 2)
    e = rng.uniform(-0.15, 0.15, 2)
    v = rng.uniform(0.0, 14.0, 2)
    a = rng.uniform(-4.0, 2.5, 2)
    if kind == "follow":
        s_a = rng.uniform(5, 40)
        lane, s = np.array([0, 0]), np.array([s_a, s_a + rng.uniform(4, 25)])
    else:
        lane = np.array([0, 3])
        s = lanes.length_m[0] - rng.uniform(0, 25, 2)
    x, y, h = frame_pose(lanes, lane, s, d)
    states = make_states(x, y, h + e, v, a, lane)
    paths = {0: np.array([0, 6, 5])} if kind == "turn" else None
    return states, paths


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["follow", "cross", "turn"]),
       st.sampled_from(["brake-along-lane", "brake-straight"]))
def test_potential_matches_shapely_and_is_symmetric(lanes, seed, kind, procedure):
    """On the grid (integration "grid"): shapely's per-slice areas * dt."""
    rng = np.random.default_rng(seed)
    states, paths = _scenario(lanes, kind, rng)
    cfg = SffConfig(procedure=procedure, reaction_s=float(rng.uniform(0, 1)), integration="grid")
    t0 = float(rng.uniform(0, 3))
    c = claimed_sets(states, lanes, cfg, brake_mps2=BRAKE, wheelbase_m=WB, t0_s=t0, paths=paths)
    rho = potential(c, np.array([[0, 1], [1, 0]]))
    assert rho[0] >= 0 and rho[0] == rho[1]
    end = float(end_time(c.stop_t_s[0], c.stop_t_s[1], t0, cfg))
    pa, pb = c.polygons(0, end), c.polygons(1, end)
    assert len(pa) == len(pb)
    ref = sum(shapely.area(shapely.intersection(p, q)) for p, q in zip(pa, pb, strict=True))
    assert abs(rho[0] - ref * cfg.dt_claim_s) < 1e-9
    touching = any(shapely.intersection(p, q).area > 1e-12 for p, q in zip(pa, pb, strict=True))
    assert (rho[0] > 0) == touching
    if rho[0] > 0:
        assert len(candidate_pairs(c, cfg)) == 1  # the broad phase keeps every real overlap
    spatial = potential(c, np.array([[0, 1]]), SffConfig(mode="spatial"))[0]
    sa, sb = c.swept(0, end), c.swept(1, end)
    for sweep, slices in ((sa, pa), (sb, pb)):  # the swept set holds every slice footprint
        assert sweep.buffer(1e-7).contains(shapely.union_all(slices))
    sliced = shapely.area(shapely.intersection(shapely.union_all(pa), shapely.union_all(pb)))
    assert spatial >= sliced - 1e-9 and spatial >= 0
    if procedure == "brake-straight":  # a translation sweeps the hull of its first and last box
        for i, slices in ((0, pa), (1, pb)):
            r = c.rows
            half = np.array([c.half_len[i], c.half_wid[i]])
            cs, sn = np.cos(r.yaw[i]), np.sin(r.yaw[i])
            local = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * half
            box = local @ np.array([[cs, sn], [-sn, cs]]) + [r.x[i], r.y[i]]
            hull = shapely.MultiPoint(np.concatenate([box, slices[-1].exterior.coords])).convex_hull
            sweep = (sa, sb)[i]
            assert abs(sweep.area - hull.area) < 1e-7 * max(1.0, hull.area)


@settings(max_examples=400, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["follow", "cross", "turn"]),
       st.sampled_from(["brake-along-lane", "brake-straight"]), st.sampled_from(["exact", "grid"]))
@example(1682, "follow", "brake-along-lane", "exact")  # a rise of 2.8e-6 relative
def test_sff_theorem_rho_never_increases(lanes, seed, kind, procedure, integration):
    """Both actors execute their safety procedures exactly: the new claims are the old ones
    minus the past (on the absolute grid, the past slices), so rho never rises, in continuous
    time (along a lane up to 1e-5 relative: the adaptive rule's accuracy, whose error estimate
    is not a bound — `kernels/exact.py` measures a 99th percentile of 1.2e-6 — and errs on
    both steps compared) and on the grid."""
    rng = np.random.default_rng(seed)
    states, paths = _scenario(lanes, kind, rng)
    cfg = SffConfig(procedure=procedure, reaction_s=float(rng.uniform(0, 1)),
                    integration=integration)
    t0, dt = float(rng.uniform(0, 3)), 0.05
    reaction = np.full(2, cfg.reaction_s)
    kw = {"brake_mps2": BRAKE, "paths": paths}
    prev = None
    for step in range(12):
        t = t0 + step * dt
        c = claimed_sets(states, lanes, cfg, wheelbase_m=WB, t0_s=t, reaction_s=reaction, **kw)
        rho = potential(c, np.array([[0, 1]]))[0]
        if prev is not None:
            prev_rho, prev_c = prev
            adaptive = integration == "exact" and procedure == "brake-along-lane"
            assert rho <= prev_rho + 1e-9 + (1e-5 * prev_rho if adaptive else 0.0)
            shift = c.k0 - prev_c.k0
            k = min(c.t_s.shape[0], prev_c.t_s.shape[0] - shift)
            np.testing.assert_allclose(c.center[:, :k], prev_c.center[:, shift:shift + k],
                                       atol=1e-7)
        prev = (rho, c)
        rows, _ = procedure_rows(states, lanes, cfg, brake_mps2=BRAKE, t0_s=t,
                                 reaction_s=reaction, paths=paths)
        nxt = execute(rows, lanes, cfg.blend_m, dt)
        reaction = nxt.pop("reaction_s")
        states = states.replace(**{k: v.astype(getattr(states, k).dtype) for k, v in nxt.items()})
