"""Training samples from recordings: crops, state vectors and realised future motion.

A sample is (log, step k, actor j) where the actor stays valid for the whole label horizon.
Labels are the actor's realised accelerations over the next `horizon` intervals of
`label_dt_s`, as finite differences of its logged velocity `speed * (cos yaw, sin yaw)`,
expressed in the actor's frame at step k (x forward, y left): `accel[i] = R(-yaw_k)
(v(t_k + (i+1) dt) - v(t_k + i dt)) / dt`. Beside them the realised future positions and
headings in the same frame, which the evaluation scores against.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from sffaudit.errors import ConfigError, InputFileError
from sffaudit.log.names import LEVEL_TITLES
from sffaudit.log.roadmap import RoadMap
from sffaudit.log.types import RunMeta, StateSeries
from sffaudit.predictor.features import KindTable, state_features
from sffaudit.predictor.raster import RasterConfig, build_static_layers, stop_values
from sffaudit.predictor.raster_states import rasterize_series

AGGRESSION_LEVELS = LEVEL_TITLES  # the registry's levels as the paper writes them
RASTER_QUANT = 127.0


class LogLike(Protocol):
    """What the dataset needs of a `RunLog` (`sffaudit.log.read(path)`)."""

    states: StateSeries
    road_map: RoadMap
    lights: np.ndarray | None  # (T, G) int LightState
    light_ids: np.ndarray | None  # (G,) signal-group ids
    meta: RunMeta


@dataclass(frozen=True)
class DatasetConfig:
    """Sampling: every `step_stride`-th step, a `keep_fraction` of the eligible actors there,
    labels over `horizon` intervals of `label_dt_s` [s] (default 15 x 0.2 s = 3 s)."""

    raster: RasterConfig = RasterConfig()
    step_stride: int = 5
    horizon: int = 15
    label_dt_s: float = 0.2
    keep_fraction: float = 1.0

    def __post_init__(self) -> None:
        if self.step_stride < 1 or self.horizon < 1 or self.label_dt_s <= 0:
            raise ConfigError("DatasetConfig needs step_stride >= 1, horizon >= 1, label_dt_s > 0.")
        if not 0 < self.keep_fraction <= 1:
            raise ConfigError("DatasetConfig.keep_fraction must lie in (0, 1].")


def aggression_name(scenario: Mapping[str, Any] | None) -> str:
    """The aggression level of a scenario dict, leniently: a name, an index, or a dict."""
    value: Any = (scenario or {}).get("aggression", None)
    if isinstance(value, Mapping):
        for key in ("name", "level", "label", "index"):
            if key in value:
                value = value[key]
                break
    if isinstance(value, bool) or value is None:
        return "unknown"
    if isinstance(value, (int, np.integer)):
        return AGGRESSION_LEVELS[int(value)] if 0 <= int(value) < 4 else str(int(value))
    name = str(value).strip()
    for level in AGGRESSION_LEVELS:
        if name.lower() in (level.lower(), level[:3].lower(), f"{level.lower()}_aggression"):
            return level
    return name or "unknown"


def log_dt_s(log: LogLike) -> float:
    """Step length [s] from the metadata, else from the step times."""
    dt = float(getattr(log.meta, "dt_s", 0.0) or 0.0)
    if dt > 0:
        return dt
    t = np.asarray(log.states.t_s)
    if t.shape[0] < 2:
        raise InputFileError("The recording has fewer than 2 steps; no predictor labels fit.")
    return float(np.median(np.diff(t)))


def label_stride(dt_s: float, label_dt_s: float) -> int:
    """Steps per label interval; `label_dt_s` must be a whole number of steps."""
    r = round(label_dt_s / dt_s)
    if r < 1 or abs(r * dt_s - label_dt_s) > 1e-6:
        raise ConfigError(
            f"label_dt_s={label_dt_s} is not a whole number of log steps of {dt_s} s; "
            "choose a multiple of the log's dt."
        )
    return int(r)


def eligible_samples(
    series: StateSeries, stride: int, horizon: int, step_stride: int
) -> tuple[np.ndarray, np.ndarray]:
    """(row k (B,), column j (B,)) where actor j is valid from k through k + stride * horizon."""
    span = stride * horizon
    t = series.n_steps
    if t <= span:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    csum = np.concatenate(
        [np.zeros((1, series.n_actors), np.int64), np.cumsum(series.valid, axis=0)]
    )
    k_all = np.arange(0, t - span, step_stride)
    full = (csum[k_all + span + 1] - csum[k_all]) == span + 1  # (K, N)
    rows, cols = np.nonzero(full)
    return k_all[rows], cols.astype(np.int64)


def horizon_labels(
    series: StateSeries, steps: np.ndarray, cols: np.ndarray, stride: int, horizon: int,
    label_dt_s: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Labels for samples (steps (B,), cols (B,)).

    Returns accel (B, H, 2) [m/s^2] and future (B, H, 3) x, y [m], yaw [rad] at
    t_k + (i+1) * label_dt_s, all in the actor's frame at step k.
    """
    idx = steps[:, None] + stride * np.arange(horizon + 1)[None, :]  # (B, H+1)
    c = cols[:, None]
    yaw = series.yaw[idx, c]
    speed = series.speed[idx, c]
    vx, vy = speed * np.cos(yaw), speed * np.sin(yaw)
    ax, ay = np.diff(vx, axis=1) / label_dt_s, np.diff(vy, axis=1) / label_dt_s
    c0, s0 = np.cos(yaw[:, :1]), np.sin(yaw[:, :1])
    accel = np.stack([c0 * ax + s0 * ay, -s0 * ax + c0 * ay], axis=-1)
    dx = series.x[idx[:, 1:], c] - series.x[idx[:, :1], c]
    dy = series.y[idx[:, 1:], c] - series.y[idx[:, :1], c]
    dyaw = (yaw[:, 1:] - yaw[:, :1] + np.pi) % (2 * np.pi) - np.pi
    future = np.stack([c0 * dx + s0 * dy, -s0 * dx + c0 * dy, dyaw], axis=-1)
    return accel.astype(np.float32), future.astype(np.float32)


