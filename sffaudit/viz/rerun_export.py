"""Export an audit to a rerun `.rrd` file (rerun-sdk 0.41, offline, no viewer spawned).

Content, all on the `step` (sequence) and `time` (duration) timelines:
- `world/lanes` (static): lane centre lines from the log's road map;
- `world/vehicles`: every valid actor's box as a closed `LineStrips2D` outline (ego blue,
  collided actors red, others grey);
- `world/ego_force`: the total safety force on the ego (sum over its pairs with rho > 0) as an
  `Arrows2D` from the ego's centre, drawn only while rho > 0; its length is scaled to the run
  (2 m + 8 m * |F| / max |F|) because the force's unit (m*s) is not a length;
- `plots/rho/*`, `plots/controls/*`, `plots/speed/*`, `plots/margin/*`: `rr.Scalars` series;
- `events`, `trace`: `rr.TextLog` lines for the log events and the explained moments;
- a default blueprint: the top-down `Spatial2DView` beside a column of `TimeSeriesView`s.

Everything is sent with `send_columns` (one call per entity), never a per-step `rr.log` loop.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from sffaudit.log import ActorFlag

if TYPE_CHECKING:
    import rerun.blueprint as rrb

    from sffaudit.audit.result import AuditResult

APP_ID = "sffaudit"
EGO_RGBA = 0x1F77B4FF
OTHER_RGBA = 0x8C8C8CFF
COLLIDED_RGBA = 0xD62728FF
FORCE_RGBA = 0xE377C2FF
LANE_RGBA = 0xC8C8C8FF

# (entity, steps column, series name, RGBA)
SERIES: tuple[tuple[str, str, str, int], ...] = (
    ("plots/rho/ego_max_rho", "ego_max_rho", "ego max rho [m^2 s]", 0x7B2D8BFF),
    ("plots/rho/any_max_rho", "any_max_rho", "max rho any pair [m^2 s]", 0xBBBBBBFF),
    ("plots/controls/accel", "ego_accel_mps2", "executed accel [m/s^2]", 0x1F4E79FF),
    ("plots/controls/nominal", "decision_nominal_mps2", "nominal accel [m/s^2]", 0x9AA9B8FF),
    ("plots/controls/chosen", "decision_accel_mps2", "chosen accel [m/s^2]", 0xFF7F0EFF),
    ("plots/controls/steer", "ego_steer_rad", "steer [rad]", 0x2CA02CFF),
    ("plots/speed/ego", "ego_speed_mps", "ego speed [m/s]", 0x1F4E79FF),
    ("plots/margin/ego_min", "ego_min_margin", "ego min constraint margin [m^2]", 0x00787AFF),
)


def _vehicle_outlines(series: Any, ego_id: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closed box outlines of the valid actors, row-major over (step, actor).

    Returns strips (M, 5, 2) float32 [m], colors (M,) uint32 RGBA, lengths (T,) actors per step.
    """
    valid = np.asarray(series.valid, dtype=bool)
    x, y, yaw = series.x[valid], series.y[valid], series.yaw[valid]
    hl, hw = series.length[valid] / 2.0, series.width[valid] / 2.0
    c, s = np.cos(yaw), np.sin(yaw)
    lx = np.stack([hl, -hl, -hl, hl, hl], axis=-1)
    ly = np.stack([hw, hw, -hw, -hw, hw], axis=-1)
    wx = x[:, None] + c[:, None] * lx - s[:, None] * ly
    wy = y[:, None] + s[:, None] * lx + c[:, None] * ly
    strips = np.stack([wx, wy], axis=-1).astype(np.float32)
    ids = np.broadcast_to(np.asarray(series.ids)[None, :], valid.shape)[valid]
    collided = (np.asarray(series.flags)[valid] & np.uint32(ActorFlag.COLLIDED)) != 0
    colors = np.where(ids == ego_id, EGO_RGBA, np.where(collided, COLLIDED_RGBA, OTHER_RGBA))
    return strips, colors.astype(np.uint32), valid.sum(axis=1)


