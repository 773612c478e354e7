"""Claims from the predictor: world rollouts and SFF's Claims shape."""

import numpy as np
import pytest
from predictor_synth import HALF_LANE_M, cross_map

from sffaudit.log.types import ActorStates
from sffaudit.predictor.claims import (
    predict_trajectories,
    predictor_claims,
    predictor_rho_for_accels,
)
from sffaudit.predictor.model import ClaimPredictor, ModelConfig
from sffaudit.predictor.raster import RasterConfig, build_static_layers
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


def _random_model(seed=0):
    import torch

    torch.manual_seed(seed)
    model = ClaimPredictor(ModelConfig(raster_px=32, conv_width=4, hidden=32))
    torch.nn.init.normal_(model.accel_head.weight, std=0.02)
    torch.nn.init.normal_(model.logit_head.weight, std=0.5)
    return model.eval()


def _merged_claims(ego_claims, mode_claims, cfg):
    """One Claims object holding the ego's procedure rows and the predictor's mode rows on a
    common slice grid (the shorter one held at its last slice)."""
    import dataclasses

    a, b = ego_claims, mode_claims.claims
    assert a.k0 == b.k0
    k = max(a.t_s.shape[0], b.t_s.shape[0])

    def pad(arr):
        return np.concatenate([arr, np.repeat(arr[:, -1:], k - arr.shape[1], 1)], 1)

    cat = np.concatenate
    return dataclasses.replace(
        b, t_s=(a.k0 + np.arange(k)) * cfg.dt_claim_s, center=cat([pad(a.center), pad(b.center)]),
        yaw=cat([pad(a.yaw), pad(b.yaw)]), half_len=cat([a.half_len, b.half_len]),
        half_wid=cat([a.half_wid, b.half_wid]), stop_t_s=cat([a.stop_t_s, b.stop_t_s]),
        end_t_s=cat([a.end_t_s, b.end_t_s]), reach_m=cat([a.reach_m, b.reach_m]),
        aabb=cat([a.aabb, b.aabb]), ids=cat([a.ids, b.ids]),
    )


def _drop_actor(mc, row):
    """ModeClaims without actor `row`'s mode rows (crops were drawn with every actor)."""
    import dataclasses

    from sffaudit.predictor.claims import ModeClaims

    keep = np.flatnonzero(mc.actor_row != row)
    c = mc.claims
    claims = dataclasses.replace(
        c, center=c.center[keep], yaw=c.yaw[keep], half_len=c.half_len[keep],
        half_wid=c.half_wid[keep], stop_t_s=c.stop_t_s[keep], end_t_s=c.end_t_s[keep],
        reach_m=c.reach_m[keep], aabb=c.aabb[keep], ids=c.ids[keep],
    )
    return ModeClaims(claims=claims, actor_row=mc.actor_row[keep], mode=mc.mode[keep],
                      prob=mc.prob[keep])


def _busy_states():
    # ego (row 0) eastbound; a car ahead, one oncoming, one crossing northbound, one far away
    n = 5
    return ActorStates.from_arrays(
        id=np.arange(n), kind=np.zeros(n), x=[-30.0, -21.0, -5.0, 1.75, 80.0],
        y=[-HALF_LANE_M, -HALF_LANE_M, HALF_LANE_M, -20.0, HALF_LANE_M],
        yaw=[0.0, 0.0, np.pi, np.pi / 2, np.pi], speed=[9.0, 4.0, 8.0, 7.0, 5.0],
        accel=[0.0, -1.0, 0.5, 0.0, 0.0], steer=np.zeros(n), length=np.full(n, 4.5),
        width=np.full(n, 1.9), lane=[0, 0, 1, 2, 1], flags=np.zeros(n),
    )


