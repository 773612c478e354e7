"""Safety-procedure geometry: per-actor frames and footprint poses at any times.

`ProcedureRows` holds, for M actor rows (actors, or actor-steps of a log), everything the safety
procedure needs. `poses` evaluates footprint centres and headings at elapsed times, for numpy
arrays or (differentiably in x, y, yaw, v, through `path_poses`) `dual.Dual`s.

brake-along-lane: the actor's lane is `lane` (or the projection of its centre if -1, unless that
is farther than `OFF_LANE_M`: such a row brakes straight); its lane
coordinates (s0, d0) and heading error e0 = yaw - H(s0) come from the exact inverse of the lane
frame (`lanes.to_frame`). After travelling sigma(t) along the path the footprint sits at
P(s0 + sigma, d0 w) with heading H(s0 + sigma) + e0 w, w = exp(-sigma / blend_m). The
exponential is chosen for its semigroup property w(a + b) = w(a) w(b): re-projecting an actor
that executed its procedure gives exactly the continuation of the old claim (the SFF theorem).
The path is the actor's lane, then `paths[i]` if given (e.g. the ego's route), otherwise at each
lane end the successor with the smallest heading change (`LaneTable.next_lane`); past the last
known lane the frame runs straight on.
brake-straight: the footprint moves along the current heading, yaw held.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from sffaudit.sff import profile
from sffaudit.sff._xp import take_along, wrap_angle
from sffaudit.sff.dual import primal
from sffaudit.sff.kernels.claims import (
    RowArrays,
    RowInputs,
    lane_args,
    route_lanes,
    row_args,
    rows_core,
)
from sffaudit.sff.lanes import LaneTable, frame_pose, to_frame

OFF_LANE_M = 8.0
"""[m] A row without a lane whose centre is farther than this from every lane centre line (two
lane widths) brakes straight: it is on no lane, and braking along one a kilometre away would
give its claim a reach (2 |d0|, the offset it blends out) spanning the map, so that every pair
of such rows is evaluated (200 actors off the map for 100 steps: all 1,990,000 pair-steps, 20 s
of CPU in the audit; 39,700 and 0.1 s with this bound)."""


@dataclass(frozen=True, eq=False)
class ProcedureRows:
    """Safety-procedure inputs for M rows, all (M,) unless noted (numpy).

    x, y [m], yaw [rad], v [m/s], a [m/s^2] (held during the reaction), reaction_s [s],
    brake_mps2 [m/s^2, > 0], half_len / half_wid [m] (box + margin), t0_s [s] "now",
    along (bool: brake-along-lane), lane (int, frame lane; 0 when not along), path_lanes (M, P)
    int (-1 padded), path_off (M, P + 1) arc length [m] where each path lane starts (inf
    padded), s0, d0 [m], e0 [rad], stop_t_s [s] absolute standstill time, reach_m [m] radius
    around (x, y) that holds every footprint of the claim.
    """

    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    a: np.ndarray
    reaction_s: np.ndarray
    brake_mps2: np.ndarray
    half_len: np.ndarray
    half_wid: np.ndarray
    t0_s: np.ndarray
    along: np.ndarray
    lane: np.ndarray
    path_lanes: np.ndarray
    path_off: np.ndarray
    s0: np.ndarray
    d0: np.ndarray
    e0: np.ndarray
    stop_t_s: np.ndarray
    reach_m: np.ndarray

    @property
    def m(self) -> int:
        return int(self.x.shape[0])

    @property
    def half_diag_m(self) -> np.ndarray:
        return np.hypot(self.half_len, self.half_wid)

    @cached_property
    def kernel_rows(self) -> RowArrays:
        """`RowArrays` (row matrix (M, 14), path_lanes, path_off) for the numba kernels, built
        once."""
        return row_args(self)


def build_rows(
    *, x: np.ndarray, y: np.ndarray, yaw: np.ndarray, v: np.ndarray, a: np.ndarray,
    length_m: np.ndarray, width_m: np.ndarray, lane: np.ndarray, t0_s: np.ndarray,
    reaction_s: np.ndarray, brake_mps2: np.ndarray, margin_m: float, along_lane: bool,
    lanes: LaneTable | None, paths: Mapping[int, np.ndarray] | None = None,
) -> ProcedureRows:
    """Frames and profiles for M rows (`kernels.claims.rows_core`); `paths` maps a row index
    to a lane sequence."""
    m = x.shape[0]
    v = np.maximum(v, 0.0)
    lane = np.asarray(lane, dtype=np.int64).copy()
    along = np.zeros(m, dtype=bool)
    n_path = 1 if lanes is None else lanes.chain.shape[1]
    path_lanes = np.full((m, n_path), -1, dtype=np.int64)
    if along_lane and lanes is not None and m:
        lane = frame_lanes(lanes, lane, x, y, yaw)
        along = lane >= 0
        lane = np.where(along, lane, 0)
        path_lanes = np.where(along[:, None], lanes.chain[lane], -1)
        for row, seq in (paths or {}).items():
            if along[row]:
                path_lanes[row] = route_lanes(np.asarray(seq, np.int64), int(lane[row]),
                                              lanes.chain)
    else:
        lane = np.zeros(m, dtype=np.int64)
    half_len = 0.5 * length_m + margin_m
    half_wid = 0.5 * width_m + margin_m
    f64 = [np.ascontiguousarray(q, dtype=np.float64) for q in (x, y, yaw, v, a)]
    react, brake, hl, hw = (
        np.ascontiguousarray(q, dtype=np.float64)
        for q in (reaction_s, brake_mps2, half_len, half_wid)
    )
    fr = rows_core(
        RowInputs(*f64, lane, along, path_lanes, react, brake, hl, hw), lane_args(lanes)
    )
    return ProcedureRows(
        x=x, y=y, yaw=yaw, v=v, a=a, reaction_s=reaction_s, brake_mps2=brake_mps2,
        half_len=half_len, half_wid=half_wid, t0_s=t0_s, along=along, lane=lane,
        path_lanes=path_lanes, path_off=fr.path_off, s0=fr.s0, d0=fr.d0, e0=fr.e0,
        stop_t_s=t0_s + fr.stop_s, reach_m=fr.reach_m,
    )


def frame_lanes(lanes: LaneTable, lane: np.ndarray, x: np.ndarray, y: np.ndarray,
                yaw: np.ndarray) -> np.ndarray:
    """The frame lane (M,) int64 of rows with logged lanes `lane` (M,) at x, y [m], yaw [rad]:
    the logged lane where it is in the table, else the projection of the centre onto the
    nearest lane of a compatible heading, else -1 (none, or farther than `OFF_LANE_M`: the
    row brakes straight). One rule for the audit's rows and the policies' fast paths."""
    lane = np.asarray(lane, dtype=np.int64).copy()
    bad = (lane < 0) | (lane >= lanes.n_lanes)
    if np.any(bad):
        proj, _, d_m, _ = lanes.road_map.project(np.stack([x[bad], y[bad]], 1), yaw[bad])
        lane[bad] = np.where(np.abs(d_m) <= OFF_LANE_M, proj, -1)
    return lane


def poses(
    rows: ProcedureRows, lanes: LaneTable | None, blend_m: float, tau_s: np.ndarray,
    sel: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Footprint centres and headings at elapsed times.

    tau_s: (R, K) elapsed time [s] since each row's t0; sel: (R,) row indices into `rows`
    (default all). Returns cx, cy, yaw, each (R, K).
    """
    sel = np.arange(rows.m) if sel is None else sel
    sigma = profile.distance(rows.v[sel, None], rows.a[sel, None], rows.reaction_s[sel, None],
                             rows.brake_mps2[sel, None], tau_s)
    return path_poses(rows, lanes, blend_m, sigma, sel)