def _strips_arrow(strips: np.ndarray) -> Any:
    """(M, V, 2) float32 strips as the Arrow array of rerun's LineStrip2D component, built with
    vectorised offsets (rerun's own numpy path computes the offsets in a Python loop)."""
    import pyarrow as pa
    import rerun as rr

    m, v = strips.shape[:2]
    dtype = rr.components.LineStrip2DBatch._ARROW_DATATYPE
    inner = pa.FixedSizeListArray.from_arrays(
        pa.array(np.ascontiguousarray(strips, dtype=np.float32).reshape(-1)),
        type=dtype.value_type,
    )
    offsets = pa.array(np.arange(0, m * v + 1, v, dtype=np.int32))
    return pa.ListArray.from_arrays(offsets, inner, type=dtype)


def _ego_force(series: Any, steps: pd.DataFrame, pairs: pd.DataFrame, ego_id: int):
    """Per-step arrow (origin, vector) of the total safety force on the ego, (T, 2) each, and a
    (T,) bool mask of the steps where it is drawn (ego present and rho > 0)."""
    t_n = series.n_steps
    force = np.zeros((t_n, 2))
    col = series.column(ego_id) if ego_id >= 0 else -1
    if col < 0 or pairs is None or len(pairs) == 0:
        return np.zeros((t_n, 2)), force, np.zeros(t_n, dtype=bool)
    row_of = pd.Series(np.arange(t_n), index=np.asarray(series.steps))
    is_a = pairs["a_id"].to_numpy() == ego_id
    is_b = pairs["b_id"].to_numpy() == ego_id
    keep = is_a | is_b
    if keep.any():
        gx = np.where(is_a, pairs["grad_a_px"].to_numpy(), pairs["grad_b_px"].to_numpy())[keep]
        gy = np.where(is_a, pairs["grad_a_py"].to_numpy(), pairs["grad_b_py"].to_numpy())[keep]
        rows = row_of.reindex(pairs["step"].to_numpy()[keep]).to_numpy()
        ok = np.isfinite(rows) & np.isfinite(gx) & np.isfinite(gy)
        rows_i = rows[ok].astype(np.int64)
        np.add.at(force, rows_i, -np.stack([gx[ok], gy[ok]], axis=1))  # F = -grad rho
    rho = (
        steps["ego_max_rho"].to_numpy(dtype=np.float64)
        if "ego_max_rho" in steps and len(steps) == t_n
        else np.ones(t_n)
    )
    mag = np.linalg.norm(force, axis=1)
    show = series.valid[:, col] & (mag > 0) & (np.nan_to_num(rho) > 0)
    scale = mag[show].max() if show.any() else 1.0
    unit = force / np.maximum(mag, 1e-12)[:, None]
    vec = unit * (2.0 + 8.0 * mag / scale)[:, None]
    origin = np.stack([series.x[:, col], series.y[:, col]], axis=1)
    return origin, vec, show


