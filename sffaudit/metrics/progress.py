"""Progress metrics: arrivals, distance driven, mean speed."""

from __future__ import annotations

import numpy as np

from sffaudit.log.findings import AuditEvent
from sffaudit.metrics.registry import REGISTRY, MetricContext


def _ego_events(ctx: MetricContext, kind: str) -> list[AuditEvent]:
    return [e for e in ctx.events if e.kind == kind and e.actor == ctx.ego_id]


@REGISTRY.register("arrivals", "count", "count", "Ego arrivals at its random destinations.")
def arrivals(ctx: MetricContext) -> tuple[float, bool]:
    return float(len(_ego_events(ctx, "arrival"))), ctx.ego_id >= 0


@REGISTRY.register("distance_driven_m", "m", "sum", "Distance the ego drove (speed integrated).")
def distance_driven_m(ctx: MetricContext) -> tuple[float, bool]:
    v = ctx.steps["ego_speed_mps"].to_numpy()
    return float(np.nansum(v[:-1]) * ctx.dt_s) if v.size > 1 else 0.0, ctx.ego_id >= 0


@REGISTRY.register("mean_speed_mps", "m/s", "mean", "Mean ego speed over the run.")
def mean_speed_mps(ctx: MetricContext) -> tuple[float, bool]:
    v = ctx.steps["ego_speed_mps"].to_numpy()
    v = v[np.isfinite(v)]
    return (float(v.mean()) if v.size else float("nan")), ctx.ego_id >= 0 and v.size > 0
