"""Vehicle bodies along the driven path: each box's rear sits where the front bumper was one
vehicle length earlier along its own FCD trajectory.

SUMO bends a vehicle's body along its lanes (the back position lies on the lanes behind the
front), so on a curved junction lane a rectangle rebuilt from the front bumper and the FCD angle
swings across the neighbouring lane. Here R is the point of the front's path one vehicle length
L back, measured as SUMO measures lane positions (the odometer sums speed x dt, SUMO's Euler
update), and the box is the chord from R to the front bumper F (SUMO's `x, y`): yaw =
atan2(F - R), body length |F - R| (<= L; shorter on curves, as SUMO's own front-to-back
distance, which its FCD angle also follows), centre = F - |F - R| u / 2 with u the unit chord.
Before a vehicle has driven one length (just after insertion) the missing part of the path is
continued straight back along the oldest recorded angle.

The path is a fixed-depth history per actor of front-bumper points at least `spacing_m` apart
(vectorised over the vehicles of a step). A sideways jump of the front (a lane change of
duration 0, which SUMO executes in one step) moves the whole recorded path with it, and a
vehicle that was absent, or whose front moved farther than it could drive, starts a new path.
"""

from __future__ import annotations

import numpy as np

PATH_SPACING_M = 0.25  # a new path point once the front moved this far along
SIDE_JUMP_MIN_M = 0.5  # a sideways move of the front larger than this (and than
SIDE_JUMP_RATIO = 0.3  # this fraction of the forward move) is a lane change, not driving
JUMP_SLACK_M = 10.0  # a front that moved this much farther than speed x dt was teleported


class PathBodies:
    """Per-actor path history; `place` turns one step's front bumpers into box poses."""

    def __init__(self, length_m: np.ndarray, dt_s: float) -> None:
        """`length_m` (N,) [m] per actor id; `dt_s` the step length [s]."""
        n = int(length_m.shape[0])
        longest = float(np.max(length_m)) if n else 0.0
        self.depth = int(np.ceil(longest / PATH_SPACING_M)) + 8
        self.dt_s = dt_s
        self.x = np.full((n, self.depth), np.nan)
        self.y = np.full((n, self.depth), np.nan)
        self.s = np.full((n, self.depth), np.nan)  # arc length of each point [m]
        self.angle = np.zeros((n, self.depth))  # navigational angle there [rad]
        self.s_front = np.zeros(n)
        self.front = np.zeros((n, 2))
        self.last_step = np.full(n, -2, np.int64)

    def place(
        self,
        step: int,
        ids: np.ndarray,
        x_front_m: np.ndarray,
        y_front_m: np.ndarray,
        angle_deg: np.ndarray,
        speed_mps: np.ndarray,
        length_m: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Box centre x, y [m], yaw [rad, CCW from +x] and body length [m], each (M,), for the
        M vehicles `ids` present at `step` (front bumpers, navigational angles [deg], speeds
        [m/s], vehicle lengths [m])."""
        a = np.radians(angle_deg)
        head = np.stack([np.sin(a), np.cos(a)], axis=1)  # (M, 2) unit heading
        front = np.stack([x_front_m, y_front_m], axis=1)
        d = front - self.front[ids]
        along = np.einsum("mc,mc->m", d, head)
        side = d - along[:, None] * head
        side_m = np.hypot(side[:, 0], side[:, 1])
        reach = np.abs(speed_mps) * self.dt_s * 2.0 + JUMP_SLACK_M
        fresh = (self.last_step[ids] != step - 1) | (np.hypot(d[:, 0], d[:, 1]) > reach)
        jump = ~fresh & (side_m > np.maximum(SIDE_JUMP_MIN_M, SIDE_JUMP_RATIO * np.abs(along)))
        if np.any(jump):  # the whole path moves sideways with the front
            jr = ids[jump]
            self.x[jr] += side[jump, 0:1]
            self.y[jr] += side[jump, 1:2]
        moved = np.abs(speed_mps) * self.dt_s  # SUMO's own odometer: lane positions, Euler
        s_front = np.where(fresh, 0.0, self.s_front[ids] + moved)
        if np.any(fresh):
            fr = ids[fresh]
            self.x[fr] = self.y[fr] = self.s[fr] = np.nan
        last_s = self.s[ids, -1]
        add = ~(s_front - last_s < PATH_SPACING_M)  # NaN (empty path) adds too
        if np.any(add):
            ar = ids[add]
            for arr, new in (
                (self.x, front[add, 0]),
                (self.y, front[add, 1]),
                (self.s, s_front[add]),
                (self.angle, a[add]),
            ):
                arr[ar, :-1] = arr[ar, 1:]
                arr[ar, -1] = new
        self.s_front[ids] = s_front
        self.front[ids] = front
        self.last_step[ids] = step
        rear = self._rear(ids, front, s_front - length_m)
        chord = front - rear
        norm = np.hypot(chord[:, 0], chord[:, 1])
        u = np.where(norm[:, None] > 1e-9, chord / np.maximum(norm, 1e-9)[:, None], head)
        body_m = np.where(norm > 1e-9, np.minimum(norm, length_m), length_m)
        centre = front - 0.5 * body_m[:, None] * u
        return centre[:, 0], centre[:, 1], np.arctan2(u[:, 1], u[:, 0]), body_m

    def _rear(self, ids: np.ndarray, front: np.ndarray, s_rear: np.ndarray) -> np.ndarray:
        """Point (M, 2) on each path at arc length s_rear (M,) [m]; straight back from the
        oldest point when the path is shorter than that."""
        px = np.concatenate([self.x[ids], front[:, :1]], axis=1)  # (M, K+1)
        py = np.concatenate([self.y[ids], front[:, 1:]], axis=1)
        ps = np.concatenate([self.s[ids], self.s_front[ids, None]], axis=1)
        valid = np.isfinite(ps)
        n_valid = valid.sum(axis=1)
        first = ps.shape[1] - n_valid  # index of the oldest point (points fill from the end)
        below = (valid & (ps <= s_rear[:, None])).sum(axis=1)
        rows = np.arange(ids.shape[0])
        i = np.clip(first + below - 1, 0, ps.shape[1] - 2)
        s0, s1 = ps[rows, i], ps[rows, i + 1]
        w = np.clip((s_rear - s0) / np.where(s1 > s0, s1 - s0, 1.0), 0.0, 1.0)
        inside = np.stack(
            [
                px[rows, i] + w * (px[rows, i + 1] - px[rows, i]),
                py[rows, i] + w * (py[rows, i + 1] - py[rows, i]),
            ],
            axis=1,
        )
        k0 = np.minimum(first, ps.shape[1] - 1)
        oldest = np.stack([px[rows, k0], py[rows, k0]], axis=1)
        oldest = np.where(np.isfinite(oldest), oldest, front)
        a0 = np.where(k0 < self.depth, self.angle[ids, np.minimum(k0, self.depth - 1)], 0.0)
        back = np.where(np.isfinite(ps[rows, k0]), ps[rows, k0], self.s_front[ids]) - s_rear
        straight = oldest - back[:, None] * np.stack([np.sin(a0), np.cos(a0)], axis=1)
        return np.where((below == 0)[:, None], straight, inside)
