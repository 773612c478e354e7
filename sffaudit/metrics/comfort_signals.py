"""The ego's comfort signals, Savitzky-Golay filtered before differentiating, as nuPlan does.

nuPlan (`nuplan/planning/metrics/utils/state_extractors.py`) smooths the recorded acceleration
with `savgol_filter(polyorder=2, window_length=8)` (`extract_ego_acceleration`), takes jerk as the
Savitzky-Golay first derivative of that smoothed acceleration (`polyorder=2, window_length=15`,
`extract_ego_jerk`), and yaw rate / yaw acceleration as the first / second Savitzky-Golay
derivative of the unwrapped heading (`approximate_derivatives`: window 5, polyorder 2 for the
rate and 3 for the acceleration). Its windows count samples at nuPlan's 0.1 s step; we keep the
time they span (0.8 s, 1.5 s, 0.5 s, `ComfortFilter`) and take the nearest odd sample count,
so at our 0.05 s step the windows hold 17, 31 and 11 samples: an odd window is centred on its
sample, while nuPlan's even 8-sample window puts each smoothed value half a step off (a bias of
half a step times the slope). A window longer than the series shrinks to it, as in nuPlan.
The speed is smoothed with the acceleration's window; lateral acceleration is smoothed speed x
yaw rate (our logs carry no lateral acceleration). Differencing raw samples instead turns one
0.05 s step of stopping from 0.37 m/s into a "jerk" of 148 m/s^3.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sffaudit.errors import ConfigError
from sffaudit.metrics.savgol import savgol


@dataclass(frozen=True)
class ComfortFilter:
    """Savitzky-Golay windows [s] and polynomial orders (nuPlan's, see the module docstring)."""

    accel_window_s: float = 0.8
    jerk_window_s: float = 1.5
    yaw_window_s: float = 0.5
    poly_order: int = 2
    yaw_accel_poly_order: int = 3

    def __post_init__(self) -> None:
        if min(self.accel_window_s, self.jerk_window_s, self.yaw_window_s) <= 0:
            raise ConfigError("comfort filter windows must be > 0 s.")
        if self.poly_order < 1 or self.yaw_accel_poly_order < 2:
            raise ConfigError("comfort filter: poly_order >= 1 and yaw_accel_poly_order >= 2.")


COLUMNS = (
    "ego_speed_f_mps",
    "ego_accel_f_mps2",
    "ego_jerk_mps3",
    "ego_lat_accel_mps2",
    "ego_jerk_mag_mps3",
    "ego_yaw_rate_radps",
    "ego_yaw_accel_radps2",
)


def window_samples(window_s: float, dt_s: float, n: int) -> int:
    """2 floor(window_s / (2 dt_s)) + 1 samples, the odd count that spans window_s (nuPlan's
    15 and 5 at 0.1 s; its even 8 becomes 9), at most n (the largest odd count <= n)."""
    window = 2 * int(np.floor(0.5 * window_s / dt_s + 1e-9)) + 1
    return min(window, n if n % 2 else n - 1)


def _savgol(y: np.ndarray, window_s: float, dt_s: float, poly: int, deriv: int = 0) -> np.ndarray:
    n = y.size
    window = window_samples(window_s, dt_s, n)
    if window <= poly:  # too short a series to fit the polynomial: no estimate
        return np.full(n, np.nan)
    return savgol(y, window, poly, deriv=deriv, delta=dt_s)


def unwrap_heading(yaw_rad: np.ndarray) -> np.ndarray:
    """Headings equal to yaw_rad mod 2 pi with successive differences within +-pi (T,) [rad]."""
    return np.unwrap(yaw_rad)


def ego_comfort_signals(
    t_s: np.ndarray,
    speed_mps: np.ndarray,
    accel_mps2: np.ndarray,
    yaw_rad: np.ndarray,
    config: ComfortFilter | None = None,
) -> dict[str, np.ndarray]:
    """Filtered comfort signals of one actor over (T,) equally spaced steps t_s [s], from its
    speed [m/s], longitudinal acceleration [m/s^2] and heading [rad]. Returns the `COLUMNS`,
    each (T,): smoothed speed [m/s] and longitudinal acceleration [m/s^2], longitudinal jerk
    [m/s^3], lateral acceleration [m/s^2], jerk of the acceleration magnitude [m/s^3], yaw rate
    [rad/s] and yaw acceleration [rad/s^2]. All NaN when fewer than 3 steps are given."""
    cfg = config or ComfortFilter()
    T = t_s.size
    if T < 3:
        return {c: np.full(T, np.nan) for c in COLUMNS}
    dt_s = float(np.mean(np.diff(t_s)))
    p = cfg.poly_order
    speed_f = _savgol(speed_mps, cfg.accel_window_s, dt_s, p)
    accel_f = _savgol(accel_mps2, cfg.accel_window_s, dt_s, p)
    jerk = _savgol(accel_f, cfg.jerk_window_s, dt_s, p, deriv=1)
    heading = unwrap_heading(yaw_rad)
    yaw_rate = _savgol(heading, cfg.yaw_window_s, dt_s, p, deriv=1)
    yaw_accel = _savgol(heading, cfg.yaw_window_s, dt_s, cfg.yaw_accel_poly_order, deriv=2)
    lat = speed_f * yaw_rate
    mag_f = _savgol(np.hypot(accel_mps2, lat), cfg.accel_window_s, dt_s, p)
    jerk_mag = _savgol(mag_f, cfg.jerk_window_s, dt_s, p, deriv=1)
    return {
        "ego_speed_f_mps": speed_f,
        "ego_accel_f_mps2": accel_f,
        "ego_jerk_mps3": jerk,
        "ego_lat_accel_mps2": lat,
        "ego_jerk_mag_mps3": jerk_mag,
        "ego_yaw_rate_radps": yaw_rate,
        "ego_yaw_accel_radps2": yaw_accel,
    }