def path_poses(
    rows: ProcedureRows, lanes: LaneTable | None, blend_m: float, sigma: Any,
    sel: np.ndarray | None = None, x: Any = None, frame: tuple[Any, Any, Any] | None = None,
) -> tuple[Any, Any, Any]:
    """Footprint centres and headings after travelling sigma (R, K) [m] along each row's path
    (brake-along-lane rows) or heading (the others); the geometry of `poses` for any
    distance profile (the learned claims pass theirs). sel: (R,) row indices (default all);
    x: optional (R, 4) state (px, py, yaw, v) overriding the stored one, a `dual.Dual` to
    differentiate (then sigma may be one too); frame: (s0, d0, e0) of those rows if already
    known (`lane_frame`), else computed from x."""
    sel = np.arange(rows.m) if sel is None else sel
    if x is None:
        px, py, yaw = rows.x[sel], rows.y[sel], rows.yaw[sel]
    else:
        px, py, yaw = x[:, 0], x[:, 1], x[:, 2]
    cos_h, sin_h = np.cos(yaw), np.sin(yaw)
    sx = px[:, None] + sigma * cos_h[:, None]
    sy = py[:, None] + sigma * sin_h[:, None]
    syaw = yaw[:, None] + 0.0 * sigma
    along = rows.along[sel]
    if lanes is None or not np.any(along):
        return sx, sy, syaw
    if x is None:
        s0, d0, e0 = rows.s0[sel], rows.d0[sel], rows.e0[sel]
    elif frame is not None:
        s0, d0, e0 = frame
    else:
        s0, d0, e0 = lane_frame(rows, lanes, sel, x)
    s_tot = s0[:, None] + sigma
    off = rows.path_off[sel]
    plane = rows.path_lanes[sel]
    n_valid = (plane >= 0).sum(1)
    j = (off[:, None, 1:-1] <= primal(s_tot)[..., None]).sum(-1)
    j = np.clip(np.minimum(j, (n_valid - 1)[:, None]), 0, None)
    lane_k = np.clip(take_along(plane, j), 0, None)
    start_k = take_along(off, j)
    w = np.exp(-sigma / blend_m)
    lx, ly, lh = frame_pose(lanes, lane_k, s_tot - start_k, d0[:, None] * w)
    lyaw = lh + e0[:, None] * w
    m = along[:, None]
    return np.where(m, lx, sx), np.where(m, ly, sy), np.where(m, lyaw, syaw)