def _envelope_rows(mc, model, states, near, cfg, t0, q, brake):
    """ModeClaims `mc` (rows of the actors `near`, 4 per actor) with every row replaced by the
    calibrated envelope claim, posed independently: on the straight lanes of `cross_map` an
    actor on its centre line moves along its heading."""
    import dataclasses

    from sffaudit.predictor.envelope import (
        edge_profiles,
        envelope,
        leader_caps,
        mode_progress,
    )
    from sffaudit.predictor.features import KindTable, state_features
    from sffaudit.predictor.modes import infer
    from sffaudit.predictor.raster_states import rasterize_states

    c = mc.claims
    static = build_static_layers(cross_map(), RasterConfig(size_px=32, res_m=1.0,
                                                           origin_col_px=8))
    crops = rasterize_states(static, states, rows=near)
    feats = state_features(states.kind[near], states.speed[near], states.accel[near],
                           states.steer[near], states.length[near], states.width[near],
                           states.lane[near], states.flags[near], cross_map(),
                           KindTable.from_specs(None))
    accel, prob = infer(model, crops, feats)
    dt_lab = model.config.label_dt_s
    lo, hi = envelope(mode_progress(accel, states.speed[near], dt_lab), prob, q, dt_lab)
    # the low edge never behind the max-brake stop (6 m/s^2, the default kind table's)
    t = np.minimum((np.arange(lo.shape[1]) + 1.0)[None] * dt_lab, states.speed[near, None] / 6.0)
    lo = np.maximum(lo, states.speed[near, None] * t - 3.0 * t**2)
    hi = np.maximum(hi, lo)
    cap = leader_caps(states.x[near], states.y[near], states.yaw[near], states.length[near],
                      hi, np.ones(near.shape[0], bool))
    tau = np.maximum(c.t_s - t0, 0.0)
    sigma, stop_after = edge_profiles(lo, hi, cap, states.speed[near], brake[near], dt_lab, tau)
    sig = sigma.reshape(-1, tau.shape[0])
    r = np.repeat(near, 4)
    center = np.stack([states.x[r, None] + sig * np.cos(states.yaw[r, None]),
                       states.y[r, None] + sig * np.sin(states.yaw[r, None])], -1)
    stop = t0 + stop_after.reshape(-1)
    hd = np.hypot(c.half_len, c.half_wid)
    reach = sig.max(1) + hd
    aabb = np.stack([center[..., 0].min(1) - hd, center[..., 1].min(1) - hd,
                     center[..., 0].max(1) + hd, center[..., 1].max(1) + hd], 1)
    claims = dataclasses.replace(
        c, center=center, yaw=np.broadcast_to(states.yaw[r, None], sig.shape).copy(),
        stop_t_s=stop, end_t_s=np.minimum(stop + cfg.tail_s, t0 + cfg.max_horizon_s),
        reach_m=reach, aabb=aabb)
    return dataclasses.replace(mc, claims=claims)


@pytest.mark.parametrize("procedure", ["brake-straight", "brake-along-lane"])
def test_fast_path_equals_sff_potential_on_the_same_claims(procedure):
    from sffaudit.sff import build_lane_table, claimed_sets

    model = _random_model()
    road = cross_map()
    cfg = SffConfig(procedure=procedure)
    lanes = build_lane_table(road, cfg.lane_step_m, cfg.path_lanes)
    states = _busy_states()
    accels = np.array([-3.0, 0.0, 1.5])
    brake = np.full(states.n, 6.0)
    t0 = 2.03
    q = 0.5
    static = build_static_layers(road, RasterConfig(size_px=32, res_m=1.0, origin_col_px=8))
    got = predictor_rho_for_accels(
        states, lanes, cfg, ego_row=0, accels_mps2=accels, brake_mps2=brake, t0_s=t0,
        reaction_s=0.5, ego_path=np.array([0]), model=model, static=static, road_map=road,
        q_mps=q,
    )
    assert got.shape == (3, 5) and np.all(got[:, 0] == 0)
    # reference: claim rows posed by hand + SFF's own procedure claims and exact potential
    mc_all = predictor_claims(model, static, states, road, cfg, t0_s=t0)
    mc = _envelope_rows(_drop_actor(mc_all, 0), model, states, np.arange(1, 5), cfg, t0, q,
                        brake)
    want = np.zeros((3, 5))
    for c, a in enumerate(accels):
        ego_states = states.take([0]).replace(accel=np.array([a]))
        ego = claimed_sets(ego_states, lanes, cfg, brake_mps2=np.array([6.0]),
                           wheelbase_m=np.array([2.8]), t0_s=t0, reaction_s=0.5,
                           paths={0: np.array([0])})
        merged = _merged_claims(ego, mc, cfg)
        pairs = np.stack([np.zeros(mc.claims.n, np.int64), 1 + np.arange(mc.claims.n)], 1)
        rho = potential(merged, pairs)
        np.maximum.at(want[c], mc.actor_row, rho)
    assert want[:, 1].max() > 0 and want[:, 4].max() == 0  # the lead car overlaps, far one not
    np.testing.assert_allclose(got, want, rtol=2e-3, atol=1e-3)
    assert np.all(got[0] <= got[2] + 1e-9)  # accelerating into the lead car claims no less
