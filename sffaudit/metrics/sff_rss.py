"""SFF and RSS metrics: time in the unsafe set, constraint violations, RSS danger, disagreements."""

from __future__ import annotations

import numpy as np

from sffaudit.metrics.registry import REGISTRY, MetricContext


@REGISTRY.register(
    "time_rho_positive_s", "s", "duration", "Time the ego's safety potential was > 0."
)
def time_rho_positive_s(ctx: MetricContext) -> tuple[float, bool]:
    rho = ctx.steps["ego_max_rho"].to_numpy()
    return float(np.count_nonzero(rho > 0) * ctx.dt_s), ctx.ego_id >= 0


@REGISTRY.register(
    "ego_constraint_violations",
    "steps",
    "count",
    "Steps where the ego violated the SFF constraint.",
)
def ego_constraint_violations(ctx: MetricContext) -> tuple[float, bool]:
    return float(np.count_nonzero(ctx.steps["ego_violation"].to_numpy())), ctx.ego_id >= 0


def _rss_must_brake(ctx: MetricContext) -> np.ndarray:
    """(T,) bool: RSS found a dangerous situation in which the ego itself must respond
    (its proper response caps the longitudinal acceleration below zero). A dangerous situation
    that only the other actor must resolve (a follower too close behind the ego) is not counted."""
    if "rss_accel_max_mps2" in ctx.steps:
        cap = ctx.steps["rss_accel_max_mps2"].to_numpy(dtype=float)
        return ctx.steps["rss_dangerous"].to_numpy().astype(bool) & (
            np.nan_to_num(cap, nan=1.0) < 0
        )
    return ctx.steps["rss_dangerous"].to_numpy().astype(bool)


@REGISTRY.register(
    "rss_dangerous_time_s",
    "s",
    "duration",
    "Time RSS judged the situation dangerous with the ego required to brake.",
)
def rss_dangerous_time_s(ctx: MetricContext) -> tuple[float, bool]:
    computed = bool(ctx.steps["rss_valid"].any()) if "rss_valid" in ctx.steps else True
    return float(np.count_nonzero(_rss_must_brake(ctx)) * ctx.dt_s), ctx.ego_id >= 0 and computed


@REGISTRY.register(
    "rss_sff_disagreements",
    "steps",
    "count",
    "Steps where RSS requires the ego to brake but its SFF potential is 0, or the reverse.",
)
def rss_sff_disagreements(ctx: MetricContext) -> tuple[float, bool]:
    rho_pos = ctx.steps["ego_max_rho"].to_numpy() > 0
    computed = bool(ctx.steps["rss_valid"].any()) if "rss_valid" in ctx.steps else True
    return float(np.count_nonzero(_rss_must_brake(ctx) != rho_pos)), ctx.ego_id >= 0 and computed
