"""SOTIF triggering conditions (ISO 21448), tagged on events.

Each detector looks at the log alone and returns derived events of kind "trigger" with a tag:
- red_light_runner: another actor crossed a stop line on red within `near_m` of the ego;
- cut_in / forced_lane_change: another actor changed into the ego's lane ahead within `near_m`
  along the lane (forced when the actor was flagged as ignoring the surroundings);
- sudden_braking_ahead: the actor ahead of the ego in its corridor began braking harder than
  `hard_brake_mps2`;
- junction_conflict: the ego and another actor on connectors of the same junction with rho > 0.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from sffaudit.log.findings import AuditEvent
from sffaudit.log.names import HARD_BRAKE_MPS2
from sffaudit.log.roadmap import RoadMap
from sffaudit.log.types import ActorFlag, StateSeries


def _event(
    step: int, t_s: float, tag: str, actor: int, x: float, y: float, detail: str, ego_id: int
) -> AuditEvent:
    """A trigger event: `actor` is the other actor, `other` the ego it concerns."""
    return AuditEvent(
        step=int(step),
        t_s=float(t_s),
        kind="trigger",
        actor=int(actor),
        other=int(ego_id),
        x=float(x),
        y=float(y),
        detail=detail,
        tags=(tag,),
    )


def detect_triggers(
    series: StateSeries,
    events: Sequence[AuditEvent],
    pairs: pd.DataFrame,
    road_map: RoadMap,
    ego_id: int,
    *,
    near_m: float = 40.0,
    hard_brake_mps2: float = HARD_BRAKE_MPS2,
) -> list[AuditEvent]:
    """Derived trigger events, sorted by step."""
    if ego_id < 0:
        return []
    e = series.column(ego_id)
    if e < 0:
        return []
    row_of_step = {int(s): i for i, s in enumerate(series.steps)}
    out: list[AuditEvent] = []

    def dist(row: int, col: int) -> float:
        return float(
            np.hypot(series.x[row, col] - series.x[row, e], series.y[row, col] - series.y[row, e])
        )

    for ev in events:
        row = row_of_step.get(ev.step)
        col = series.column(ev.actor)
        if (
            row is None
            or col < 0
            or col == e
            or not series.valid[row, col]
            or not series.valid[row, e]
        ):
            continue
        if ev.kind == "red_light" and dist(row, col) < near_m:
            out.append(
                _event(
                    ev.step,
                    ev.t_s,
                    "red_light_runner",
                    ev.actor,
                    ev.x,
                    ev.y,
                    f"#{ev.actor} ran a red light {dist(row, col):.1f} m from the ego",
                    ego_id,
                )
            )
        elif ev.kind == "lane_change" and 0 <= series.lane[row, e] == series.lane[row, col]:
            ahead = _ahead_along_lane(series, road_map, row, e, col)
            if 0 < ahead < near_m:
                forced = bool(series.flags[row, col] & np.uint32(ActorFlag.IGNORING_VEHICLES))
                tag = "forced_lane_change" if forced else "cut_in"
                out.append(
                    _event(
                        ev.step,
                        ev.t_s,
                        tag,
                        ev.actor,
                        ev.x,
                        ev.y,
                        f"#{ev.actor} cut in {ahead:.1f} m ahead of the ego"
                        + (" ignoring the surroundings" if forced else ""),
                        ego_id,
                    )
                )
    out.extend(_sudden_braking(series, e, near_m, hard_brake_mps2, ego_id))
    out.extend(_junction_conflicts(series, pairs, road_map, ego_id, e))
    return sorted(out, key=lambda d: (d.step, d.detail))


def _ahead_along_lane(series: StateSeries, road_map: RoadMap, row: int, e: int, col: int) -> float:
    """How far [m] actor column `col` is ahead of the ego (column `e`) along the lane both are
    on at state row `row`: the difference of their arc lengths on its centre line (a straight
    projection on the ego's heading is wrong on a curved lane: a car round the corner, 100 m
    on, projects to 30 m)."""
    lane = int(series.lane[row, e])
    xy = np.array([[series.x[row, e], series.y[row, e]], [series.x[row, col], series.y[row, col]]])
    _, s_m, _, _ = road_map.project(xy, lanes=np.array([lane, lane]))
    return float(s_m[1] - s_m[0])


def _sudden_braking(
    series: StateSeries, e: int, near_m: float, hard_brake_mps2: float, ego_id: int
) -> list[AuditEvent]:
    """Onsets of hard braking by an actor in the ego's corridor ahead; vectorised over (T, N)."""
    c, s = np.cos(series.yaw[:, e : e + 1]), np.sin(series.yaw[:, e : e + 1])
    dx, dy = series.x - series.x[:, e : e + 1], series.y - series.y[:, e : e + 1]
    ahead = c * dx + s * dy
    lateral = np.abs(-s * dx + c * dy)
    in_path = (
        series.valid & series.valid[:, e : e + 1] & (ahead > 0) & (ahead < near_m) & (lateral < 2.0)
    )
    in_path[:, e] = False
    hard = in_path & (series.accel < -hard_brake_mps2)
    onset = hard.copy()
    onset[1:] &= ~hard[:-1]
    rows, cols = np.nonzero(onset)
    return [
        _event(
            series.steps[r],
            series.t_s[r],
            "sudden_braking_ahead",
            series.ids[col],
            series.x[r, col],
            series.y[r, col],
            f"#{series.ids[col]} braked at {series.accel[r, col]:.1f} m/s2, "
            f"{ahead[r, col]:.1f} m ahead of the ego",
            ego_id,
        )
        for r, col in zip(rows, cols, strict=True)
    ]


def _junction_conflicts(
    series: StateSeries, pairs: pd.DataFrame, road_map: RoadMap, ego_id: int, e: int
) -> list[AuditEvent]:
    """First step of each (other actor, junction) episode where both are on connectors of the
    same junction and their potential is positive."""
    if pairs.empty:
        return []
    ego_pairs = pairs[(pairs["a_id"] == ego_id) | (pairs["b_id"] == ego_id)]
    if ego_pairs.empty:
        return []
    other = np.where(
        ego_pairs["a_id"].to_numpy() == ego_id,
        ego_pairs["b_id"].to_numpy(),
        ego_pairs["a_id"].to_numpy(),
    )
    steps = ego_pairs["step"].to_numpy()
    row_index = np.searchsorted(series.steps, steps)
    cols = np.array([series.column(int(o)) for o in np.unique(other)])
    col_of = dict(zip(np.unique(other).tolist(), cols.tolist(), strict=True))
    ocol = np.array([col_of[int(o)] for o in other])
    lane_e = series.lane[row_index, e]
    lane_o = series.lane[row_index, ocol]
    n = road_map.n_lanes
    j_e = np.where((lane_e >= 0) & (lane_e < n), road_map.junction[np.clip(lane_e, 0, n - 1)], -1)
    j_o = np.where((lane_o >= 0) & (lane_o < n), road_map.junction[np.clip(lane_o, 0, n - 1)], -1)
    hit = (j_e >= 0) & (j_e == j_o)
    out, seen = [], set()
    for k in np.flatnonzero(hit):
        key = (int(other[k]), int(j_e[k]))
        if key in seen:
            continue
        seen.add(key)
        r = row_index[k]
        out.append(
            _event(
                steps[k],
                series.t_s[r],
                "junction_conflict",
                other[k],
                series.x[r, e],
                series.y[r, e],
                f"ego and #{other[k]} claim the same space in junction {j_e[k]}",
                ego_id,
            )
        )
    return out
