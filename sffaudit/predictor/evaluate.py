"""Held-out evaluation of the predictor against kinematic baselines.

Metrics per method, at 1, 2 and 3 s: minADE / minFDE (best of the modes) and probability-
weighted ADE / FDE (sum over modes of p_m * error_m), in metres, on the realised future
positions of the dataset. Baselines have a single mode: constant velocity (`cv`), constant
longitudinal acceleration stopping at standstill (`ca`), and the braking safety procedure
`brake` (hold the current acceleration for a reaction time, then brake straight at the kind's
maximum deceleration to standstill).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from sffaudit.predictor.checkpoint import load_checkpoint
from sffaudit.predictor.dataset import (
    AGGRESSION_LEVELS,
    DatasetConfig,
    PredictorDataset,
    build_dataset,
    require_samples,
)
from sffaudit.predictor.model import ClaimPredictor, rollout

HORIZONS_S = (1.0, 2.0, 3.0)
BRAKE_REACTION_S = 0.5
_FINE_PER_LABEL = 8


def straight_line_rollout(
    speed_mps: np.ndarray, accel_mps2: np.ndarray, horizon: int, label_dt_s: float,
    reaction_s: float | None = None, brake_mps2: np.ndarray | None = None,
) -> np.ndarray:
    """Straight-ahead rollouts in the vehicle frame, speed clipped at 0.

    speed_mps, accel_mps2: (B,); with `reaction_s` and `brake_mps2` (B,, positive) the
    acceleration switches to -brake after the reaction time. Returns (B, 1, H, 2) [m] at
    t = (i + 1) * label_dt_s.
    """
    dt = label_dt_s / _FINE_PER_LABEL
    n_fine = horizon * _FINE_PER_LABEL
    t = (np.arange(n_fine) + 0.5) * dt
    a = np.broadcast_to(accel_mps2[:, None], (speed_mps.shape[0], n_fine)).copy()
    if reaction_s is not None and brake_mps2 is not None:
        a = np.where(t[None, :] >= reaction_s, -brake_mps2[:, None], a)
    v = np.empty((speed_mps.shape[0], n_fine + 1))
    v[:, 0] = speed_mps
    for i in range(n_fine):  # over time steps only; vectorised over samples
        v[:, i + 1] = np.maximum(v[:, i] + a[:, i] * dt, 0.0)
    s_fine = np.cumsum(0.5 * dt * (v[:, :-1] + v[:, 1:]), axis=1)
    s = s_fine[:, _FINE_PER_LABEL - 1 :: _FINE_PER_LABEL]
    return np.stack([s, np.zeros_like(s)], axis=-1)[:, None]


def model_rollouts(
    model: ClaimPredictor, dataset: PredictorDataset, batch: int = 1024
) -> tuple[np.ndarray, np.ndarray]:
    """The model's modes on every sample: xy (B, M, H, 2) [m] in the vehicle frame, probs (B, M)."""
    cfg = model.config
    xy_parts, prob_parts = [], []
    with torch.no_grad():
        for a in range(0, len(dataset), batch):
            idx = np.arange(a, min(a + batch, len(dataset)))
            accel, logits = model(torch.from_numpy(dataset.raster(idx)),
                                  torch.from_numpy(dataset.state[idx]))
            speed = torch.from_numpy(dataset.speed_mps[idx])[:, None].expand(-1, cfg.n_modes)
            xy_parts.append(rollout(accel, speed, cfg.label_dt_s).numpy())
            prob_parts.append(torch.softmax(logits, dim=1).numpy())
    return np.concatenate(xy_parts), np.concatenate(prob_parts)


def displacement_metrics(
    xy: np.ndarray, probs: np.ndarray, future_xy: np.ndarray, label_dt_s: float,
    horizons_s: Sequence[float] = HORIZONS_S,
) -> dict[str, np.ndarray]:
    """Per-sample metrics. xy (B, M, H, 2), probs (B, M), future_xy (B, H, 2). Returns
    arrays (B,) named minADE_1s, minFDE_1s, wADE_1s, wFDE_1s, ... for each horizon."""
    err = np.linalg.norm(xy - future_xy[:, None], axis=-1)  # (B, M, H)
    out = {}
    for h_s in horizons_s:
        n = min(round(h_s / label_dt_s), err.shape[-1])
        ade = err[..., :n].mean(-1)
        fde = err[..., n - 1]
        tag = f"{h_s:g}s"
        out[f"minADE_{tag}"] = ade.min(1)
        out[f"minFDE_{tag}"] = fde.min(1)
        out[f"wADE_{tag}"] = (probs * ade).sum(1)
        out[f"wFDE_{tag}"] = (probs * fde).sum(1)
    return out


