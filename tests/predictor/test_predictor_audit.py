"""The predictor audit on a real recording, and the shipped checkpoint."""

from pathlib import Path

import numpy as np
import pytest
import torch

from sffaudit.audit.predictor_claims import recompute_pairs_predictor
from sffaudit.audit.sff_replay import ego_view, mark_violations, recompute_pairs
from sffaudit.log import read
from sffaudit.predictor.checkpoint import load_checkpoint, save_checkpoint
from sffaudit.predictor.claims import predict_trajectories
from sffaudit.predictor.model import ClaimPredictor, ModelConfig
from sffaudit.predictor.online import PredictorClaims
from sffaudit.predictor.raster import RasterConfig
from sffaudit.sff import SffConfig, build_lane_table, ego_rho_for_accels

SHIPPED = Path(__file__).resolve().parents[2] / "sffaudit" / "predictor" / "predictor.pt"


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    from sffaudit.record import record_run

    path = tmp_path_factory.mktemp("rec") / "high.mcap"
    record_run(path, policy="autopilot", aggression="high", seed=7, steps=240, n_npcs=50)
    return read(path)


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    torch.manual_seed(0)
    model = ClaimPredictor(ModelConfig(raster_px=32, conv_width=4, hidden=32))
    torch.nn.init.normal_(model.accel_head.weight, std=0.02)
    path = tmp_path_factory.mktemp("ckpt") / "predictor.pt"
    return str(save_checkpoint(model, RasterConfig(size_px=32, res_m=1.0, origin_col_px=8),
                               path))


def test_predictor_audit_returns_the_procedure_audit_columns(recording, checkpoint):
    cfg = SffConfig()
    pairs, step_max = recompute_pairs_predictor(recording, cfg, checkpoint, step_stride=2)
    ref, _, _ = recompute_pairs(recording.states, recording.road_map,
                             recording.meta.specs, cfg)
    assert list(pairs.columns) == list(ref.columns)
    assert step_max.shape == (recording.states.n_steps,)
    assert len(pairs) > 0 and np.all(pairs["rho"] > 0)
    assert np.all(pairs["a_id"] < pairs["b_id"])
    assert not pairs.isna().any().any()  # finite forces and margins for every row
    # per row: the max rho of the table equals the returned per-row maximum
    rows = np.searchsorted(recording.states.steps, pairs["step"])
    per_row = np.zeros(recording.states.n_steps)
    np.maximum.at(per_row, rows, pairs["rho"].to_numpy())
    np.testing.assert_allclose(per_row, step_max)
    # the held (odd) rows copy the evaluated (even) rows before them
    even = pairs[pairs["step"] % 2 == 0].drop(columns=["step", "t_s"]).reset_index(drop=True)
    odd = pairs[pairs["step"] % 2 == 1].drop(columns=["step", "t_s"]).reset_index(drop=True)
    assert even.equals(odd)
    # rho is invariant under moving both actors alike: finite-difference forces cancel
    np.testing.assert_allclose(pairs["grad_a_px"], -pairs["grad_b_px"], atol=1e-6)
    np.testing.assert_allclose(pairs["grad_a_py"], -pairs["grad_b_py"], atol=1e-6)
    assert (pairs["grad_a_px"].abs() + pairs["grad_a_py"].abs()).max() > 0
    marked = mark_violations(pairs, recording.states, 1e-3, None)
    view = ego_view(marked, recording.states, int(recording.meta.ego_id))
    assert len(view) == recording.states.n_steps


def test_predictor_audit_every_step_and_expected_combination(recording, checkpoint):
    cfg = SffConfig()
    full, step_max = recompute_pairs_predictor(recording, cfg, checkpoint, step_stride=1)
    held, _ = recompute_pairs_predictor(recording, cfg, checkpoint, step_stride=3)
    at = full[full["step"] % 3 == 0].reset_index(drop=True)
    ev = held[held["step"] % 3 == 0].reset_index(drop=True)
    np.testing.assert_allclose(at["rho"], ev["rho"])  # evaluated rows agree with stride 1
    exp, _ = recompute_pairs_predictor(recording, cfg, checkpoint, step_stride=3,
                                       combine="expected")
    merged = ev.merge(exp, on=["step", "a_id", "b_id"], suffixes=("_max", "_exp"))
    assert np.all(merged["rho_exp"] <= merged["rho_max"] + 1e-9)  # a mean never exceeds the max


def test_audit_entry_point_with_predictor_claims(recording, checkpoint):
    from sffaudit.audit import AuditConfig
    from sffaudit.audit.run import audit

    result = audit(recording, AuditConfig(claimed_sets="predictor", predictor_path=checkpoint,
                                          rss=False))
    assert len(result.steps) == recording.states.n_steps
    assert "rho" in result.pairs.columns and len(result.pairs) > 0


def test_the_checkpoint_ships_with_the_package() -> None:
    remake = "python -m sffaudit.bench.reproduce_predictor OUT"
    assert SHIPPED.is_file(), f"{SHIPPED} is missing; `{remake}` rebuilds it"
    assert SHIPPED.with_suffix(".json").is_file()


def test_shipped_checkpoint_loads_weights_only_and_predicts(recording):
    state = torch.load(SHIPPED, map_location="cpu", weights_only=True)
    assert all(isinstance(v, torch.Tensor) for v in state.values())
    assert SHIPPED.stat().st_size < 5_000_000
    model, raster, info = load_checkpoint(SHIPPED)
    assert info["epochs_run"] >= 1
    states = recording.states.at(100)
    modes, probs = predict_trajectories(model, raster, states, recording.road_map)
    assert modes.shape == (states.n, model.config.n_modes, model.config.horizon, 3)
    assert np.all(np.isfinite(modes)) and np.allclose(probs.sum(1), 1.0)
    # the policy's fast path with the shipped checkpoint, beside the procedure version
    pc = PredictorClaims(str(SHIPPED), recording.road_map, recording.meta.vehicle_specs)
    cfg = SffConfig()
    lanes = build_lane_table(recording.road_map, cfg.lane_step_m, cfg.path_lanes)
    ego = states.index_of(int(recording.meta.ego_id))
    kw = dict(ego_row=ego, accels_mps2=np.array([-4.0, 0.0, 2.0]),
              brake_mps2=np.full(states.n, 6.0), t0_s=float(recording.states.t_s[100]))
    rho = pc.rho_for_accels(states, lanes, cfg, **kw)
    ref = ego_rho_for_accels(states, lanes, cfg, **kw)
    assert rho.shape == ref.shape == (3, states.n) and np.all(rho >= 0)
