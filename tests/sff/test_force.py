"""The smooth potential: convergence to the exact one, forward-mode force vs finite differences,
constraint margin and control effects."""

import numpy as np
from _sff_roads import make_states
from hypothesis import given, settings
from hypothesis import strategies as st

from sffaudit.sff import (
    SffConfig,
    claimed_sets,
    constraint_margin,
    control_jacobian,
    dynamics,
    force,
    potential,
    procedure_control,
    procedure_rows,
    rho_dot_control_gradient,
    smooth_potential,
)
from sffaudit.sff.dual import Dual, seed
from sffaudit.sff.kernels.geometry import rect_area
from sffaudit.sff.lanes import frame_pose

BRAKE = np.array([4.0, 5.0])
WB = np.array([2.8, 2.8])


def _crossing(lanes, rng):
    lane = np.array([0, 3])
    s = lanes.length_m[0] - rng.uniform(0, 12, 2)
    x, y, h = frame_pose(lanes, lane, s, rng.uniform(-0.5, 0.5, 2))
    return make_states(x, y, h + rng.uniform(-0.1, 0.1, 2), rng.uniform(6, 12, 2),
                       rng.uniform(-1, 1, 2), lane)


def test_smooth_converges_to_exact(lanes):
    rng = np.random.default_rng(3)
    found = 0
    for _ in range(30):
        states = _crossing(lanes, rng)
        base = SffConfig(tail_s=0.0, integration="grid")  # the smooth field smooths the grid
        c = claimed_sets(states, lanes, base, brake_mps2=BRAKE, wheelbase_m=WB, t0_s=0.0)
        exact = potential(c, np.array([[0, 1]]))[0]
        if exact < 0.05:
            continue
        # the smooth potential also weighs the one slice after the end by the fraction of dt
        # it lies before it (continuity in v); there both footprints are the stopped ones
        end = float(c.stop_t_s.max())
        frac = (end - (np.floor(end / 0.1 + 1e-9) + 1) * 0.1) / 0.1 + 1
        last = [c.center[0, -1, 0:1], c.center[0, -1, 1:2], c.yaw[0, -1:], c.half_len[:1],
                c.half_wid[:1], c.center[1, -1, 0:1], c.center[1, -1, 1:2], c.yaw[1, -1:],
                c.half_len[1:], c.half_wid[1:]]
        exact += frac * 0.1 * rect_area(*(float(q[0]) for q in last), np.empty((4, 8)))
        found += 1
        errs = []
        for eps, nodes in ((0.4, 24), (0.1, 48), (0.025, 96)):
            cfg = SffConfig(tail_s=0.0, eps_m=eps, quad_nodes=nodes)
            smooth = smooth_potential(states, lanes, cfg, np.array([[0, 1]]), brake_mps2=BRAKE,
                                      t0_s=0.0)[0]
            errs.append(abs(smooth - exact))
        assert errs[-1] < 0.02 * exact + 1e-3
        assert errs[-1] <= errs[0] + 1e-4
        if found == 3:
            break
    assert found >= 2


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["brake-along-lane", "brake-straight"]))
def test_force_matches_finite_differences(lanes, seed, procedure):
    rng = np.random.default_rng(seed)
    states = _crossing(lanes, rng)
    cfg = SffConfig(procedure=procedure, eps_m=0.5, quad_nodes=10)
    pairs = np.array([[0, 1]])
    rho, ga, gb = force(states, lanes, cfg, pairs, brake_mps2=BRAKE, wheelbase_m=WB, t0_s=0.07)
    assert rho.shape == (1,) and ga.shape == (1, 4)
    h = 1e-6
    for who, grad in ((0, ga[0]), (1, gb[0])):
        for j, name in enumerate(("x", "y", "yaw", "speed")):
            vals = []
            for sgn in (1, -1):
                col = getattr(states, name).copy()
                col[who] += sgn * h
                st_h = states.replace(**{name: col})
                vals.append(smooth_potential(st_h, lanes, cfg, pairs, brake_mps2=BRAKE,
                                             t0_s=0.07)[0])
            fd = (vals[0] - vals[1]) / (2 * h)
            assert abs(fd - grad[j]) <= 1e-4 * (1 + abs(fd)), (who, name, fd, grad[j])


def test_constraint_margin_and_control_effect(lanes):
    rng = np.random.default_rng(5)
    states = _crossing(lanes, rng)
    cfg = SffConfig()
    rows, lt = procedure_rows(states, lanes, cfg, brake_mps2=BRAKE, t0_s=0.0)
    proc = procedure_control(rows, lt, WB, cfg.blend_m)
    assert np.all(proc[:, 0] == -BRAKE)
    _, ga, _ = force(states, lanes, cfg, np.array([[0, 1]]), brake_mps2=BRAKE, wheelbase_m=WB,
                     t0_s=0.0)
    x = np.stack([states.x, states.y, states.yaw, states.speed], 1)[:1]
    # obeying the procedure itself leaves exactly the tolerance
    m_same = constraint_margin(ga, x, proc[:1], proc[:1], WB[:1], cfg.tol)
    np.testing.assert_allclose(m_same, cfg.tol)
    # accelerating harder than the procedure while rho grows with v violates it
    if ga[0, 3] > 1e-6:
        u = np.array([[2.0, proc[0, 1]]])
        assert constraint_margin(ga, x, u, proc[:1], WB[:1], cfg.tol)[0] < 0
    # control Jacobian vs central differences of the dynamics (and vs forward mode)
    u = np.array([[0.5, 0.2]])
    jac = control_jacobian(x, u, WB[:1])
    h = 1e-6
    fd = np.stack([(dynamics(x, u + h * e, WB[:1]) - dynamics(x, u - h * e, WB[:1]))[0] / (2 * h)
                   for e in np.eye(2)], 1)
    np.testing.assert_allclose(jac[0], fd, atol=1e-8)
    fwd = dynamics(Dual(x, np.zeros((2, *x.shape))), seed(u), WB[:1])
    np.testing.assert_allclose(jac[0], fwd.tangent[:, 0, :].T, atol=1e-12)
    dd = rho_dot_control_gradient(ga, x, u, WB[:1])
    np.testing.assert_allclose(dd[0, 0], ga[0, 3])
