"""Comfort metrics: hard brakes and maximum jerk of the ego."""

from __future__ import annotations

import numpy as np

from sffaudit.metrics.registry import REGISTRY, MetricContext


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


@REGISTRY.register(
    "max_jerk_mps3", "m/s^3", "max", "Maximum absolute longitudinal jerk of the ego."
)
def max_jerk_mps3(ctx: MetricContext) -> tuple[float, bool]:
    j = np.abs(ctx.steps["ego_jerk_mps3"].to_numpy())
    return (float(np.nanmax(j)) if j.size else 0.0), ctx.ego_id >= 0 and j.size > 0