@dataclass(frozen=True)
class PredictorDataset:
    """Samples, all arrays with leading axis B.

    raster_q (B, C, H, W) int8: crops * 127 rounded; state (B, F) float32 scaled features;
    accel (B, Hz, 2) and future (B, Hz, 3): labels (see module doc); speed_mps (B,),
    accel_mps2 (B,), max_brake_mps2 (B,): the current motion and brake capability for the
    baselines; aggression (B,) int16 index into `AGGRESSION_LEVELS` (-1 unknown); log_index,
    step, actor_id (B,) int64: where each sample came from; label_dt_s (): the label interval.
    """

    raster_q: np.ndarray
    state: np.ndarray
    accel: np.ndarray
    future: np.ndarray
    speed_mps: np.ndarray
    accel_mps2: np.ndarray
    max_brake_mps2: np.ndarray
    aggression: np.ndarray
    log_index: np.ndarray
    step: np.ndarray
    actor_id: np.ndarray
    label_dt_s: np.ndarray

    def __len__(self) -> int:
        return int(self.state.shape[0])

    def raster(self, index: Any = slice(None)) -> np.ndarray:
        """(b, C, H, W) float32 crops of the selected samples."""
        return self.raster_q[index].astype(np.float32) / RASTER_QUANT

    def take(self, index: np.ndarray) -> PredictorDataset:
        arrays = {f.name: getattr(self, f.name) for f in fields(self)}
        return PredictorDataset(
            **{k: (v if k == "label_dt_s" else v[index]) for k, v in arrays.items()}
        )

    def save(self, path: str | Path) -> None:
        np.savez(path, **{f.name: getattr(self, f.name) for f in fields(self)})

    @classmethod
    def load(cls, path: str | Path) -> PredictorDataset:
        try:
            with np.load(path, allow_pickle=False) as z:
                return cls(**{f.name: z[f.name] for f in fields(cls)})
        except (OSError, KeyError, ValueError) as exc:
            raise InputFileError(
                f"{path}: not a predictor dataset written by PredictorDataset.save ({exc})."
            ) from None

    @classmethod
    def concat(cls, parts: Sequence[PredictorDataset]) -> PredictorDataset:
        if not parts:
            raise InputFileError("No predictor samples: the recordings are too short or empty.")
        out = {}
        for f in fields(cls):
            arrays = [getattr(p, f.name) for p in parts]
            out[f.name] = arrays[0] if f.name == "label_dt_s" else np.concatenate(arrays)
        return cls(**out)


