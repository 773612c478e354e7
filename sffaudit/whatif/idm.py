"""Reactive others for a counterfactual: an IDM driver fitted to each vehicle's logged
behaviour, driving along the vehicle's own logged path.

Fit (per column, over its valid rows of the log): desired speed v0 [m/s] = the 95th percentile
of its logged speed (at least 1 m/s); maximum acceleration a_max [m/s^2] = the 95th percentile
of its positive logged accelerations (at least 0.5); comfortable brake b [m/s^2] = the 95th
percentile of its logged decelerations (at least 1); time headway T [s] = the median of
gap / speed over every 10th row where it followed a vehicle within 50 m at more than 2 m/s (clipped
to [0.5, 3], 1.5 when it never followed); standstill gap s0 = 2 m. Its hard limit is the spec's
maximum brake.

Step (Treiber's IDM): a = a_max (1 - (v / v0)^4 - (s* / s)^2), s* = s0 + v T + v dv /
(2 sqrt(a_max b)), with s the bumper gap to the nearest box ahead in its corridor (centre
within (w_i + w_j) / 2 + 0.5 m of its heading line) and dv its closing speed; the vehicle then
moves along its logged path by arc length (the same turns and lane changes it made in the log),
extrapolated straight past the path's end. All vehicles at once: (N, N) numpy per step.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from sffaudit.log.types import StateSeries

S0_M = 2.0
FOLLOW_RANGE_M = 50.0
CORRIDOR_SLACK_M = 0.5
FIT_EVERY_ROWS = 10  # the headway is fitted on every 10th row (0.5 s at 20 Hz)


@dataclass(frozen=True)
class IdmParams:
    """Per-vehicle IDM parameters, each (N,): v0_mps, a_max_mps2, b_mps2, headway_s,
    max_brake_mps2 (the hard deceleration limit)."""

    v0_mps: np.ndarray
    a_max_mps2: np.ndarray
    b_mps2: np.ndarray
    headway_s: np.ndarray
    max_brake_mps2: np.ndarray


def leader_gaps(
    x: np.ndarray, y: np.ndarray, yaw: np.ndarray, speed: np.ndarray, length: np.ndarray,
    width: np.ndarray, live: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Bumper gap [m] to the nearest live box ahead in each vehicle's corridor and that
    leader's speed along the follower's heading [m/s]; inputs (..., N); inf / 0 without one."""
    c, s = np.cos(yaw), np.sin(yaw)
    dx = x[..., None, :] - x[..., :, None]  # [..., i, j]: j relative to i
    dy = y[..., None, :] - y[..., :, None]
    lon = c[..., :, None] * dx + s[..., :, None] * dy
    lat = -s[..., :, None] * dx + c[..., :, None] * dy
    gap = lon - 0.5 * (length[..., :, None] + length[..., None, :])
    ahead = (lon > 0) & (np.abs(lat) < 0.5 * (width[..., :, None] + width[..., None, :])
                         + CORRIDOR_SLACK_M)
    ahead &= live[..., None, :] & live[..., :, None]
    n = x.shape[-1]
    ahead &= ~np.eye(n, dtype=bool)
    gap = np.where(ahead, np.maximum(gap, 0.0), np.inf)
    j = np.argmin(gap, axis=-1)
    best = np.take_along_axis(gap, j[..., None], -1)[..., 0]
    d_yaw = np.take_along_axis(yaw[..., None, :] - yaw[..., :, None], j[..., None], -1)[..., 0]
    v_lead = np.take_along_axis(np.broadcast_to(speed[..., None, :], gap.shape), j[..., None],
                                -1)[..., 0] * np.cos(d_yaw)
    return best, np.where(np.isfinite(best), v_lead, 0.0)