def blueprint() -> rrb.Blueprint:
    """Top-down view beside the potential, controls, speed and margin plots, events below."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(origin="world", name="top-down scene"),
                rrb.TextLogView(origin="events", name="events"),
                row_shares=[4, 1],
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="plots/rho", name="safety potential rho"),
                rrb.TimeSeriesView(origin="plots/controls", name="controls"),
                rrb.TimeSeriesView(origin="plots/speed", name="speed"),
                rrb.TimeSeriesView(origin="plots/margin", name="constraint margin"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def _text_columns(
    rec: Any, entity: str, step: np.ndarray, t_s: np.ndarray, text: list[str], level: list[str]
) -> None:
    import rerun as rr

    if not text:
        return
    order = np.argsort(step, kind="stable")
    rec.send_columns(
        entity,
        [rr.TimeColumn("step", sequence=step[order]), rr.TimeColumn("time", duration=t_s[order])],
        rr.TextLog.columns(text=[text[i] for i in order], level=[level[i] for i in order]),
    )


def write_rrd(result: AuditResult, path: str | Path) -> Path:
    """Write the audit as a rerun recording to `path` (replaced atomically); returns the path.

    Set RERUN_ANALYTICS=0 (or run `rerun analytics disable`) on machines that must send nothing;
    writing a file spawns no viewer and opens no network connection.
    """
    import rerun as rr

    from sffaudit.atomic import atomic_path

    path = Path(path)
    log = result.log
    series = log.states
    ego_id = int(log.meta.ego_id)
    steps_df = result.steps
    seq = np.asarray(series.steps, dtype=np.int64)
    t_s = np.asarray(series.t_s, dtype=np.float64)
    times = [rr.TimeColumn("step", sequence=seq), rr.TimeColumn("time", duration=t_s)]

    with atomic_path(path) as tmp:
        rec = rr.RecordingStream(APP_ID, recording_id=str(log.sha256)[:32] or None)
        rec.save(tmp, default_blueprint=blueprint())
        rec.send_recording_name(log.path.name)
        rm = log.road_map
        lanes = [rm.lane_points(i).astype(np.float32) for i in range(rm.n_lanes)]
        rec.log("world/lanes", rr.LineStrips2D(lanes, colors=LANE_RGBA, radii=0.08), static=True)

        strips, colors, lengths = _vehicle_outlines(series, ego_id)
        rec.send_columns(
            "world/vehicles",
            times,
            rr.LineStrips2D.columns(strips=_strips_arrow(strips), colors=colors).partition(lengths),
        )

        origin, vec, show = _ego_force(series, steps_df, result.pairs, ego_id)
        n_arrow = show.astype(np.int64)
        rec.log(
            "world/ego_force", rr.Arrows2D.from_fields(colors=FORCE_RGBA, radii=0.15), static=True
        )
        rec.send_columns(
            "world/ego_force",
            times,
            rr.Arrows2D.columns(vectors=vec[show], origins=origin[show]).partition(n_arrow),
        )

        step_times = times
        if len(steps_df) and "step" in steps_df and not np.array_equal(steps_df["step"], seq):
            st = steps_df["step"].to_numpy(dtype=np.int64)
            tt = (
                steps_df["t_s"].to_numpy(dtype=np.float64)
                if "t_s" in steps_df
                else st * log.meta.dt_s
            )
            step_times = [rr.TimeColumn("step", sequence=st), rr.TimeColumn("time", duration=tt)]
        for entity, col, name, rgba in SERIES:
            if col not in steps_df or len(steps_df) == 0:
                continue
            values = pd.to_numeric(steps_df[col], errors="coerce").to_numpy(dtype=np.float64)
            rec.log(entity, rr.SeriesLines(colors=rgba, names=name, widths=1.5), static=True)
            rec.send_columns(entity, step_times, rr.Scalars.columns(scalars=values))

        ev = result.events
        _text_columns(
            rec,
            "events",
            np.array([e.step for e in ev], dtype=np.int64),
            np.array([float(e.t_s) for e in ev]),
            [f"{e.kind}: actor {e.actor} other {e.other} {e.detail}" for e in ev],
            ["WARN" if e.kind in ("collision", "red_light") else "INFO" for e in ev],
        )
        mo = result.moments
        _text_columns(
            rec,
            "trace",
            np.array([int(m.get("step", 0)) for m in mo], dtype=np.int64),
            np.array([float(m.get("t_s", 0.0) or 0.0) for m in mo]),
            [f"{m.get('why')}: {m.get('detail', '')} | {m.get('rationale', '')}" for m in mo],
            ["WARN" if m.get("why") == "collision" else "INFO" for m in mo],
        )
        rec.flush()
        rec.disconnect()
    return path
