"""Calibrated claims: envelope, caps, own stop, calibration and re-based progress, against
hand-computed values and direct counts."""

import numpy as np

from sffaudit.log.types import LightState
from sffaudit.predictor.envelope import (
    brake_floor,
    calibrate_q,
    coverage,
    edge_profiles,
    envelope,
    leader_caps,
    light_caps,
    shift_progress,
)

DT = 0.2
H = 15
T = (np.arange(H) + 1) * DT


def test_envelope_keeps_likely_modes_and_widens_with_time():
    prog = np.stack([2.0 * T, 5.0 * T, 9.0 * T])[None]  # modes at 2, 5, 9 m/s
    prob = np.array([[0.5, 0.45, 0.05]])  # the 9 m/s mode is unlikely: dropped
    lo, hi = envelope(prog, prob, q_mps=1.0, dt_s=DT, p_min=0.1)
    np.testing.assert_allclose(hi[0], 6.0 * T)
    np.testing.assert_allclose(lo[0], 1.0 * T)
    lo, hi = envelope(prog, np.array([[0.02, 0.03, 0.95]]), 0.0, DT, 0.1)  # argmax always kept
    np.testing.assert_allclose(hi[0], 9.0 * T)
    np.testing.assert_allclose(lo[0], 9.0 * T)


def test_calibrated_q_is_the_smallest_that_covers_the_level():
    rng = np.random.default_rng(0)
    s = 400
    prog = np.repeat((5.0 * T)[None, None], s, 0)
    prob = np.ones((s, 1))
    actual = 5.0 * T[None] + rng.normal(0, 1.0, (s, 1)) * T[None]  # error grows with t
    q = calibrate_q(prog, prob, actual, DT, level=0.9)
    share = coverage(prog, prob, actual, q, DT).mean()
    assert share >= 0.9
    assert coverage(prog, prob, actual, q * 0.97, DT).mean() < 0.9  # and no wider than needed
    # the excess at time t scales with t, so q is the 90 % quantile of |N(0, 1)| ~ 1.64
    assert 1.4 < q < 1.9


def test_a_queued_car_claims_nothing_beyond_its_leader():
    # row 0 the ego (never a leader), 1 stopped 20 m ahead, 2 following 1 at 10 m, 3 oncoming
    x = np.array([0.0, 20.0, 10.0, 30.0])
    y = np.array([0.0, 0.0, 0.0, 3.5])
    yaw = np.array([0.0, 0.0, 0.0, np.pi])
    length = np.full(4, 4.5)
    hi = np.stack([8.0 * T, 0.5 * T, 8.0 * T, 8.0 * T])
    ok = np.array([False, True, True, True])
    cap = leader_caps(x, y, yaw, length, hi, ok)
    np.testing.assert_allclose(cap[2], 10.0 - 4.5 + 0.5 * T)  # 2 behind 1: gap + 1's reach
    np.testing.assert_allclose(cap[0], 10.0 - 4.5 + 8.0 * T)  # the ego follows 2
    assert np.isinf(cap[1]).all() and np.isinf(cap[3]).all()  # no leader (3 faces the other way)


def test_red_light_caps_only_an_actor_that_can_stop():
    stop_lane, stop_s = np.array([0, 0, 1]), np.array([50.0, 150.0, 50.0])
    lights = np.array([LightState.RED, LightState.GREEN, LightState.RED])
    lane = np.array([0, 0, 1, 0])
    s0 = np.array([20.0, 20.0, 60.0, 40.0])
    speed = np.array([5.0, 20.0, 5.0, 5.0])
    length, brake = np.full(4, 4.0), np.full(4, 6.0)
    cap = light_caps(lane, s0, speed, length, brake, stop_lane, stop_s, lights)
    assert cap[0] == 50.0 - 20.0 - 2.0  # front bumper at the line
    assert np.isinf(cap[1])  # 20 m/s needs 33 m > 28 m: it cannot stop, no cap
    assert np.isinf(cap[2])  # already past its line
    assert cap[3] == 50.0 - 40.0 - 2.0


def test_own_stop_after_the_horizon_and_caps():
    lo = np.stack([np.zeros(H), np.zeros(H)])
    hi = np.stack([6.0 * T, 6.0 * T])
    cap = np.stack([np.full(H, np.inf), np.full(H, 4.0)])
    tau = np.array([0.0, 1.0, 3.0, 4.0, 10.0])
    sigma, stop_after = edge_profiles(lo, hi, cap, np.array([6.0, 6.0]), np.array([6.0, 6.0]),
                                      DT, tau, rows=3)
    # free actor, high edge: 6 m/s to 3 s, then brakes at 6 m/s^2 for 1 s (3 m more)
    np.testing.assert_allclose(sigma[0, 2], [0.0, 6.0, 18.0, 21.0, 21.0])
    np.testing.assert_allclose(sigma[0, 1], [0.0, 3.0, 9.0, 9.75, 9.75])  # middle row, 3 m/s
    np.testing.assert_allclose(stop_after[0], [0.0, 3.5, 4.0])
    # capped actor: its high edge stops at 4 m and stays there
    assert sigma[1, 2].max() == 4.0 and sigma[1, 2, -1] == 4.0
    assert stop_after[1, 2] <= 1.0


def test_shift_progress_rebases_a_profile():
    prog = (3.0 * T + 0.5 * T**2)[None, None]  # v0 3 m/s, +1 m/s^2
    got = shift_progress(prog, np.array([0.4]), DT)  # exactly two label intervals later
    t = T
    want = (3.0 * (t + 0.4) + 0.5 * (t + 0.4) ** 2) - (3.0 * 0.4 + 0.5 * 0.16)
    np.testing.assert_allclose(got[0, 0, :-2], want[:-2], atol=1e-9)  # inside the horizon
    # past the horizon: continued at the last interval's mean speed
    v_end = (prog[0, 0, -1] - prog[0, 0, -2]) / DT
    np.testing.assert_allclose(got[0, 0, -1] - got[0, 0, -3], 2 * DT * v_end)


def test_low_edge_never_behind_the_max_brake_stop():
    lo = np.zeros((2, H))  # a mode that stops at once: impossible at 10 m/s
    hi = np.stack([12.0 * T, np.zeros(H)])
    lo_f, hi_f = brake_floor(lo, hi, np.array([10.0, 0.0]), np.array([5.0, 5.0]), DT)
    t = np.minimum(T, 2.0)  # 10 m/s at 5 m/s^2 stops after 2 s, 10 m on
    np.testing.assert_allclose(lo_f[0], 10.0 * t - 2.5 * t**2)
    assert lo_f[0, -1] == 10.0 and np.all(hi_f[0] >= lo_f[0])
    np.testing.assert_array_equal(lo_f[1], 0.0)  # a standing actor keeps its own spot
