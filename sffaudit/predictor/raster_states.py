"""Crops of recorded states: every actor of one instant (`rasterize_states`, the policy's and
the predictor's online use) or many (row, actor) samples of a whole `StateSeries` at once
(`rasterize_series`, the dataset and the audit). Conventions as in `sffaudit.predictor.raster`."""

from __future__ import annotations

import numpy as np

from sffaudit.log.types import ActorStates, StateSeries
from sffaudit.predictor.raster import RasterConfig, StaticLayers, render, stop_values


def neighbour_pairs(
    cfg: RasterConfig,
    pose: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    length: np.ndarray,
    valid: np.ndarray,
    self_col: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Which actors fall into which crop.

    pose: (B, 3); x, y, length, valid: (B, N) the actors' columns as seen by each crop;
    self_col: (B,) the column of each crop's own vehicle (excluded). Returns (crop index (Q,),
    actor column (Q,)).
    """
    n = x.shape[1]
    d = np.hypot(x - pose[:, 0, None], y - pose[:, 1, None])
    near = valid & (d < cfg.reach_m + length) & (np.arange(n)[None, :] != self_col[:, None])
    return np.nonzero(near)


def rasterize_states(
    static: StaticLayers,
    states: ActorStates,
    rows: np.ndarray | None = None,
    lights: np.ndarray | None = None,
    light_ids: np.ndarray | None = None,
) -> np.ndarray:
    """Crops for actors `rows` (default all) of one instant.

    states: N actors; rows: (B,) int rows of `states`; lights: (G',) light states at this instant;
    light_ids: (G',) their signal-group indices. Returns (B, C, H, W) float32.
    """
    rows = np.arange(states.n) if rows is None else np.asarray(rows, dtype=np.int64)
    pose = np.stack([states.x[rows], states.y[rows], states.yaw[rows]], axis=-1)
    b = rows.shape[0]
    tile = np.broadcast_to
    bs, col = neighbour_pairs(
        static.config,
        pose,
        tile(states.x, (b, states.n)),
        tile(states.y, (b, states.n)),
        tile(states.length, (b, states.n)),
        np.ones((b, states.n), dtype=bool),
        rows,
    )
    boxes = np.stack(
        [states.x[col], states.y[col], states.yaw[col], states.length[col], states.width[col],
         states.speed[col]],
        axis=-1,
    )
    sv = stop_values(static, None if lights is None else np.asarray(lights)[None], light_ids)
    return render(static, pose, bs, boxes, np.broadcast_to(sv[0], (b, sv.shape[1])))


def rasterize_series(
    static: StaticLayers,
    series: StateSeries,
    steps: np.ndarray,
    cols: np.ndarray,
    stop_value_t: np.ndarray,
    chunk: int = 256,
    quantize: float | None = None,
) -> np.ndarray:
    """Crops for many (row, actor) samples of a `StateSeries` at once.

    steps: (B,) row indices into the series; cols: (B,) actor columns; stop_value_t: (T, S)
    stop-line values per row (from `stop_values`; a single row is broadcast). Returns
    (B, C, H, W) float32, or int8 `rint(crop * quantize)` when `quantize` is given (which
    keeps big datasets at a quarter of the memory).
    """
    steps = np.asarray(steps, dtype=np.int64)
    cols = np.asarray(cols, dtype=np.int64)
    cfg = static.config
    dtype = np.float32 if quantize is None else np.int8
    out = np.empty((steps.shape[0], cfg.n_channels, cfg.size_px, cfg.size_px), dtype=dtype)
    sv_rows = stop_value_t.shape[0]
    for a in range(0, steps.shape[0], chunk):
        k, j = steps[a : a + chunk], cols[a : a + chunk]
        pose = np.stack([series.x[k, j], series.y[k, j], series.yaw[k, j]], axis=-1)
        bs, col = neighbour_pairs(
            cfg, pose, series.x[k], series.y[k], series.length[k], series.valid[k], j
        )
        kk = k[bs]
        boxes = np.stack(
            [series.x[kk, col], series.y[kk, col], series.yaw[kk, col], series.length[kk, col],
             series.width[kk, col], series.speed[kk, col]],
            axis=-1,
        )
        sv = stop_value_t[np.minimum(k, sv_rows - 1)] if sv_rows > 1 else np.broadcast_to(
            stop_value_t[0], (k.shape[0], stop_value_t.shape[1]))
        crops = render(static, pose, bs, boxes, sv)
        if quantize is None:
            out[a : a + chunk] = crops
        else:
            np.rint(crops * quantize, out=crops)
            out[a : a + chunk] = crops
    return out
