"""Avoidability of every collision: until which step could each vehicle still have avoided it?

For a collision of V with O at row r_c and each response of V (`sffaudit.sff.response`: its
safety procedure, and maximum braking with steering inside its lane), the candidate start rows
are r_c - window .. r_c (from V's spawn if later). From each candidate row r the response is
rolled out in closed form from V's logged state at r, while O replays its logged trajectory
(`other_boxes`) until its own record ends: post_s after the contact, the end of the log, or
the row before it is marked COLLIDED (what the log holds after the contact is the crash's
aftermath, and a run that stops at the ego's collision holds nothing after it); from there O
goes on at constant velocity, the usual kinematic continuation. Both are compared at every
step from r to r_c + post_s. Contact = the two true boxes overlap at some compared step; a
start avoids only when there is no contact and V's response has come to a standstill by
r_c + post_s (else it counts in `open_steps`); the margin is the smallest box-to-box distance
[m] over the compared steps.

All candidate rows, all compared rows and all lateral targets go through one batched rollout
(numpy over (targets x candidates, rows)): no loop over steps. `last_step` is the latest
candidate without contact (the set of avoiding starts need not be an interval: a car that
brakes too late can still creep into the crossing after the other has passed).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np

from sffaudit.audit.box_distance import any_overlap, min_box_distance_m
from sffaudit.audit.sff_replay import spec_tables
from sffaudit.log.findings import Avoidability, Collision
from sffaudit.log.roadmap import RoadMap
from sffaudit.log.types import ActorFlag, StateSeries, VehicleSpec
from sffaudit.sff import SffConfig
from sffaudit.sff.lanes import LaneTable, as_lane_table
from sffaudit.sff.procedure import ProcedureRows, build_rows
from sffaudit.sff.response import RESPONSES, lateral_targets_m, rollout


@dataclasses.dataclass(frozen=True)
class AvoidConfig:
    """window_s [s]: how far before the contact start steps are tried; post_s [s]: how long
    after the logged contact the rollout is still compared; steer_blend_m [m]: distance scale
    of the in-lane steering of the "brake" response."""

    window_s: float = 10.0
    post_s: float = 3.0
    steer_blend_m: float = 8.0
    max_collisions: int = 64
    """At most this many collisions of a log are analysed (about 0.13 s each on a 5000-step,
    51-actor log): those of the ego first, then by step. A real drive has a handful; the rest
    of a pile-up keep an empty `avoidability` and say so in their verdict."""


def _alive_from(series: StateSeries, col: int, row: int) -> int:
    """First row of the run of valid rows of column `col` that contains `row`."""
    dead = np.flatnonzero(~series.valid[: row + 1, col])
    return int(dead[-1] + 1) if dead.size else 0


def _logged_until(series: StateSeries, col: int, row_c: int, post_rows: int) -> int:
    """Last row (inclusive, >= row_c) of the other vehicle's own record after the contact: up
    to post_rows after it, before the log ends, the vehicle leaves, or it is marked COLLIDED
    (what follows is the crash's aftermath)."""
    last = min(series.n_steps - 1, row_c + post_rows)
    span = np.arange(row_c + 1, last + 1)
    collided = (series.flags[span, col] & np.uint32(ActorFlag.COLLIDED)) != 0
    gone = collided | ~series.valid[span, col]
    return int(span[np.argmax(gone)] - 1) if gone.any() else last


def other_boxes(
    series: StateSeries, col: int, first_row: int, logged_last: int, n_rows: int, dt_s: float
) -> tuple[np.ndarray, ...]:
    """The other vehicle's boxes (x, y, yaw, length, width, valid), each (n_rows,), at the
    times of rows first_row, first_row + 1, ...: logged up to logged_last, then continued at
    constant velocity from its state there (also past the log's end)."""
    j = np.arange(n_rows)
    rows = np.minimum(first_row + j, logged_last)
    extra_s = np.maximum(first_row + j - logged_last, 0) * dt_s
    v, yaw = series.speed[rows, col], series.yaw[rows, col]
    x = series.x[rows, col] + extra_s * v * np.cos(yaw)
    y = series.y[rows, col] + extra_s * v * np.sin(yaw)
    return x, y, yaw, series.length[rows, col], series.width[rows, col], series.valid[rows, col]


def response_rows(
    series: StateSeries,
    lanes: LaneTable | None,
    specs: Mapping[int, VehicleSpec],
    sff: SffConfig,
    col: int,
    start_rows: np.ndarray,
    response: str,
) -> ProcedureRows:
    """The rows (`procedure.build_rows`) of `response` ("procedure" or "brake") of column
    `col` started at each of start_rows (S,): its logged state there, true box (no margin),
    the spec's maximum brake, reaction sff.reaction_s for the procedure and 0 for "brake"."""
    r = np.asarray(start_rows, dtype=np.int64)
    kind = series.kind[r, col].astype(np.int64)
    brake_by, _ = spec_tables(specs, kind, "max")
    brake = np.array([brake_by[int(k)] for k in kind])
    reaction = sff.reaction_s if response == "procedure" else 0.0
    return build_rows(
        x=series.x[r, col], y=series.y[r, col], yaw=series.yaw[r, col],
        v=series.speed[r, col], a=series.accel[r, col], length_m=series.length[r, col],
        width_m=series.width[r, col], lane=series.lane[r, col], t0_s=series.t_s[r],
        reaction_s=np.full(r.size, reaction), brake_mps2=brake, margin_m=0.0,
        along_lane=sff.procedure == "brake-along-lane" and lanes is not None, lanes=lanes,
    )


def response_path(
    series: StateSeries,
    road_map: RoadMap | None,
    specs: Mapping[int, VehicleSpec],
    sff: SffConfig,
    col: int,
    start_row: int,
    rows_out: np.ndarray,
    response: str = "procedure",
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x, y [m], yaw [rad] (R,) of `response` (lane centre as its lateral target) of column
    `col` from start_row, at the log rows rows_out (R,) (the start state before start_row)."""
    lanes = as_lane_table(road_map, sff.lane_step_m, sff.path_lanes)
    rows = response_rows(series, lanes, specs, sff, col, np.array([start_row]), response)
    tau = (series.t_s[rows_out] - series.t_s[start_row])[None, :]
    lat = np.zeros(1) if response == "brake" else None
    x, y, yaw, _ = rollout(rows, lanes, tau, blend_m=sff.blend_m, lateral_m=lat)
    return x[0], y[0], yaw[0]


def response_outcomes(
    series: StateSeries,
    road_map: RoadMap | None,
    specs: Mapping[int, VehicleSpec],
    sff: SffConfig,
    col: int,
    other: int,
    start_rows: np.ndarray,
    logged_last: int,
    end_row: int,
    response: str,
    config: AvoidConfig,
    dt_s: float,
) -> tuple[np.ndarray, np.ndarray, float]:
    """(contact (S,) bool, shown (S,) bool, margin [m]) of `response` of column `col` started
    at each of start_rows (S,), against column `other` (`other_boxes`: logged to logged_last,
    then constant velocity) at the times of the rows up to end_row (which may lie past the
    log's end): contact when every lateral target leaves an overlap; shown: no contact and the
    response at standstill by end_row; margin: the smallest box-to-box distance kept from the
    LAST shown start (its best lateral target), NaN if there is none."""
    lanes = as_lane_table(road_map, sff.lane_step_m, sff.path_lanes)
    r = np.asarray(start_rows, dtype=np.int64)
    rows = response_rows(series, lanes, specs, sff, col, r, response)
    first = int(r.min())
    n_cmp = end_row - first + 1  # (J,) compared times, one per row from the first start
    ox, oy, oyaw, olen, owid, oval = other_boxes(series, other, first, logged_last, n_cmp, dt_s)
    tau = (first - r)[:, None] * dt_s + np.arange(n_cmp)[None, :] * dt_s  # (S, J)
    live = (tau >= -1e-9) & oval[None, :]
    if response == "brake" and lanes is not None:
        lane_w = road_map.width_m[np.clip(rows.lane, 0, None)] if road_map is not None else 0.0
        targets = lateral_targets_m(rows, np.asarray(lane_w), series.width[r, col])  # (S, 3)
    else:
        targets = np.zeros((r.size, 1))
    n_t = targets.shape[1]
    rep = dataclasses.replace(rows, **{
        f.name: np.tile(getattr(rows, f.name), (n_t,) + (1,) * (getattr(rows, f.name).ndim - 1))
        for f in dataclasses.fields(rows)
    })
    lateral = targets.T.reshape(-1) if response == "brake" else None
    # Rolled out over elapsed steps only until the last standstill (the pose is constant from
    # then on), then read off for every compared time: (targets x S, K) poses, K << J.
    n_roll = int(min(n_cmp, np.ceil(np.max(rows.stop_t_s - rows.t0_s) / dt_s) + 2))
    elapsed = np.broadcast_to(np.arange(n_roll) * dt_s, (n_t * r.size, n_roll))
    px, py, pyaw, _ = rollout(rep, lanes, elapsed, blend_m=sff.blend_m, lateral_m=lateral,
                              steer_blend_m=config.steer_blend_m)
    k = np.clip(np.rint(tau / dt_s).astype(np.int64), 0, n_roll - 1)  # (S, J)
    k = np.tile(k, (n_t, 1))
    x, y, yaw = (np.take_along_axis(a, k, axis=1) for a in (px, py, pyaw))
    length, width = np.tile(series.length[r, col], n_t), np.tile(series.width[r, col], n_t)
    mine = (x, y, yaw, length[:, None], width[:, None])
    theirs = tuple(v[None, :] for v in (ox, oy, oyaw, olen, owid))
    live_t = np.tile(live, (n_t, 1))
    contact = any_overlap(mine, theirs, live_t).reshape(n_t, r.size).all(axis=0)
    stopped = rows.stop_t_s <= series.t_s[first] + (n_cmp - 1) * dt_s + 1e-9
    shown = ~contact & stopped
    ok = np.flatnonzero(shown)
    if ok.size == 0:
        return contact, shown, float("nan")
    pick = ok[-1] + r.size * np.arange(n_t)  # the last avoiding start, every lateral target
    clear = ~any_overlap(tuple(np.broadcast_to(v, live_t.shape)[pick] for v in mine),
                         theirs, live_t[pick])
    dist = min_box_distance_m(tuple(np.broadcast_to(v, live_t.shape)[pick[clear]]
                                    for v in mine), theirs, live_t[pick[clear]])
    return contact, shown, float(dist.max())

def avoidability(
    series: StateSeries,
    road_map: RoadMap | None,
    specs: Mapping[int, VehicleSpec],
    collisions: Sequence[Collision],
    sff: SffConfig,
    dt_s: float,
    config: AvoidConfig | None = None,
    ego_id: int = -1,
) -> list[Collision]:
    """Each collision with `avoidability` filled in for both vehicles and both responses;
    `at_other_violation` uses the other's `violation_*.first_step` (blame's columns). At most
    `config.max_collisions` are analysed, those of `ego_id` (-1: none) first."""
    config = config or AvoidConfig()
    window = int(round(config.window_s / dt_s))
    post = int(round(config.post_s / dt_s))
    order = sorted(range(len(collisions)), key=lambda i: (
        ego_id not in (collisions[i].a_id, collisions[i].b_id), collisions[i].row))
    chosen = set(order[: max(config.max_collisions, 0)])
    out = []
    for i, c in enumerate(collisions):
        if i not in chosen:
            out.append(dataclasses.replace(c, verdict=c.verdict[:-1] + (
                f"; avoidability not analysed (only {config.max_collisions} collisions per log "
                "are).")))
            continue
        found = []
        for me, other, other_violation in (
            (c.a_id, c.b_id, c.violation_b), (c.b_id, c.a_id, c.violation_a)
        ):
            cm, co = series.column(me), series.column(other)
            first = max(_alive_from(series, cm, c.row), c.row - window)
            starts = np.arange(first, c.row + 1)
            v_step = None if other_violation is None else other_violation.first_step
            v_row = None if v_step is None else int(np.searchsorted(series.steps, v_step))
            extra = v_row is not None and v_row < first and series.valid[v_row, cm]
            if extra:
                starts = np.concatenate([[v_row], starts])
            logged_last = _logged_until(series, co, c.row, post)
            for response in RESPONSES:
                contact, shown, margin_m = response_outcomes(
                    series, road_map, specs, sff, cm, co, starts, logged_last, c.row + post,
                    response, config, dt_s,
                )
                ok = np.flatnonzero(shown[int(extra):]) + int(extra)
                open_ = int((~contact & ~shown)[int(extra):].sum())
                at_v = None
                hit = np.flatnonzero(starts == v_row) if v_row is not None else []
                if len(hit):
                    at_v = bool(shown[hit[0]])
                found.append(Avoidability(
                    actor=me,
                    response=response,
                    first_step=int(series.steps[first]),
                    last_step=int(series.steps[starts[ok[-1]]]) if ok.size else None,
                    margin_m=margin_m if ok.size else float("nan"),
                    at_other_violation=at_v,
                    open_steps=open_,
                ))
        c = dataclasses.replace(c, avoidability=tuple(found))
        out.append(dataclasses.replace(c, verdict=c.verdict[:-1] + "; " + avoid_sentence(c) + "."))
    return out


def avoid_sentence(c: Collision) -> str:
    """The avoidability clause of a collision's verdict, e.g. "#1 could have avoided it by its
    safety procedure until step 88 (margin 0.05 m), by full braking in its lane until step 98
    (margin 0.05 m); #0 could not from any step since 0 (when #1 left the SFF constraint)"."""
    parts = []
    for actor in (c.a_id, c.b_id):
        proc, brake = c.avoid(actor, "procedure"), c.avoid(actor, "brake")
        if proc is None or brake is None:
            continue
        if proc.last_step is None and brake.last_step is None:
            text = f"#{actor} could not have avoided it from any step since {proc.first_step}"
        else:
            def until(a: Avoidability, how: str) -> str:
                if a.last_step is None:
                    return f"not by {how}"
                return f"by {how} until step {a.last_step} (margin {a.margin_m:.2f} m)"
            text = (f"#{actor} could have avoided it {until(proc, 'its safety procedure')}, "
                    f"{until(brake, 'full braking in its lane')}")
        other = c.b_id if actor == c.a_id else c.a_id
        v = c.violation_b if actor == c.a_id else c.violation_a
        if proc.at_other_violation is not None and v is not None:
            could = proc.at_other_violation or brake.at_other_violation
            still = "still" if could else "no longer"
            text += (f" ({still} avoidable when #{other} left the SFF constraint at step "
                     f"{v.first_step})")
        parts.append(text)
    return "; ".join(parts) if parts else "avoidability not analysed"
