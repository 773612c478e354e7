"""Bird's-eye-view rasteriser: vehicle-centred, heading-aligned crops of the map and traffic.

Crop convention (every crop, every channel): `crop[c, i, j]` samples the point
`x = (j + 0.5 - origin_col_px) * res_m` ahead of the vehicle centre and
`y = (i + 0.5 - size_px / 2) * res_m` to its left, in the vehicle's own frame. So the column
index j runs forward (the vehicle faces +j, "right") and the row index i runs to the vehicle's
left; `imshow(crop[c], origin="lower")` shows it as a map with the vehicle facing right.

Channels (`CHANNELS`): drivable area (0/1); lane centre line (0/1); lane direction relative
to the vehicle as cos and sin of (lane heading - vehicle yaw), on centre-line pixels, 0 elsewhere;
stop lines valued by their light state (`LIGHT_VALUE`); other vehicles (oriented boxes, 1);
other vehicles' speed / `speed_scale_mps` inside their boxes.

The static layers are drawn once per road map on a world-aligned grid (`StaticLayers`); crops
are nearest-neighbour gathers through rotated sampling grids, and boxes are drawn by testing the
pixel centres of a small window around each box, vectorised over all (crop, box) pairs. Crops of
recorded states (one instant, or samples of a whole series) are in `raster_states`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sffaudit.errors import ConfigError
from sffaudit.log.roadmap import RoadMap
from sffaudit.log.types import LightState

CHANNELS = (
    "drivable",
    "centre_line",
    "lane_dir_cos",
    "lane_dir_sin",
    "stop_line",
    "vehicles",
    "vehicle_speed",
)
CH_DRIVABLE, CH_CENTRE, CH_DIR_COS, CH_DIR_SIN, CH_STOP, CH_VEHICLES, CH_SPEED = range(7)

# Stop-line pixel values by light state; an unsignalised line gets the OFF value.
LIGHT_VALUE = {
    LightState.RED: 1.0,
    LightState.YELLOW: 0.6,
    LightState.GREEN: 0.3,
    LightState.OFF: 0.1,
}
UNSIGNALISED_VALUE = 0.1


MIN_CELL_M = 0.25  # finest world-grid cell [m]: the 466 m town then takes 3.6M cells
MAX_GRID_CELLS = 1 << 24  # world-grid cells (16 B each: 268 MB)
MAX_LANE_SAMPLES = 1 << 23  # (lane samples x lateral offsets) drawn at once (~45 B each)


@dataclass(frozen=True)
class RasterConfig:
    """Crop geometry. size_px: crop side [pixels]; res_m: metres per crop pixel;
    origin_col_px: column of the vehicle centre (so `(size_px - origin_col_px) * res_m` is seen
    ahead); static_oversample: the world grid is `res_m / static_oversample` per cell;
    centre_half_width_m: half thickness of the drawn centre lines; stop_depth_m: stop-line
    thickness along the lane; speed_scale_mps: speed that maps to 1.0 in the speed channel."""

    size_px: int = 48
    res_m: float = 0.75
    origin_col_px: int = 12
    static_oversample: int = 2
    centre_half_width_m: float = 0.45
    stop_depth_m: float = 1.0
    speed_scale_mps: float = 20.0

    def __post_init__(self) -> None:
        """Ranges that bound memory: the world grid has (map extent / cell)^2 cells, so a cell
        (res_m / static_oversample) below `MIN_CELL_M` is refused before anything is drawn."""
        ints = {"size_px": (8, 256), "static_oversample": (1, 8)}
        for name, (lo, hi) in ints.items():
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi):
                raise ConfigError(f"RasterConfig {name} is {v!r}, expected an integer {lo}..{hi}.")
        if not (isinstance(self.origin_col_px, int) and 0 <= self.origin_col_px < self.size_px):
            raise ConfigError(
                f"RasterConfig origin_col_px is {self.origin_col_px!r}, expected 0 <= it < size_px."
            )
        floats = {
            "res_m": (0.05, 5.0),
            "centre_half_width_m": (0.01, 5.0),
            "stop_depth_m": (0.01, 20.0),
            "speed_scale_mps": (0.1, 200.0),
        }
        for name, (lo, hi) in floats.items():
            v = getattr(self, name)
            ok = isinstance(v, int | float) and not isinstance(v, bool) and lo <= v <= hi
            if not ok:  # NaN fails the comparison too
                raise ConfigError(f"RasterConfig {name} is {v!r}, expected a number {lo}..{hi}.")
        if self.res_m / self.static_oversample < MIN_CELL_M:
            raise ConfigError(
                f"RasterConfig res_m / static_oversample is {self.res_m / self.static_oversample:g}"
                f" m, expected >= {MIN_CELL_M} m (a finer world grid does not fit in memory)."
            )

    @property
    def n_channels(self) -> int:
        return len(CHANNELS)

    @property
    def reach_m(self) -> float:
        """Radius [m] around the vehicle centre that covers the whole crop."""
        ahead = max(self.origin_col_px, self.size_px - self.origin_col_px) * self.res_m
        side = self.size_px / 2 * self.res_m
        return float(np.hypot(ahead, side))

    def local_grid(self) -> tuple[np.ndarray, np.ndarray]:
        """Pixel-centre coordinates in the vehicle frame: lx (W,) forward, ly (H,) left [m]."""
        j = np.arange(self.size_px)
        lx = (j + 0.5 - self.origin_col_px) * self.res_m
        ly = (j + 0.5 - self.size_px / 2) * self.res_m
        return lx, ly


@dataclass(frozen=True, eq=False)
class StaticLayers:
    """Map layers on a world-aligned grid. `table` (Hw*Ww + 1, 4) float32 holds per cell
    drivable, centre line, cos and sin of the world lane heading; the last row is all zeros and
    is what out-of-grid samples read. Cell (r, c) covers x in [x0 + c*cell, x0 + (c+1)*cell),
    y likewise with rows. `stop_xy` (S, 2), `stop_yaw` (S,), `stop_width_m` (S,) are the stop
    lines' centres, lane headings and lane widths; `stop_signal` (S,) their signal groups."""

    table: np.ndarray
    x0_m: float
    y0_m: float
    cell_m: float
    rows: int
    cols: int
    stop_xy: np.ndarray
    stop_yaw: np.ndarray
    stop_width_m: np.ndarray
    stop_signal: np.ndarray
    config: RasterConfig
    planes: np.ndarray | None = None

    def __post_init__(self) -> None:
        # the four layers as contiguous planes (4, Hw*Ww + 1), gathered by every render call
        if self.planes is None:
            object.__setattr__(self, "planes", np.ascontiguousarray(self.table.T))