def evaluate_dataset(model: ClaimPredictor | None, dataset: PredictorDataset) -> pd.DataFrame:
    """One row per (aggression, method) plus aggression "all": mean metrics and sample count."""
    dt = float(dataset.label_dt_s)
    h = dataset.future.shape[1]
    fut = dataset.future[..., :2].astype(np.float64)
    speed = dataset.speed_mps.astype(np.float64)
    acc = dataset.accel_mps2.astype(np.float64)
    one = np.ones((len(dataset), 1))
    methods: dict[str, tuple[np.ndarray, np.ndarray]] = {
        "cv": (straight_line_rollout(speed, np.zeros_like(speed), h, dt), one),
        "ca": (straight_line_rollout(speed, acc, h, dt), one),
        "brake": (straight_line_rollout(speed, acc, h, dt, BRAKE_REACTION_S,
                                        dataset.max_brake_mps2.astype(np.float64)), one),
    }
    if model is not None:
        methods["predictor"] = model_rollouts(model, dataset)
    names = np.array([*AGGRESSION_LEVELS, "unknown"])
    level = names[np.where(dataset.aggression >= 0, dataset.aggression, len(AGGRESSION_LEVELS))]
    rows = []
    for method, (xy, probs) in methods.items():
        per = pd.DataFrame(displacement_metrics(xy, probs, fut, dt))
        per["aggression"] = level
        for agg, grp in [*per.groupby("aggression", sort=False), ("all", per)]:
            row = {"aggression": agg, "method": method, "samples": len(grp)}
            row.update(grp.drop(columns="aggression").mean().to_dict())
            rows.append(row)
    order = {n: i for i, n in enumerate([*AGGRESSION_LEVELS, "unknown", "all"])}
    df = pd.DataFrame(rows)
    df["_o"] = df["aggression"].map(lambda a: order.get(a, 99))
    return df.sort_values(["_o", "method"], kind="stable").drop(columns="_o").reset_index(drop=True)


def evaluate_recordings(
    checkpoint: str | Path, paths: Sequence[str | Path], seed: int = 0
) -> pd.DataFrame:
    """Load a checkpoint, build held-out samples from `paths` with the checkpoint's raster and
    horizon, and return `evaluate_dataset`'s table."""
    model, raster, _ = load_checkpoint(checkpoint)
    cfg = DatasetConfig(raster=raster, horizon=model.config.horizon,
                        label_dt_s=model.config.label_dt_s)
    return evaluate_dataset(model, require_samples(build_dataset(list(paths), cfg, seed=seed),
                                                   paths, cfg))


def improvement_over(df: pd.DataFrame, baseline: str = "cv", metric: str = "minADE_3s"
                     ) -> pd.Series:
    """Per aggression: 1 - predictor / baseline for `metric` (0.3 = 30 % lower error)."""
    piv = df.pivot(index="aggression", columns="method", values=metric)
    return 1.0 - piv["predictor"] / piv[baseline]


def format_table(df: pd.DataFrame, horizons_s: Sequence[float] = HORIZONS_S) -> str:
    """A Markdown table of minADE / minFDE / wADE / wFDE per horizon [m]."""
    cols = ["aggression", "method", "samples"]
    for h_s in horizons_s:
        cols += [f"minADE_{h_s:g}s", f"minFDE_{h_s:g}s", f"wADE_{h_s:g}s", f"wFDE_{h_s:g}s"]
    cols = [c for c in cols if c in df.columns]
    head = "| " + " | ".join(cols) + " |"
    sep = "|" + "---|" * len(cols)
    lines = [head, sep]
    for _, r in df[cols].iterrows():
        cells = [f"{r[c]:.2f}" if isinstance(r[c], float) else str(r[c]) for c in cols]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def print_table(df: pd.DataFrame) -> None:
    """Print `format_table` through rich (the CLI's console)."""
    from rich.console import Console
    from rich.markdown import Markdown

    Console().print(Markdown(format_table(df)))
