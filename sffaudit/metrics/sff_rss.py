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


@REGISTRY.register(
    "rss_dangerous_time_s", "s", "duration", "Time RSS judged the ego's situation dangerous."
)
def rss_dangerous_time_s(ctx: MetricContext) -> tuple[float, bool]:
    d = ctx.steps["rss_dangerous"].to_numpy()
    computed = bool(ctx.steps["rss_valid"].all()) if "rss_valid" in ctx.steps else True
    return float(np.count_nonzero(d) * ctx.dt_s), ctx.ego_id >= 0 and computed


@REGISTRY.register(
    "rss_sff_disagreements",
    "steps",
    "count",
    "Steps where RSS says dangerous but SFF potential is 0, or SFF violation but RSS safe.",
)
def rss_sff_disagreements(ctx: MetricContext) -> tuple[float, bool]:
    dangerous = ctx.steps["rss_dangerous"].to_numpy().astype(bool)
    rho_pos = ctx.steps["ego_max_rho"].to_numpy() > 0
    return float(np.count_nonzero(dangerous != rho_pos)), ctx.ego_id >= 0