def _resample_lanes(road_map: RoadMap, ds_m: float) -> tuple[np.ndarray, ...]:
    """Every lane resampled every `ds_m` metres: lane (Q,), x, y, heading (Q,)."""
    length = road_map.lane_length_m
    counts = np.floor(length / ds_m).astype(np.int64) + 2
    lane = np.repeat(np.arange(road_map.n_lanes), counts)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    k = np.arange(lane.shape[0]) - np.repeat(first, counts)
    s = np.minimum(k * ds_m, length[lane])
    x, y, heading = road_map.pose_at(lane, s)
    return lane, x, y, heading


def build_static_layers(road_map: RoadMap, config: RasterConfig | None = None) -> StaticLayers:
    """Draw the drivable area and directed centre lines of `road_map` on a world grid once."""
    cfg = config or RasterConfig()
    cell = cfg.res_m / cfg.static_oversample
    pad = float(np.max(road_map.width_m)) + 2 * cell
    lo = road_map.points.min(axis=0) - pad
    hi = road_map.points.max(axis=0) + pad
    cols = int(np.ceil((hi[0] - lo[0]) / cell))
    rows = int(np.ceil((hi[1] - lo[1]) / cell))
    ds = cell / 2
    samples = float(np.sum(np.floor(road_map.lane_length_m / ds) + 2)) * (
        2 * np.ceil(float(np.max(road_map.width_m)) / 2 / ds) + 1
    )
    if rows * cols > MAX_GRID_CELLS or samples > MAX_LANE_SAMPLES:
        raise ConfigError(
            f"The map '{road_map.name}' ({hi[0] - lo[0]:.0f} x {hi[1] - lo[1]:.0f} m) needs "
            f"{rows * cols} world-grid cells and {samples:.0f} lane samples at {cell:g} m, more "
            f"than {MAX_GRID_CELLS} and {MAX_LANE_SAMPLES}; use a coarser raster (res_m)."
        )
    grid = np.zeros((rows * cols + 1, 4), dtype=np.float32)

    lane, x, y, heading = _resample_lanes(road_map, ds)
    half_w = road_map.width_m[lane] / 2
    n_off = int(np.ceil(float(half_w.max()) / ds))
    off = np.arange(-n_off, n_off + 1) * ds  # (O,) lateral offsets, left positive
    nx, ny = -np.sin(heading), np.cos(heading)
    px = x[:, None] + nx[:, None] * off[None, :]
    py = y[:, None] + ny[:, None] * off[None, :]
    inside = np.abs(off)[None, :] <= half_w[:, None] + 1e-9
    c_idx = np.floor((px - lo[0]) / cell).astype(np.int64)
    r_idx = np.floor((py - lo[1]) / cell).astype(np.int64)
    flat = r_idx * cols + c_idx
    grid[flat[inside], 0] = 1.0
    # Road lanes are drawn after junction connectors so their direction wins where they touch.
    centre = inside & (np.abs(off)[None, :] <= cfg.centre_half_width_m)
    order = np.argsort(road_map.junction[lane] < 0, kind="stable")
    centre_o = centre[order]
    flat_o = flat[order][centre_o]
    head_o = np.broadcast_to(heading[order][:, None], centre.shape)[centre_o]
    grid[flat_o, 1] = 1.0
    grid[flat_o, 2] = np.cos(head_o)
    grid[flat_o, 3] = np.sin(head_o)

    sx, sy, syaw = road_map.pose_at(road_map.stop_lane, road_map.stop_s)
    return StaticLayers(
        table=grid,
        x0_m=float(lo[0]),
        y0_m=float(lo[1]),
        cell_m=cell,
        rows=rows,
        cols=cols,
        stop_xy=np.stack([sx, sy], axis=-1).reshape(-1, 2),
        stop_yaw=np.asarray(syaw, dtype=np.float64).reshape(-1),
        stop_width_m=road_map.width_m[road_map.stop_lane].astype(np.float64),
        stop_signal=road_map.stop_signal.astype(np.int64),
        config=cfg,
    )


