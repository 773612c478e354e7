"""Rule "escape": which unavoidable overlaps the ego may leave by accelerating, and where not.

When no candidate can keep the potential with an actor from being positive, the selection
(`select`) normally falls back to the safety procedure itself, full braking: the spacetime
measure of an overlap is smaller when the ego drives through a claim fast than when it stops
in it, so "least rise" would pick acceleration into an obstacle ahead. For an actor that comes
from behind or from the side braking leaves the ego in its way, so for these the least rise
decides (accelerating out of the way allowed) — `escapable`, one of:
- `behind_rear`: the actor's centre is behind the ego's rear bumper;
- `beside_slow_ego`: while the ego is slower than side_escape_mps (a standing start), a moving
  actor (> 0.5 m/s) more lateral than longitudinal and not ahead of the ego's front (0: off);
- `crossing_at_side`: a moving actor (> 1 m/s) whose heading line crosses the ego's, ahead of
  it, at an angle with |sin| > cross_escape_sin, while its corridor (the line widened by both
  half widths) starts on the ego's heading line more than CROSS_FRONT_M behind the ego's front
  bumper: it comes at the ego's side (0: off).
And never across a stop line: while the nominal stops for a red or yellow light, no candidate
exceeds it (`cap_at_light`): a car closing from behind is not escaped across the line.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sffaudit.policies.sff.tables import Bodies, RuleParams

CROSS_FRONT_M = 0.5


@njit(cache=True, inline="always")
def behind_rear(lon_m: float, half_length_m: float) -> bool:
    """Whether a point lon_m [m] along the ego's heading from its centre is behind its rear."""
    return lon_m < -half_length_m


@njit(cache=True, inline="always")
def beside_slow_ego(
    lon_m: float,
    lat_m: float,
    half_length_m: float,
    ego_mps: float,
    other_mps: float,
    side_escape_mps: float,
) -> bool:
    """Whether an actor at (lon_m, lat_m) [m] in the ego's frame, at other_mps, is a moving
    actor beside an ego slower than side_escape_mps [m/s] (see the module docstring)."""
    return (
        ego_mps < side_escape_mps
        and abs(lat_m) > abs(lon_m)
        and lon_m < half_length_m
        and other_mps > 0.5
    )


@njit(cache=True, error_model="numpy")
def crossing_at_side(bodies: Bodies, e: int, r: int, cross_escape_sin: float) -> bool:
    """Whether actor row `r` crosses the ego's (row e) heading line at its side (see the module
    docstring); False when cross_escape_sin <= 0."""
    if not (cross_escape_sin > 0.0 and bodies.speed[r] > 1.0):
        return False
    ce, se = math.cos(bodies.yaw[e]), math.sin(bodies.yaw[e])
    dx, dy = bodies.x[r] - bodies.x[e], bodies.y[r] - bodies.y[e]
    ux, uy = math.cos(bodies.yaw[r]), math.sin(bodies.yaw[r])
    cr = ce * uy - se * ux  # sin of the crossing angle
    if not abs(cr) > cross_escape_sin:
        return False
    t_e = (dx * uy - dy * ux) / cr  # crossing point along the ego's heading
    s_r = (dx * se - dy * ce) / cr  # ... along the actor's
    reach = 0.5 * (bodies.width[e] + bodies.width[r]) / abs(cr)  # where the bodies can meet
    return s_r > 0.0 and t_e - reach < 0.5 * bodies.length[e] - CROSS_FRONT_M


@njit(cache=True, error_model="numpy")
def escapable(bodies: Bodies, e: int, r: int, params: RuleParams) -> bool:
    """Whether the ego (row e) may leave an unavoidable overlap with row `r` by the least rise
    instead of full braking: `behind_rear`, `beside_slow_ego` or `crossing_at_side`."""
    ce, se = math.cos(bodies.yaw[e]), math.sin(bodies.yaw[e])
    dx, dy = bodies.x[r] - bodies.x[e], bodies.y[r] - bodies.y[e]
    lon, lat = dx * ce + dy * se, -dx * se + dy * ce
    half = 0.5 * bodies.length[e]
    return (
        behind_rear(lon, half)
        or beside_slow_ego(lon, lat, half, bodies.speed[e], bodies.speed[r], params.side_escape_mps)
        or crossing_at_side(bodies, e, r, params.cross_escape_sin)
    )


@njit(cache=True)
def cap_at_light(grid: np.ndarray, nominal_index: int, light: int, caps: bool) -> np.ndarray:
    """The candidates (C,) [m/s^2] allowed while the nominal stops for a light (light >= 0, a
    LightState): none above the nominal when `caps` (SffTuning.light_caps_accel)."""
    if caps and light >= 0:
        return grid[: nominal_index + 1]
    return grid
