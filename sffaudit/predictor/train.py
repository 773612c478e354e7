"""Training the claimed-set predictor on CPU: seeded, thread-limited, time-boxed."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from sffaudit.errors import ConfigError
from sffaudit.predictor.checkpoint import save_checkpoint
from sffaudit.predictor.dataset import (
    DatasetConfig,
    PredictorDataset,
    build_dataset,
    require_samples,
)
from sffaudit.predictor.features import N_FEATURES
from sffaudit.predictor.model import ClaimPredictor, ModelConfig, predictor_loss
from sffaudit.predictor.raster import RasterConfig

# The shipped checkpoint's shape (also what `sffaudit train-predictor` trains): a 32 x 32 crop
# of 1 m pixels (24 m ahead, 16 m to each side) and a narrow CNN, cheap enough to train in
# minutes on one thread and to run on every actor of a 5000-step log in the audit.
DEFAULT_DATASET = DatasetConfig(
    raster=RasterConfig(size_px=32, res_m=1.0, origin_col_px=8), step_stride=20, horizon=15,
    label_dt_s=0.2,
)
DEFAULT_MODEL: dict[str, Any] = {"conv_width": 8, "hidden": 128}


@dataclass(frozen=True)
class TrainConfig:
    """epochs over the dataset, batch_size samples, Adam lr with cosine decay, weight_decay,
    seed for init and shuffling, max_minutes wall-time budget (training stops at the first
    batch past it), threads for torch (capped at the machine's cores; 1 by default: on a
    shared 2-core machine one thread trained 4-10x faster than two, which spin-wait)."""

    epochs: int = 8
    batch_size: int = 256
    lr: float = 2e-3
    weight_decay: float = 1e-5
    seed: int = 0
    max_minutes: float = 10.0
    threads: int = 1
    class_weight: float = 0.5

    def __post_init__(self) -> None:
        finite = all(math.isfinite(v) for v in (self.lr, self.max_minutes, self.weight_decay))
        if (not finite or self.epochs < 1 or self.batch_size < 1 or self.lr <= 0
                or self.max_minutes <= 0 or self.seed < 0):
            raise ConfigError("TrainConfig needs epochs >= 1, batch_size >= 1, seed >= 0, and "
                              "finite lr > 0 and max_minutes > 0.")


def model_config_for(dataset: PredictorDataset, **overrides: Any) -> ModelConfig:
    """A ModelConfig whose input and output shapes fit `dataset`."""
    _, c, p, _ = dataset.raster_q.shape
    return ModelConfig(
        in_channels=c, raster_px=p, n_features=dataset.state.shape[1],
        horizon=dataset.future.shape[1], label_dt_s=float(dataset.label_dt_s), **overrides,
    )


def batch_tensors(dataset: PredictorDataset, index: np.ndarray) -> tuple[torch.Tensor, ...]:
    """raster (b, C, P, P) float32, state (b, F), speed (b,), future xy (b, H, 2)."""
    return (
        torch.from_numpy(dataset.raster(index)),
        torch.from_numpy(dataset.state[index]),
        torch.from_numpy(dataset.speed_mps[index]),
        torch.from_numpy(np.ascontiguousarray(dataset.future[index, :, :2])),
    )


def train(
    dataset: PredictorDataset,
    model_config: ModelConfig | None = None,
    config: TrainConfig | None = None,
    progress: bool = True,
) -> tuple[ClaimPredictor, list[dict[str, float]]]:
    """Train a fresh model on `dataset`. Returns the model (eval mode) and per-epoch means of
    loss, min_ade_m and ce (plus the epoch's seconds)."""
    cfg = config or TrainConfig()
    mcfg = model_config or model_config_for(dataset)
    if mcfg.n_features != N_FEATURES and mcfg.n_features != dataset.state.shape[1]:
        raise ConfigError("ModelConfig.n_features does not match the dataset's state vectors.")
    torch.set_num_threads(max(1, min(cfg.threads, os.cpu_count() or 1)))
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    model = ClaimPredictor(mcfg)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    n = len(dataset)
    per_epoch = max(1, (n + cfg.batch_size - 1) // cfg.batch_size)
    sched = torch.optim.lr_scheduler.OneCycleLR(
        opt, max_lr=cfg.lr, total_steps=cfg.epochs * per_epoch, pct_start=0.15
    )
    deadline = time.monotonic() + 60.0 * cfg.max_minutes
    history: list[dict[str, float]] = []
    columns = (TextColumn("{task.description}"), BarColumn(), TextColumn("{task.fields[msg]}"),
               TimeElapsedColumn())
    with Progress(*columns, disable=not progress, transient=False) as bar:
        task = bar.add_task("training predictor", total=cfg.epochs * per_epoch, msg="")
        out_of_time = False
        for epoch in range(cfg.epochs):
            model.train()
            t0 = time.monotonic()
            order = torch.randperm(n, generator=gen).numpy()
            sums = {"loss": 0.0, "min_ade_m": 0.0, "ce": 0.0}
            batches = 0
            for b in range(per_epoch):
                idx = np.sort(order[b * cfg.batch_size : (b + 1) * cfg.batch_size])
                raster, state, speed, fut = batch_tensors(dataset, idx)
                accel, logits = model(raster, state)
                loss, parts = predictor_loss(accel, logits, speed, fut, mcfg.label_dt_s,
                                             cfg.class_weight)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                torch.nn.utils.clip_grad_norm_(model.parameters(), 5.0)
                opt.step()
                sched.step()
                for k in sums:
                    sums[k] += parts[k]
                batches += 1
                bar.update(task, advance=1,
                           msg=f"epoch {epoch + 1} minADE {sums['min_ade_m'] / batches:.2f} m")
                if time.monotonic() > deadline:
                    out_of_time = True
                    break
            row = {k: v / max(batches, 1) for k, v in sums.items()}
            row["epoch"] = float(epoch + 1)
            row["seconds"] = time.monotonic() - t0
            history.append(row)
            if out_of_time:
                break
    model.eval()
    return model, history


def train_from_recordings(
    paths: Sequence[str | Path],
    out_path: str | Path,
    *,
    epochs: int = 4,
    seed: int = 0,
    max_minutes: float = 9.0,
    dataset_config: DatasetConfig | None = None,
    progress: bool = True,
    model_overrides: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Build a dataset from MCAP recordings (or RunLogs), train, and write `out_path` (.pt)
    plus its `.json`; `model_overrides`: ModelConfig fields (default DEFAULT_MODEL).
    Returns a summary: samples (in all and per recording, in the order given), epochs run,
    final loss terms, wall seconds and CPU seconds (`time.process_time`, this process) of the
    dataset and of the training, dataset build rate [samples/s], and the checkpoint path."""
    dcfg = dataset_config or DEFAULT_DATASET
    t0, c0 = time.monotonic(), time.process_time()
    tcfg = TrainConfig(epochs=epochs, seed=seed, max_minutes=max_minutes)
    dataset = require_samples(build_dataset(list(paths), dcfg, seed=seed), paths, dcfg)
    t_data, c_data = time.monotonic() - t0, time.process_time() - c0
    mcfg = model_config_for(dataset, **(DEFAULT_MODEL if model_overrides is None
                                        else model_overrides))
    model, history = train(dataset, mcfg, config=tcfg, progress=progress)
    t_train = time.monotonic() - t0 - t_data
    c_train = time.process_time() - c0 - c_data
    per_log = np.bincount(dataset.log_index, minlength=len(paths))
    summary: dict[str, Any] = {
        "samples": len(dataset),
        "samples_per_recording": [int(n) for n in per_log],
        "epochs_run": len(history),
        "final": history[-1] if history else {},
        "history": history,
        "dataset_seconds": t_data,
        "dataset_samples_per_s": len(dataset) / max(t_data, 1e-9),
        "train_seconds": t_train,
        "dataset_cpu_seconds": c_data,
        "train_cpu_seconds": c_train,
        "recordings": [Path(p).name if isinstance(p, (str, Path)) else "<RunLog>"
                       for p in paths],
        "train_config": asdict(tcfg),
        "dataset_config": {"step_stride": dcfg.step_stride, "horizon": dcfg.horizon,
                           "label_dt_s": dcfg.label_dt_s, "keep_fraction": dcfg.keep_fraction},
    }
    summary["checkpoint"] = str(save_checkpoint(model, dcfg.raster, out_path, info=summary))
    return summary
