"""Claims from the predictor: world rollouts and SFF's Claims shape."""

import numpy as np
from predictor_synth import HALF_LANE_M, cross_map

from sffaudit.log.types import ActorStates
from sffaudit.predictor.claims import predict_trajectories, predictor_claims
from sffaudit.predictor.model import ClaimPredictor, ModelConfig
from sffaudit.predictor.raster import RasterConfig
from sffaudit.sff.config import SffConfig
from sffaudit.sff.potential import candidate_pairs, potential


def _states():
    # actor 0 eastbound at 10 m/s heading for actor 1 stopped 20 m ahead; actor 2 far away
    n = 3
    return ActorStates.from_arrays(
        id=np.array([5, 6, 7]), kind=np.zeros(n), x=[-60.0, -40.0, 50.0],
        y=[-HALF_LANE_M, -HALF_LANE_M, HALF_LANE_M], yaw=[0.0, 0.0, np.pi],
        speed=[10.0, 0.0, 5.0], accel=np.zeros(n), steer=np.zeros(n), length=np.full(n, 4.5),
        width=np.full(n, 1.9), lane=[0, 0, 1], flags=np.zeros(n),
    )


def test_untrained_model_predicts_constant_velocity_in_world_frame():
    model = ClaimPredictor(ModelConfig()).eval()  # zero acceleration head
    modes, probs = predict_trajectories(model, RasterConfig(), _states(), cross_map())
    assert modes.shape == (3, 4, 15, 3) and probs.shape == (3, 4)
    assert np.allclose(probs.sum(1), 1.0)
    t = 0.2 * np.arange(1, 16)
    assert np.allclose(modes[0, :, :, 0], -60.0 + 10.0 * t, atol=1e-4)
    assert np.allclose(modes[2, :, :, 0], 50.0 - 5.0 * t, atol=1e-4)
    assert np.allclose(modes[2, :, :, 2] % (2 * np.pi), np.pi, atol=1e-5)
    assert np.allclose(modes[1, :, :, :2], [-40.0, -HALF_LANE_M], atol=1e-5)


def test_predictor_claims_feed_sff_potential():
    model = ClaimPredictor(ModelConfig()).eval()
    cfg = SffConfig(procedure="brake-straight")
    mc = predictor_claims(model, RasterConfig(), _states(), cross_map(), cfg, t0_s=1.0)
    c = mc.claims
    assert c.n == 12 and np.array_equal(mc.actor_row, np.repeat([0, 1, 2], 4))
    assert np.isclose(c.t_s[0], 1.0) and c.center.shape == (12, c.t_s.shape[0], 2)
    pairs = candidate_pairs(c, cfg)
    cross = pairs[mc.actor_row[pairs[:, 0]] != mc.actor_row[pairs[:, 1]]]
    rho = potential(c, cross)
    between = {tuple(sorted(mc.actor_row[p])) for p, r in zip(cross, rho, strict=True) if r > 0}
    # 0 drives into 1 within 2 s at constant velocity; 2 is far away and heading off
    assert (0, 1) in between and not any(2 in p for p in between)