def stop_values(static: StaticLayers, lights: np.ndarray | None, light_ids: np.ndarray | None
                ) -> np.ndarray:
    """Stop-line pixel values per row of `lights`.

    lights: (T, G') int `LightState` per signal column, or None; light_ids: (G',) signal-group
    index of each column. Returns (T, S) float32 (T = 1 if lights is None).
    """
    n_stop = static.stop_signal.shape[0]
    if lights is None or light_ids is None or np.size(light_ids) == 0:
        return np.full((1, n_stop), UNSIGNALISED_VALUE, dtype=np.float32)
    lights = np.atleast_2d(np.asarray(lights))
    light_ids = np.asarray(light_ids).astype(np.int64)
    lut = np.full(4, LIGHT_VALUE[LightState.OFF], dtype=np.float32)
    for state, value in LIGHT_VALUE.items():
        lut[int(state)] = value
    order = np.argsort(light_ids)
    pos = np.searchsorted(light_ids[order], static.stop_signal)
    pos = np.clip(pos, 0, light_ids.shape[0] - 1)
    col = order[pos]
    found = (static.stop_signal >= 0) & (light_ids[col] == static.stop_signal)
    state = np.clip(lights[:, col].astype(np.int64), 0, 3)
    return np.where(found[None, :], lut[state], np.float32(UNSIGNALISED_VALUE)).astype(np.float32)


def _draw_boxes(
    out: np.ndarray,
    cfg: RasterConfig,
    pose: np.ndarray,
    sample: np.ndarray,
    box: np.ndarray,
    channels: tuple[int, ...],
    values: np.ndarray,
) -> None:
    """Draw oriented boxes into `out` (B, C, H, W) in place.

    pose: (B, 3) crop poses x, y, yaw; sample: (Q,) crop of each box; box: (Q, 5) world x, y,
    yaw, length, width; values: (Q, len(channels)) written into those channels inside the box.
    """
    if sample.size == 0:
        return
    size, res = cfg.size_px, cfg.res_m
    px, py, pyaw = pose[sample, 0], pose[sample, 1], pose[sample, 2]
    c, s = np.cos(pyaw), np.sin(pyaw)
    dx, dy = box[:, 0] - px, box[:, 1] - py
    rx = c * dx + s * dy  # box centre in the crop frame [m]
    ry = -s * dx + c * dy
    ryaw = box[:, 2] - pyaw
    half_diag = float(np.max(np.hypot(box[:, 3], box[:, 4]))) / 2
    p = int(np.ceil(half_diag / res)) + 1
    win = np.arange(-p, p + 1)
    jc = np.floor(rx / res + cfg.origin_col_px).astype(np.int64)
    ic = np.floor(ry / res + size / 2).astype(np.int64)
    jj = jc[:, None, None] + win[None, None, :]  # (Q, 1, P)
    ii = ic[:, None, None] + win[None, :, None]  # (Q, P, 1)
    # pixel centre relative to the box centre, then into the box frame
    ex = (jj + 0.5 - cfg.origin_col_px) * res - rx[:, None, None]
    ey = (ii + 0.5 - size / 2) * res - ry[:, None, None]
    bc, bs = np.cos(ryaw)[:, None, None], np.sin(ryaw)[:, None, None]
    u = bc * ex + bs * ey
    v = -bs * ex + bc * ey
    inside = (np.abs(u) <= box[:, 3, None, None] / 2) & (np.abs(v) <= box[:, 4, None, None] / 2)
    # a box smaller than a pixel still marks the pixel holding its centre
    inside |= (win[None, :, None] == 0) & (win[None, None, :] == 0)
    inside &= (ii >= 0) & (ii < size) & (jj >= 0) & (jj < size)
    q, wi, wj = np.nonzero(inside)
    i_pix = ic[q] + win[wi]
    j_pix = jc[q] + win[wj]
    flat_out = out.reshape(-1)
    n_ch = out.shape[1]
    for k, ch in enumerate(channels):
        idx = ((sample[q] * n_ch + ch) * size + i_pix) * size + j_pix
        flat_out[idx] = values[q, k]


