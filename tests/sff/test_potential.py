"""rho >= 0, symmetric, equal to shapely's per-slice areas * dt; spatial mode; the SFF theorem."""

import numpy as np
import shapely
from _sff_roads import make_states
from hypothesis import given, settings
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
    x, y, h = frame_pose(lanes, None, lane, s, d)
    states = make_states(x, y, h + e, v, a, lane)
    paths = {0: np.array([0, 6, 5])} if kind == "turn" else None
    return states, paths


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["follow", "cross", "turn"]),
       st.sampled_from(["brake-along-lane", "brake-straight"]))
def test_potential_matches_shapely_and_is_symmetric(lanes, seed, kind, procedure):
    rng = np.random.default_rng(seed)
    states, paths = _scenario(lanes, kind, rng)
    cfg = SffConfig(procedure=procedure, reaction_s=float(rng.uniform(0, 1)))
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
    ref_sp = shapely.area(shapely.intersection(shapely.union_all(pa), shapely.union_all(pb)))
    assert abs(spatial - ref_sp) < 1e-9 and spatial >= 0


@settings(max_examples=400, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["follow", "cross", "turn"]),
       st.sampled_from(["brake-along-lane", "brake-straight"]))
def test_sff_theorem_rho_never_increases(lanes, seed, kind, procedure):
    """Both actors execute their safety procedures exactly: on the absolute grid the new claims
    are the old ones minus the past slices, so rho never rises."""
    rng = np.random.default_rng(seed)
    states, paths = _scenario(lanes, kind, rng)
    cfg = SffConfig(procedure=procedure, reaction_s=float(rng.uniform(0, 1)))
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
            assert rho <= prev_rho + 1e-9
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
