"""Predictor checkpoints: `predictor.pt` (a plain torch state_dict) beside `predictor.json`
(its configuration). Loading never unpickles code: `torch.load(weights_only=True)` only.
The configuration is checked before anything is allocated: NaN and Infinity refused, every size
within the ranges of `ModelConfig` and `RasterConfig` (which bound memory)."""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import torch

from sffaudit import atomic
from sffaudit.errors import CheckpointError
from sffaudit.predictor.features import N_FEATURES
from sffaudit.predictor.model import ClaimPredictor, ModelConfig
from sffaudit.predictor.raster import RasterConfig

CHECKPOINT_FORMAT = "sffaudit.predictor/1"


def config_path(pt_path: str | Path) -> Path:
    """The JSON configuration beside a checkpoint: same name, suffix `.json`."""
    return Path(pt_path).with_suffix(".json")


def save_checkpoint(
    model: ClaimPredictor,
    raster: RasterConfig,
    path: str | Path,
    info: dict[str, Any] | None = None,
) -> Path:
    """Write `path` (state_dict) and its `.json` (model and raster configuration, `info`), each
    through a temporary file (`atomic.atomic_path`); the weights are moved on only after the
    configuration is whole, so a full disk is one `OutputError` line naming the file and leaves
    the previous pair, if any, unchanged."""
    path = atomic.make_parent(Path(path))
    doc = {
        "format": CHECKPOINT_FORMAT,
        "model": model.config.to_dict(),
        "raster": raster.__dict__.copy(),
        "info": info or {},
    }
    weights = io.BytesIO()  # serialised first: a failed write is then an OSError
    torch.save(model.state_dict(), weights)
    with atomic.atomic_path(path) as tmp_pt:
        tmp_pt.write_bytes(weights.getvalue())
        atomic.write_text(config_path(path), json.dumps(doc, indent=2, sort_keys=True))
    return path


def _refuse_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number JSON allows")


def _read_config(path: Path) -> tuple[ModelConfig, RasterConfig, dict[str, Any]]:
    cfg_file = config_path(path)
    try:
        doc = json.loads(cfg_file.read_text(), parse_constant=_refuse_constant)
        if not isinstance(doc, dict) or doc.get("format") != CHECKPOINT_FORMAT:
            raise ValueError(f"format {doc.get('format') if isinstance(doc, dict) else doc!r}")
        model_cfg = ModelConfig.from_dict(doc["model"])
        raster_cfg = RasterConfig(**{k: v for k, v in doc["raster"].items()
                                     if k in RasterConfig.__dataclass_fields__})
        if model_cfg.in_channels != raster_cfg.n_channels:
            raise ValueError(
                f"model in_channels {model_cfg.in_channels} but the raster draws "
                f"{raster_cfg.n_channels}"
            )
        if model_cfg.n_features != N_FEATURES:
            raise ValueError(f"model n_features {model_cfg.n_features}, expected {N_FEATURES}")
    except FileNotFoundError:
        raise CheckpointError(
            f"{path}: its configuration {cfg_file.name} is missing; keep the .json written "
            "beside the checkpoint."
        ) from None
    except Exception as exc:  # any malformed JSON or field is the same user error
        raise CheckpointError(
            f"{cfg_file}: not a predictor configuration ({exc}); retrain or restore the file."
        ) from None
    if model_cfg.raster_px != raster_cfg.size_px:
        raise CheckpointError(f"{cfg_file}: model raster_px and raster size_px disagree.")
    return model_cfg, raster_cfg, doc.get("info", {})


def load_checkpoint(path: str | Path) -> tuple[ClaimPredictor, RasterConfig, dict[str, Any]]:
    """Load a checkpoint written by `save_checkpoint`; returns (model in eval mode, raster
    config, info). Raises `CheckpointError` naming the file if it is not a plain state_dict
    matching its JSON configuration (including any pickle that would run code)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such predictor checkpoint; train one first.")
    model_cfg, raster_cfg, info = _read_config(path)
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # weights_only refuses every non-tensor global
        raise CheckpointError(
            f"{path}: refused to load, it is not a plain tensor state_dict "
            f"({type(exc).__name__}); use a checkpoint written by sffaudit."
        ) from None
    if not isinstance(state, dict) or not all(
        isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in state.items()
    ):
        raise CheckpointError(f"{path}: holds no state_dict of named tensors.")
    try:  # shapes from a model on the meta device: a config that lies about sizes allocates nothing
        with torch.device("meta"):
            expected = {k: v.shape for k, v in ClaimPredictor(model_cfg).state_dict().items()}
    except (TypeError, ValueError, RuntimeError, OverflowError) as exc:
        raise CheckpointError(
            f"{config_path(path)}: its model sizes cannot build a predictor "
            f"({type(exc).__name__}); retrain or restore the file."
        ) from None
    missing = sorted(set(expected) - set(state))
    extra = sorted(set(state) - set(expected))
    wrong = [k for k in expected if k in state and state[k].shape != expected[k]]
    if missing or extra or wrong:
        raise CheckpointError(
            f"{path}: does not match {config_path(path).name} (missing {missing[:3]}, "
            f"unexpected {extra[:3]}, wrong shape {wrong[:3]})."
        )
    if not all(bool(torch.isfinite(v).all()) for v in state.values() if v.is_floating_point()):
        raise CheckpointError(f"{path}: holds non-finite weights; retrain the predictor.")
    model = ClaimPredictor(model_cfg)  # its size now matches the tensors read from the file
    model.load_state_dict(state, strict=True)
    model.eval()
    return model, raster_cfg, info