def lane_frame(rows: ProcedureRows, lanes: LaneTable, sel: np.ndarray, x: Any
               ) -> tuple[Any, Any, Any]:
    """(s0, d0, e0) of rows `sel` at states x (R, 4) in their frame lanes (numpy or Dual)."""
    s0, d0, h0 = to_frame(lanes, rows.lane[sel], x[:, 0], x[:, 1])
    return s0, d0, wrap_angle(x[:, 2] - h0)


def execute(rows: ProcedureRows, lanes: LaneTable | None, blend_m: float, dt_s: float
            ) -> dict[str, np.ndarray]:
    """Exact execution of every row's safety procedure for dt_s [s] (for tests and replays).

    Returns the new x, y, yaw, speed, accel (a0 while the reaction lasts, then -brake), lane
    (the path lane reached; the old lane for brake-straight) and reaction_s (remaining), (M,).
    """
    tau = np.full((rows.m, 1), float(dt_s))
    cx, cy, cyaw = poses(rows, lanes, blend_m, tau)
    v = profile.speed(rows.v, rows.a, rows.reaction_s, rows.brake_mps2, tau[:, 0])
    accel = np.where(dt_s < rows.reaction_s, rows.a, -rows.brake_mps2)
    lane = rows.lane.copy()
    if lanes is not None and np.any(rows.along):
        sigma = profile.distance(rows.v, rows.a, rows.reaction_s, rows.brake_mps2, tau[:, 0])
        s_tot = rows.s0 + sigma
        n_valid = (rows.path_lanes >= 0).sum(1)
        j = np.minimum((rows.path_off[:, 1:-1] <= s_tot[:, None]).sum(1), n_valid - 1)
        j = np.maximum(j, 0)
        lane = np.where(rows.along, rows.path_lanes[np.arange(rows.m), j], rows.lane)
    return {
        "x": cx[:, 0], "y": cy[:, 0], "yaw": cyaw[:, 0], "speed": v, "accel": accel,
        "lane": lane, "reaction_s": np.maximum(rows.reaction_s - dt_s, 0.0),
    }