def fit_idm(series: StateSeries, max_brake_mps2: np.ndarray) -> IdmParams:
    """IdmParams of every column of `series` from its own logged rows (see the module text);
    max_brake_mps2 (N,) from the vehicle specs."""
    ok = series.valid
    sp = np.where(ok, series.speed, np.nan)
    acc = series.accel
    v0 = np.nan_to_num(np.nanpercentile(sp, 95, axis=0), nan=10.0)
    pos = np.where(ok & (acc > 0), acc, np.nan)
    neg = np.where(ok & (acc < 0), -acc, np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        a_max = np.nanpercentile(pos, 95, axis=0) if np.isfinite(pos).any() else None
        b = np.nanpercentile(neg, 95, axis=0) if np.isfinite(neg).any() else None
    n = series.n_actors
    a_max = np.full(n, 1.5) if a_max is None else np.nan_to_num(a_max, nan=1.5)
    b = np.full(n, 3.0) if b is None else np.nan_to_num(b, nan=3.0)
    every = slice(None, None, FIT_EVERY_ROWS)  # (T / 10, N, N) cells, not (T, N, N)
    gap, _ = leader_gaps(*(getattr(series, f)[every] for f in
                           ("x", "y", "yaw", "speed", "length", "width")), ok[every])
    follow = ok[every] & (gap < FOLLOW_RANGE_M) & (series.speed[every] > 2.0)
    ratio = np.where(follow, gap / np.maximum(series.speed[every], 1e-6), np.nan)
    with warnings.catch_warnings():  # a vehicle that never followed: NaN, replaced below
        warnings.simplefilter("ignore", RuntimeWarning)
        headway = np.nanmedian(ratio, axis=0) if np.isfinite(ratio).any() else np.full(n, 1.5)
    headway = np.clip(np.nan_to_num(headway, nan=1.5), 0.5, 3.0)
    return IdmParams(
        v0_mps=np.maximum(v0, 1.0), a_max_mps2=np.maximum(a_max, 0.5),
        b_mps2=np.maximum(b, 1.0), headway_s=headway,
        max_brake_mps2=np.asarray(max_brake_mps2, dtype=np.float64),
    )


def idm_accel(p: IdmParams, v: np.ndarray, gap_m: np.ndarray, v_lead: np.ndarray) -> np.ndarray:
    """IDM acceleration [m/s^2] (N,) at speeds v, gaps gap_m (inf: free road), leader speeds."""
    dv = v - v_lead
    s_star = S0_M + np.maximum(v * p.headway_s + v * dv / (2 * np.sqrt(p.a_max_mps2 * p.b_mps2)),
                               0.0)
    inter = np.where(np.isfinite(gap_m), (s_star / np.maximum(gap_m, 0.1)) ** 2, 0.0)
    a = p.a_max_mps2 * (1.0 - (v / p.v0_mps) ** 4 - inter)
    return np.clip(a, -p.max_brake_mps2, p.a_max_mps2)


@dataclass(frozen=True)
class LoggedPaths:
    """Each column's logged path from a start row on: cumulative arc length s (T', N) [m] and
    the poses x, y, yaw at those rows, for `pose_at`."""

    s_m: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray

    @classmethod
    def of(cls, series: StateSeries, row: int) -> LoggedPaths:
        x, y, yaw = series.x[row:], series.y[row:], series.yaw[row:]
        ok = series.valid[row:]
        x = np.where(ok, x, np.nan)
        y = np.where(ok, y, np.nan)
        step = np.hypot(np.diff(x, axis=0), np.diff(y, axis=0))
        step = np.where(np.isfinite(step), step, 0.0)
        s = np.concatenate([np.zeros((1, x.shape[1])), np.cumsum(step, axis=0)])
        return cls(s, np.nan_to_num(x), np.nan_to_num(y), yaw)

    def pose_at(self, s_m: np.ndarray, last_row: np.ndarray) -> tuple[np.ndarray, ...]:
        """Poses (x, y, yaw), each (N,), at arc length s_m (N,) along each path, using rows up
        to last_row (N,) (the last valid one); straight on past it."""
        n = s_m.shape[0]
        cols = np.arange(n)
        s_tab = np.where(np.arange(self.s_m.shape[0])[:, None] <= last_row[None, :], self.s_m,
                         np.inf)
        k = np.clip((s_tab <= s_m[None, :]).sum(0) - 1, 0, None)
        k = np.minimum(k, last_row)
        k1 = np.minimum(k + 1, last_row)
        s0, s1 = self.s_m[k, cols], self.s_m[k1, cols]
        f = np.where(s1 > s0, (s_m - s0) / np.where(s1 > s0, s1 - s0, 1.0), 0.0)
        inside = k1 > k
        f = np.where(inside, np.clip(f, 0.0, 1.0), 0.0)
        x = self.x[k, cols] + f * (self.x[k1, cols] - self.x[k, cols])
        y = self.y[k, cols] + f * (self.y[k1, cols] - self.y[k, cols])
        yaw = self.yaw[k, cols] + f * np.angle(np.exp(1j * (self.yaw[k1, cols]
                                                             - self.yaw[k, cols])))
        beyond = np.maximum(s_m - self.s_m[last_row, cols], 0.0) * (~inside)
        return x + beyond * np.cos(yaw), y + beyond * np.sin(yaw), yaw
