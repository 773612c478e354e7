"""Comfort metrics of the ego: hard brakes, and nuPlan's comfort statistics with its bounds.

The signals are the Savitzky-Golay filtered step columns of `sffaudit.metrics.comfort_signals`
(the audit writes them; a metric whose column is missing is not valid). Each statistic is
checked against nuPlan's comfort bound (`nuplan/planning/metrics/evaluation_metrics/common/
ego_is_comfortable.py` and the within-bound metrics it combines), named in its description;
`ego_is_comfortable` is 1 when all six hold, as nuPlan's `ego_is_comfortable`. Bounds can be
overridden through `MetricContext.extra["comfort_bounds"]` (a `ComfortBounds`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sffaudit.metrics.registry import REGISTRY, MetricContext


@dataclass(frozen=True)
class ComfortBounds:
    """nuPlan's ego comfort bounds: longitudinal acceleration in [min_lon_accel_mps2,
    max_lon_accel_mps2], |lateral acceleration| <= max_abs_lat_accel_mps2, |jerk magnitude| <=
    max_abs_mag_jerk_mps3, |longitudinal jerk| <= max_abs_lon_jerk_mps3, |yaw rate| <=
    max_abs_yaw_rate_radps, |yaw acceleration| <= max_abs_yaw_accel_radps2."""

    min_lon_accel_mps2: float = -4.05
    max_lon_accel_mps2: float = 2.40
    max_abs_lat_accel_mps2: float = 4.89
    max_abs_mag_jerk_mps3: float = 8.37
    max_abs_lon_jerk_mps3: float = 4.13
    max_abs_yaw_rate_radps: float = 0.95
    max_abs_yaw_accel_radps2: float = 1.93


NUPLAN_BOUNDS = ComfortBounds()


def _bounds(ctx: MetricContext) -> ComfortBounds:
    extra = ctx.extra or {}
    return extra.get("comfort_bounds", NUPLAN_BOUNDS)


@REGISTRY.register(
    "hard_brakes",
    "count",
    "count",
    "Onsets of ego deceleration harder than the hard-brake threshold.",
)
def hard_brakes(ctx: MetricContext) -> tuple[float, bool]:
    a = ctx.steps["ego_accel_mps2"].to_numpy()
    hard = a < -ctx.hard_brake_mps2
    onsets = np.count_nonzero(hard[1:] & ~hard[:-1]) + int(hard[:1].sum())
    return float(onsets), ctx.ego_id >= 0


def _column(ctx: MetricContext, name: str) -> np.ndarray | None:
    if ctx.ego_id < 0 or name not in ctx.steps:
        return None
    v = ctx.steps[name].to_numpy(dtype=float)
    v = v[np.isfinite(v)]
    return v if v.size else None


def _extreme(ctx: MetricContext, name: str, how: str) -> tuple[float, bool]:
    v = _column(ctx, name)
    if v is None:
        return float("nan"), False
    value = {"max": v.max(), "min": v.min(), "maxabs": np.abs(v).max()}[how]
    return float(value), True


# name, column, statistic, unit, description (the nuPlan metric and its bound field)
_STATS = (
    ("max_jerk_mps3", "ego_jerk_mps3", "maxabs", "m/s^3",
     "Maximum absolute longitudinal jerk of the ego, Savitzky-Golay filtered "
     "(nuPlan ego_lon_jerk; comfort bound max_abs_lon_jerk = {max_abs_lon_jerk_mps3} m/s^3)."),
    ("min_lon_accel_mps2", "ego_accel_f_mps2", "min", "m/s^2",
     "Minimum longitudinal acceleration of the ego, Savitzky-Golay filtered "
     "(nuPlan ego_lon_acceleration; comfort bound min_lon_accel = {min_lon_accel_mps2} m/s^2)."),
    ("max_lon_accel_mps2", "ego_accel_f_mps2", "max", "m/s^2",
     "Maximum longitudinal acceleration of the ego, Savitzky-Golay filtered "
     "(nuPlan ego_lon_acceleration; comfort bound max_lon_accel = {max_lon_accel_mps2} m/s^2)."),
    ("max_abs_lat_accel_mps2", "ego_lat_accel_mps2", "maxabs", "m/s^2",
     "Maximum absolute lateral acceleration of the ego (filtered speed x yaw rate) "
     "(nuPlan ego_lat_acceleration; comfort bound max_abs_lat_accel = "
     "{max_abs_lat_accel_mps2} m/s^2)."),
    ("max_abs_jerk_mag_mps3", "ego_jerk_mag_mps3", "maxabs", "m/s^3",
     "Maximum absolute jerk of the ego's acceleration magnitude, Savitzky-Golay filtered "
     "(nuPlan ego_jerk; comfort bound max_abs_mag_jerk = {max_abs_mag_jerk_mps3} m/s^3)."),
    ("max_abs_yaw_rate_radps", "ego_yaw_rate_radps", "maxabs", "rad/s",
     "Maximum absolute yaw rate of the ego, Savitzky-Golay derivative of the heading "
     "(nuPlan ego_yaw_rate; comfort bound max_abs_yaw_rate = {max_abs_yaw_rate_radps} rad/s)."),
    ("max_abs_yaw_accel_radps2", "ego_yaw_accel_radps2", "maxabs", "rad/s^2",
     "Maximum absolute yaw acceleration of the ego, Savitzky-Golay second derivative of the "
     "heading (nuPlan ego_yaw_acceleration; comfort bound max_abs_yaw_accel = "
     "{max_abs_yaw_accel_radps2} rad/s^2)."),
)  # fmt: skip


def _register(name: str, column: str, how: str, unit: str, description: str) -> None:
    kind = "min" if how == "min" else "max"
    text = description.format(**NUPLAN_BOUNDS.__dict__)

    @REGISTRY.register(name, unit, kind, text)
    def metric(ctx: MetricContext) -> tuple[float, bool]:
        return _extreme(ctx, column, how)


for _spec in _STATS:
    _register(*_spec)


def within_bounds(ctx: MetricContext) -> dict[str, bool] | None:
    """Each nuPlan comfort check (named by its bound field) -> passed; None if any signal is
    missing."""
    b = _bounds(ctx)
    checks = {
        "min_lon_accel": ("ego_accel_f_mps2", "min", lambda v: v >= b.min_lon_accel_mps2),
        "max_lon_accel": ("ego_accel_f_mps2", "max", lambda v: v <= b.max_lon_accel_mps2),
        "max_abs_lat_accel": (
            "ego_lat_accel_mps2", "maxabs", lambda v: v <= b.max_abs_lat_accel_mps2),
        "max_abs_mag_jerk": ("ego_jerk_mag_mps3", "maxabs", lambda v: v <= b.max_abs_mag_jerk_mps3),
        "max_abs_lon_jerk": ("ego_jerk_mps3", "maxabs", lambda v: v <= b.max_abs_lon_jerk_mps3),
        "max_abs_yaw_rate": (
            "ego_yaw_rate_radps", "maxabs", lambda v: v <= b.max_abs_yaw_rate_radps),
        "max_abs_yaw_accel": (
            "ego_yaw_accel_radps2", "maxabs", lambda v: v <= b.max_abs_yaw_accel_radps2),
    }  # fmt: skip
    out = {}
    for name, (column, how, ok) in checks.items():
        value, valid = _extreme(ctx, column, how)
        if not valid:
            return None
        out[name] = bool(ok(value))
    return out


_B = NUPLAN_BOUNDS


@REGISTRY.register(
    "ego_is_comfortable",
    "bool",
    "ratio",
    "1 when every filtered comfort statistic of the ego is within nuPlan's comfort bounds "
    f"(nuPlan ego_is_comfortable: min_lon_accel {_B.min_lon_accel_mps2}, max_lon_accel "
    f"{_B.max_lon_accel_mps2}, max_abs_lat_accel {_B.max_abs_lat_accel_mps2} m/s^2, "
    f"max_abs_mag_jerk {_B.max_abs_mag_jerk_mps3}, max_abs_lon_jerk {_B.max_abs_lon_jerk_mps3} "
    f"m/s^3, max_abs_yaw_rate {_B.max_abs_yaw_rate_radps} rad/s, max_abs_yaw_accel "
    f"{_B.max_abs_yaw_accel_radps2} rad/s^2), else 0.",
)
def ego_is_comfortable(ctx: MetricContext) -> tuple[float, bool]:
    checks = within_bounds(ctx)
    if checks is None:
        return float("nan"), False
    return float(all(checks.values())), True
