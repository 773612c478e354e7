"""The learned claimed-set predictor: BEV raster, dataset from logs, torch model, training,
evaluation, and claimed sets from its predicted modes.

Entry points for the CLI: `train_from_recordings(paths, out_path, *, epochs, seed, max_minutes)`
and `evaluate_recordings(checkpoint, paths)`. `sffaudit.predictor.claims` (claims from the
predicted modes; `predictor_rho_for_accels`), `sffaudit.predictor.online` (`PredictorClaims`,
the SFF policy's per-step claim source with its prediction cache) and
`sffaudit.predictor.modes` (the batched numpy rollout core shared with
`sffaudit.audit.predictor_claims`) need `sffaudit.sff` and are imported on their own, not
here. `python -m sffaudit.bench.reproduce_predictor OUT_DIR` remakes the shipped `predictor.pt`.
"""

from sffaudit.predictor.checkpoint import load_checkpoint, save_checkpoint
from sffaudit.predictor.dataset import DatasetConfig, PredictorDataset, build_dataset
from sffaudit.predictor.evaluate import (
    evaluate_dataset,
    evaluate_recordings,
    format_table,
    print_table,
)
from sffaudit.predictor.model import ClaimPredictor, ModelConfig
from sffaudit.predictor.raster import RasterConfig, build_static_layers
from sffaudit.predictor.train import TrainConfig, train, train_from_recordings

__all__ = [
    "ClaimPredictor",
    "DatasetConfig",
    "ModelConfig",
    "PredictorDataset",
    "RasterConfig",
    "TrainConfig",
    "build_dataset",
    "build_static_layers",
    "evaluate_dataset",
    "evaluate_recordings",
    "format_table",
    "load_checkpoint",
    "print_table",
    "save_checkpoint",
    "train",
    "train_from_recordings",
]