def samples_from_log(
    log: LogLike,
    config: DatasetConfig,
    rng: np.random.Generator,
    log_index: int = 0,
) -> PredictorDataset:
    """Every eligible sample of one log (a `keep_fraction` of them, drawn with `rng`)."""
    series = log.states
    dt = log_dt_s(log)
    stride = label_stride(dt, config.label_dt_s)
    steps, cols = eligible_samples(series, stride, config.horizon, config.step_stride)
    if config.keep_fraction < 1 and steps.size:
        keep = rng.random(steps.shape[0]) < config.keep_fraction
        steps, cols = steps[keep], cols[keep]
    static = build_static_layers(log.road_map, config.raster)
    sv = stop_values(static, log.lights, log.light_ids)
    raster_q = rasterize_series(static, series, steps, cols, sv, quantize=RASTER_QUANT)
    accel, future = horizon_labels(series, steps, cols, stride, config.horizon, config.label_dt_s)
    kinds = KindTable.from_specs(getattr(log.meta, "vehicle_specs", None))
    kind = series.kind[steps, cols]
    state = state_features(
        kind,
        series.speed[steps, cols],
        series.accel[steps, cols],
        series.steer[steps, cols],
        series.length[steps, cols],
        series.width[steps, cols],
        series.lane[steps, cols],
        series.flags[steps, cols],
        log.road_map,
        kinds,
    )
    level = aggression_name(getattr(log.meta, "scenario", None))
    agg = AGGRESSION_LEVELS.index(level) if level in AGGRESSION_LEVELS else -1
    b = steps.shape[0]
    return PredictorDataset(
        raster_q=raster_q,
        state=state,
        accel=accel,
        future=future,
        speed_mps=series.speed[steps, cols].astype(np.float32),
        accel_mps2=series.accel[steps, cols].astype(np.float32),
        max_brake_mps2=kinds.brake_for(kind).astype(np.float32),
        aggression=np.full(b, agg, dtype=np.int16),
        log_index=np.full(b, log_index, dtype=np.int64),
        step=series.steps[steps].astype(np.int64),
        actor_id=series.ids[cols].astype(np.int64),
        label_dt_s=np.asarray(config.label_dt_s, dtype=np.float64),
    )


def read_log(path: str | Path) -> LogLike:
    """`sffaudit.log.read(path)`, imported late so this package loads before the reader does."""
    try:
        from sffaudit.log import read
    except ImportError:
        from sffaudit.log.reader import read
    return read(path)


def require_samples(
    dataset: PredictorDataset, logs: Sequence[LogLike | str | Path], config: DatasetConfig
) -> PredictorDataset:
    """`dataset`, or `InputFileError` naming the recordings when it holds no sample (every
    recording shorter than the label horizon, or without actors)."""
    if len(dataset):
        return dataset
    names = ", ".join(str(p) if isinstance(p, (str, Path)) else "<RunLog>" for p in logs)
    horizon_s = config.horizon * config.label_dt_s
    raise InputFileError(
        f"{names or 'no recordings'}: no samples (a sample needs an actor followed for "
        f"{horizon_s:g} s, horizon {config.horizon} x {config.label_dt_s:g} s); give longer "
        "recordings."
    )


def build_dataset(
    logs: Sequence[LogLike | str | Path],
    config: DatasetConfig | None = None,
    seed: int = 0,
) -> PredictorDataset:
    """Samples of every log (RunLogs or MCAP paths), concatenated in order."""
    cfg = config or DatasetConfig()
    rng = np.random.default_rng(seed)
    parts = []
    for i, log in enumerate(logs):
        run = read_log(log) if isinstance(log, (str, Path)) else log
        parts.append(samples_from_log(run, cfg, rng, log_index=i))
    return PredictorDataset.concat(parts)
