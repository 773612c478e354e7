"""Export an audit to a rerun `.rrd` file (rerun-sdk >= 0.41, offline, no viewer spawned).

Content, all on the `step` (sequence) and `time` (duration) timelines:
- `world/lanes` (static): lane centre lines from the log's road map;
- `world/vehicles/<id>`: one entity per actor (click it in the view), its box as a closed
  `LineStrips2D` outline while it exists (ego blue, collided red, others grey) and a static
  label "id kind"; an empty strip list the step after it leaves clears it;
- `world/claims/ego`, `world/claims/binding`: the claimed sets of the ego and of the actor its
  potential is largest with (`ego_rho_actor`), as the outlines of their safety-procedure
  footprints every 0.5 s (`viz.claim_footprints`, the audit's procedure and vehicle specs);
- `world/ego_force`: the total safety force on the ego (sum over its pairs with rho > 0) as an
  `Arrows2D` from the ego's centre, drawn only while rho > 0; its length is scaled to the run
  (2 m + 8 m * |F| / max |F|) because the force's unit (m*s) is not a length;
- `plots/rho/*`, `plots/controls/*`, `plots/speed/*`, `plots/margin/*`, `plots/rss/*`
  (longitudinal safe and current distance [m], dangerous 0/1), `plots/ttc/*` (min TTC [s], gaps
  where there is none): `rr.Scalars` series from the audit's step columns;
- `events`, `trace`: `rr.TextLog` lines for the log events and the explained moments;
- a default blueprint: the top-down `Spatial2DView` and the trace and events `TextLogView`s
  beside a column of `TimeSeriesView`s.

Everything is sent with `send_columns` (one call per entity, vectorised over steps), never a
per-step `rr.log` loop.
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
    ("plots/rss/safe_lon", "rss_lon_safe_m", "RSS safe longitudinal distance [m]", 0xD62728FF),
    ("plots/rss/current_lon", "rss_lon_current_m", "longitudinal gap [m]", 0x1F4E79FF),
    ("plots/rss/dangerous", "rss_dangerous", "RSS dangerous (1 = yes)", 0xFF7F0EFF),
    ("plots/ttc/min_ttc", "min_ttc_s", "min TTC [s]", 0x9467BDFF),
)
CLAIM_EGO_RGBA = 0x1F77B4B0
CLAIM_BINDING_RGBA = 0xD62728B0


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


def _kind_names() -> dict[int, str]:
    from sffaudit.log import ActorKind

    return {int(k): k.name.lower().replace("_", " ") for k in ActorKind}


def _send_vehicles(rec: Any, series: Any, ego_id: int, times: list[Any]) -> list[str]:
    """One entity per actor: its outline (per step, `send_columns`) and static label; returns
    the entity paths."""
    import rerun as rr

    strips, colors, lengths = _vehicle_outlines(series, ego_id)
    valid = np.asarray(series.valid, dtype=bool)
    t_n, n = valid.shape
    # row-major (step, actor) order of `strips` -> index of each valid cell
    cell = np.full(valid.shape, -1, dtype=np.int64)
    cell[valid] = np.arange(int(valid.sum()))
    names = _kind_names()
    seq, dur = times
    paths = []
    for j in range(n):  # one entity per actor: one call each, vectorised over its steps
        rows = np.flatnonzero(valid[:, j])
        if rows.size == 0:
            continue
        span = np.arange(rows[0], min(rows[-1] + 2, t_n))  # one step past the end clears it
        here = valid[span, j]
        aid = int(series.ids[j])
        path = f"world/vehicles/{aid}"
        kind = names.get(int(series.kind[rows[0], j]), "actor")
        label = f"{'ego ' if aid == ego_id else ''}{aid} {kind}"
        rec.log(path, rr.LineStrips2D.from_fields(labels=[label], radii=0.06), static=True)
        idx = cell[span[here], j]
        rec.send_columns(
            path,
            [rr.TimeColumn("step", sequence=seq[span]), rr.TimeColumn("time", duration=dur[span])],
            rr.LineStrips2D.columns(
                strips=_strips_arrow(strips[idx]), colors=colors[idx]
            ).partition(here.astype(np.int64)),
        )
        paths.append(path)
    del lengths
    return paths


def _claim_rows(series: Any, steps: pd.DataFrame, ego_id: int) -> dict[str, np.ndarray]:
    """(T,) column of the series to draw claims for, per role: the ego, and the actor its
    potential is largest with (`ego_rho_actor`); -1 where there is none."""
    t_n = series.n_steps
    valid = np.asarray(series.valid, dtype=bool)
    ego = np.full(t_n, series.column(ego_id), dtype=np.int64)
    ego[(ego < 0) | ~valid[np.arange(t_n), np.maximum(ego, 0)]] = -1
    bind = np.full(t_n, -1, dtype=np.int64)
    if "ego_rho_actor" in steps and "step" in steps and len(steps):
        actor = (
            steps.set_index("step")["ego_rho_actor"]
            .reindex(np.asarray(series.steps))
            .fillna(-1)
            .to_numpy(dtype=np.int64)
        )
        ids = np.asarray(series.ids, dtype=np.int64)
        order = np.argsort(ids, kind="stable")
        pos = np.clip(np.searchsorted(ids[order], actor), 0, max(ids.size - 1, 0))
        hit = (ids[order][pos] == actor) & (actor >= 0) if ids.size else actor < -1
        bind = np.where(hit, order[pos] if ids.size else -1, -1).astype(np.int64)
        ok = bind >= 0
        ok[ok] = valid[np.flatnonzero(ok), bind[ok]]
        bind[~ok] = -1
    return {"ego": ego, "binding": bind}


def _claim_strips(series: Any, cols: np.ndarray, road_map: Any, specs: Any) -> tuple[Any, Any]:
    """Closed outlines (M, 5, 2) of the claim footprints of series column cols[k] at each step
    k (none where cols[k] < 0) and the (T,) count per step. The procedure does not depend on
    the absolute time, so every row is evaluated at t0 = 0 in one vectorised call."""
    from sffaudit.audit.result import AuditConfig
    from sffaudit.audit.run import sff_config_for
    from sffaudit.log import ActorStates
    from sffaudit.viz.claim_footprints import brake_lut, claim_footprints

    counts = np.zeros(series.n_steps, dtype=np.int64)
    rows = np.flatnonzero(cols >= 0)
    if rows.size == 0:
        return np.zeros((0, 5, 2), np.float32), counts
    c = cols[rows]
    fields = {f: getattr(series, f)[rows, c] for f in ActorStates.field_names() if f != "id"}
    states = ActorStates.from_arrays(id=np.asarray(series.ids)[c], **fields)
    feet = claim_footprints(
        states,
        road_map,
        sff_config_for(AuditConfig()),
        brake_by_kind=brake_lut(specs),
        t0_s=0.0,
    )
    closed = np.concatenate([feet.corners, feet.corners[:, :, :1]], axis=2)  # (R, J, 5, 2)
    counts[rows] = feet.count
    return closed[feet.valid()].astype(np.float32), counts


def _float_column(col: pd.Series) -> np.ndarray:
    """A step column as float64 with NaN for missing and non-finite values (gaps in a plot)."""
    values = np.array(pd.to_numeric(col.astype("object"), errors="coerce"), dtype=np.float64)
    values[~np.isfinite(values)] = np.nan
    return values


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
    """Top-down view with the trace and events below it, beside the potential, RSS, TTC,
    controls, speed and margin plots."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(origin="world", name="top-down scene"),
                rrb.Horizontal(
                    rrb.TextLogView(origin="trace", name="trace: explained moments"),
                    rrb.TextLogView(origin="events", name="events"),
                ),
                row_shares=[3, 1],
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="plots/rho", name="safety potential rho"),
                rrb.TimeSeriesView(origin="plots/rss", name="RSS longitudinal"),
                rrb.TimeSeriesView(origin="plots/ttc", name="time to collision"),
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

    # Built in memory and written by us: rerun's own file sink blocks for ever when its write
    # fails (a full disk), whereas a failed write here is an OSError like any other.
    rec = rr.RecordingStream(APP_ID, recording_id=str(log.sha256)[:32] or None)
    memory = rec.memory_recording()
    rr.send_blueprint(blueprint(), make_active=False, make_default=True, recording=rec)
    rec.send_recording_name(log.path.name)
    rm = log.road_map
    lanes = [rm.lane_points(i).astype(np.float32) for i in range(rm.n_lanes)]
    rec.log("world/lanes", rr.LineStrips2D(lanes, colors=LANE_RGBA, radii=0.08), static=True)

    _send_vehicles(rec, series, ego_id, [seq, t_s])
    for role, cols in _claim_rows(series, steps_df, ego_id).items():
        claim, counts = _claim_strips(series, cols, rm, log.meta.specs)
        rgba = CLAIM_EGO_RGBA if role == "ego" else CLAIM_BINDING_RGBA
        entity = f"world/claims/{role}"
        rec.log(entity, rr.LineStrips2D.from_fields(colors=rgba, radii=0.05), static=True)
        strips = rr.LineStrips2D.columns(strips=_strips_arrow(claim))
        rec.send_columns(entity, times, strips.partition(counts))

    origin, vec, show = _ego_force(series, steps_df, result.pairs, ego_id)
    n_arrow = show.astype(np.int64)
    rec.log("world/ego_force", rr.Arrows2D.from_fields(colors=FORCE_RGBA, radii=0.15), static=True)
    rec.send_columns(
        "world/ego_force",
        times,
        rr.Arrows2D.columns(vectors=vec[show], origins=origin[show]).partition(n_arrow),
    )

    step_times = times
    if len(steps_df) and "step" in steps_df and not np.array_equal(steps_df["step"], seq):
        st = steps_df["step"].to_numpy(dtype=np.int64)
        tt = steps_df["t_s"].to_numpy(dtype=np.float64) if "t_s" in steps_df else st * log.meta.dt_s
        step_times = [rr.TimeColumn("step", sequence=st), rr.TimeColumn("time", duration=tt)]
    for entity, col, name, rgba in SERIES:
        if col not in steps_df or len(steps_df) == 0:
            continue
        values = _float_column(steps_df[col])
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
    data = memory.drain_as_bytes()
    rec.disconnect()
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return path
