"""Counterfactual responses of one vehicle, rolled out in closed form for many start states at
once: its safety procedure, and maximum braking with steering inside its lane.

A response starts from a logged state (a row of `build_rows`) and is evaluated at elapsed times
tau (R, K) [s] by the procedure geometry (`procedure.poses`): the footprint travels
sigma(tau) along its lane (brake-along-lane) or its heading, with the closed-form braking
profile of `profile`. The two responses the avoidability analysis asks about:

- "procedure": the audit's safety procedure S_A itself (reaction time during which the logged
  acceleration holds, then the vehicle's maximum brake);
- "brake": no reaction time, maximum brake at once, and a lateral target d_t [m] inside the
  lane (the centre line, or the lane edge minus half the vehicle width on either side). The
  offset from the centre line goes from d0 to d_t as d(sigma) = d_t + (d0 - d_t) w(sigma),
  w = exp(-sigma / steer_blend_m): a lateral move that needs forward travel (a stopped car
  cannot slide sideways).

The pose is the lane centre C(s0 + sigma) (`procedure.path_poses` with zero offset) plus
d(sigma) along the normal of the centre heading H; the heading is H + e0 w as in the procedure.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from sffaudit.sff import profile
from sffaudit.sff.lanes import LaneTable
from sffaudit.sff.procedure import ProcedureRows, path_poses, poses

RESPONSES = ("procedure", "brake")


def lateral_targets_m(
    rows: ProcedureRows, lane_width_m: np.ndarray, width_m: np.ndarray
) -> np.ndarray:
    """(R, 3) lateral targets [m] of the "brake" response: the lane centre, then the left and
    the right lane edge less half the vehicle width (0 when the vehicle fills its lane);
    lane_width_m, width_m (R,) [m]. Rows not driving along a lane get only the centre (0)."""
    room = np.maximum(0.5 * (lane_width_m - width_m), 0.0) * rows.along
    return np.stack([np.zeros_like(room), room, -room], axis=1)


def rollout(
    rows: ProcedureRows,
    lanes: LaneTable | None,
    tau_s: np.ndarray,
    *,
    blend_m: float,
    lateral_m: np.ndarray | None = None,
    steer_blend_m: float = 8.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Poses and speeds of every row's response at elapsed times tau_s (R, K) [s] (clipped at
    0: a negative tau is the start state).

    rows: R response rows (`build_rows` with the response's reaction time and brake, margin
    0 for true boxes); lateral_m (R,) [m]: lateral target in the lane (None: the procedure's
    own path, the offset decaying over blend_m). Returns x, y [m], yaw [rad], speed [m/s],
    each (R, K).
    """
    tau = np.maximum(tau_s, 0.0)
    v = profile.speed(rows.v[:, None], rows.a[:, None], rows.reaction_s[:, None],
                      rows.brake_mps2[:, None], tau)
    if lateral_m is None or lanes is None or not np.any(rows.along):
        x, y, yaw = poses(rows, lanes, blend_m, tau)
        return x, y, yaw, v
    sigma = profile.distance(rows.v[:, None], rows.a[:, None], rows.reaction_s[:, None],
                             rows.brake_mps2[:, None], tau)
    target = np.where(rows.along, lateral_m, 0.0)
    centre = dataclasses.replace(rows, d0=np.zeros_like(rows.d0), e0=np.zeros_like(rows.e0))
    cx, cy, ch = path_poses(centre, lanes, blend_m, sigma)  # C(s0 + sigma), H(s0 + sigma)
    d_m = target[:, None] + (rows.d0 - target)[:, None] * np.exp(-sigma / steer_blend_m)
    x = cx - d_m * np.sin(ch)
    y = cy + d_m * np.cos(ch)
    yaw = ch + rows.e0[:, None] * np.exp(-sigma / blend_m)
    if not np.all(rows.along):  # rows off any lane brake straight ahead
        px, py, pyaw = poses(rows, lanes, blend_m, tau)
        keep = rows.along[:, None]
        x, y, yaw = np.where(keep, x, px), np.where(keep, y, py), np.where(keep, yaw, pyaw)
    return x, y, yaw, v