def render(
    static: StaticLayers,
    pose: np.ndarray,
    box_sample: np.ndarray,
    boxes: np.ndarray,
    stop_value: np.ndarray,
    chunk: int = 128,
) -> np.ndarray:
    """Render B crops.

    pose: (B, 3) x, y [m], yaw [rad] of each crop's vehicle; box_sample: (Q,) crop index of each
    other vehicle; boxes: (Q, 6) world x, y, yaw, length, width, speed of those vehicles;
    stop_value: (B, S) value of each stop line in each crop (0 = not drawn). Returns
    (B, C, H, W) float32 following the module's crop convention.
    """
    cfg = static.config
    pose = np.asarray(pose, dtype=np.float64).reshape(-1, 3)
    b_total = pose.shape[0]
    size = cfg.size_px
    out = np.zeros((b_total, cfg.n_channels, size, size), dtype=np.float32)
    lx, ly = cfg.local_grid()
    inv = 1.0 / static.cell_m
    # pixel-centre offsets in cells (H*W,), row i = y, column j = x
    LX = np.tile(lx * inv, size).astype(np.float32)
    LY = np.repeat(ly * inv, size).astype(np.float32)
    layers = static.planes
    hw = (size, size)
    for a in range(0, b_total, chunk):
        pz = pose[a : a + chunk]
        c = np.cos(pz[:, 2]).astype(np.float32)[:, None]
        s = np.sin(pz[:, 2]).astype(np.float32)[:, None]
        cx = ((pz[:, 0] - static.x0_m) * inv).astype(np.float32)[:, None]
        cy = ((pz[:, 1] - static.y0_m) * inv).astype(np.float32)[:, None]
        # out-of-grid samples clip onto the grid's border ring, which is always empty
        col = np.clip(cx + c * LX - s * LY, 0, static.cols - 1).astype(np.int32)
        row = np.clip(cy + s * LX + c * LY, 0, static.rows - 1).astype(np.int32)
        idx = row * np.int32(static.cols) + col
        blk = out[a : a + chunk]
        shape = (blk.shape[0], *hw)
        blk[:, CH_DRIVABLE] = layers[0][idx].reshape(shape)
        blk[:, CH_CENTRE] = layers[1][idx].reshape(shape)
        cos_h = layers[2][idx]
        sin_h = layers[3][idx]
        blk[:, CH_DIR_COS] = (cos_h * c + sin_h * s).reshape(shape)
        blk[:, CH_DIR_SIN] = (sin_h * c - cos_h * s).reshape(shape)

    # stop lines: boxes across their lanes, only the ones within reach and with a value
    n_stop = static.stop_xy.shape[0]
    if n_stop:
        d = np.hypot(
            static.stop_xy[None, :, 0] - pose[:, None, 0],
            static.stop_xy[None, :, 1] - pose[:, None, 1],
        )
        near = (d < cfg.reach_m + static.stop_width_m[None, :]) & (stop_value > 0)
        b_idx, s_idx = np.nonzero(near)
        stop_box = np.stack(
            [
                static.stop_xy[s_idx, 0],
                static.stop_xy[s_idx, 1],
                static.stop_yaw[s_idx],
                np.full(s_idx.shape, cfg.stop_depth_m),
                static.stop_width_m[s_idx],
            ],
            axis=-1,
        )
        _draw_boxes(out, cfg, pose, b_idx, stop_box, (CH_STOP,), stop_value[b_idx, s_idx, None])

    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    if boxes.shape[0]:
        speed = np.clip(boxes[:, 5:6] / cfg.speed_scale_mps, -1.0, 1.0)
        vals = np.concatenate([np.ones_like(speed), speed], axis=1)
        _draw_boxes(out, cfg, pose, box_sample, boxes[:, :5], (CH_VEHICLES, CH_SPEED), vals)
    return out
