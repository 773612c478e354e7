"""Training lowers the loss; checkpoints round-trip and refuse anything but plain weights."""

import json
import os
import pickle

import numpy as np
import pytest
import torch
from predictor_synth import traffic_log

from sffaudit.errors import CheckpointError
from sffaudit.predictor.checkpoint import load_checkpoint, save_checkpoint
from sffaudit.predictor.dataset import DatasetConfig, build_dataset
from sffaudit.predictor.evaluate import evaluate_dataset, improvement_over
from sffaudit.predictor.model import ClaimPredictor, predictor_loss, rollout
from sffaudit.predictor.raster import RasterConfig
from sffaudit.predictor.train import TrainConfig, batch_tensors, model_config_for, train

SMALL = RasterConfig(size_px=32, res_m=1.0, origin_col_px=8)


@pytest.fixture(scope="module")
def data():
    cfg = DatasetConfig(raster=SMALL, step_stride=4)
    train_ds = build_dataset([traffic_log(seed=s, n=16, steps=500) for s in (0, 1)], cfg)
    test_ds = build_dataset([traffic_log(seed=9, n=16, steps=500)], cfg)
    return train_ds, test_ds


def _loss(model, ds):
    with torch.no_grad():
        raster, state, speed, fut = batch_tensors(ds, np.arange(len(ds)))
        accel, logits = model(raster, state)
        return predictor_loss(accel, logits, speed, fut, model.config.label_dt_s)[1]


def test_rollout_of_constant_acceleration_is_exact():
    a = torch.full((1, 15, 2), 0.0)
    a[..., 0] = 1.5
    xy = rollout(a, torch.tensor([4.0]), 0.2)
    t = 0.2 * torch.arange(1, 16)
    assert torch.allclose(xy[0, :, 0], 4.0 * t + 0.75 * t**2, atol=1e-5)


def test_tiny_training_run_lowers_the_loss_and_beats_constant_velocity(data):
    train_ds, test_ds = data
    mcfg = model_config_for(train_ds, conv_width=8, hidden=64)
    before = _loss(ClaimPredictor(mcfg), test_ds)
    model, hist = train(train_ds, mcfg, TrainConfig(epochs=4, batch_size=128, seed=0),
                        progress=False)
    after = _loss(model, test_ds)
    assert hist[-1]["loss"] < hist[0]["loss"]
    assert after["min_ade_m"] < 0.7 * before["min_ade_m"]
    table = evaluate_dataset(model, test_ds)
    assert set(table["method"]) == {"cv", "ca", "brake", "predictor"}
    assert improvement_over(table)["all"] > 0.3


def test_training_is_deterministic(data):
    train_ds, _ = data
    sub = train_ds.take(np.arange(300))
    mcfg = model_config_for(sub, conv_width=4, hidden=32)
    cfg = TrainConfig(epochs=1, batch_size=64, seed=5)
    m1, h1 = train(sub, mcfg, cfg, progress=False)
    m2, h2 = train(sub, mcfg, cfg, progress=False)
    assert h1[0]["loss"] == h2[0]["loss"]
    assert all(torch.equal(a, b) for a, b in zip(m1.state_dict().values(),
                                                  m2.state_dict().values(), strict=True))


def test_checkpoint_round_trip(tmp_path, data):
    train_ds, test_ds = data
    model = ClaimPredictor(model_config_for(train_ds, conv_width=4, hidden=32))
    torch.nn.init.normal_(model.accel_head.weight, std=0.01)
    path = save_checkpoint(model, SMALL, tmp_path / "predictor.pt", info={"note": "x"})
    assert (tmp_path / "predictor.json").is_file()
    back, raster, info = load_checkpoint(path)
    assert raster == SMALL and info["note"] == "x" and back.config == model.config
    r, s, _, _ = batch_tensors(test_ds, np.arange(8))
    with torch.no_grad():
        assert torch.equal(model(r, s)[0], back(r, s)[0])


class _Payload:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


@pytest.mark.parametrize("how", ["raw_pickle", "torch_save"])
def test_malicious_checkpoint_is_refused_and_not_executed(tmp_path, data, how):
    train_ds, _ = data
    good = save_checkpoint(ClaimPredictor(model_config_for(train_ds, conv_width=4, hidden=32)),
                           SMALL, tmp_path / "predictor.pt")
    marker = tmp_path / "pwned"
    if how == "raw_pickle":
        good.write_bytes(pickle.dumps({"accel_head.weight": _Payload(marker)}))
    else:
        torch.save({"accel_head.weight": _Payload(marker)}, good)
    assert not marker.exists()
    with pytest.raises(CheckpointError, match="predictor.pt"):
        load_checkpoint(good)
    assert not marker.exists()


def test_checkpoint_mismatching_its_config_or_missing_it_is_refused(tmp_path, data):
    train_ds, _ = data
    path = save_checkpoint(ClaimPredictor(model_config_for(train_ds, conv_width=4, hidden=32)),
                           SMALL, tmp_path / "predictor.pt")
    doc = json.loads((tmp_path / "predictor.json").read_text())
    doc["model"]["hidden"] = 48
    (tmp_path / "predictor.json").write_text(json.dumps(doc))
    with pytest.raises(CheckpointError, match="does not match"):
        load_checkpoint(path)
    (tmp_path / "predictor.json").unlink()
    with pytest.raises(CheckpointError, match="missing"):
        load_checkpoint(path)
    with pytest.raises(CheckpointError):
        load_checkpoint(tmp_path / "nope.pt")
