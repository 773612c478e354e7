"""Traffic-rule metrics: red-light violations."""

from __future__ import annotations

from sffaudit.metrics.registry import REGISTRY, MetricContext


@REGISTRY.register(
    "red_light_violations",
    "count",
    "count",
    "Stop lines the ego (every actor without ego) crossed on red.",
)
def red_light_violations(ctx: MetricContext) -> float:
    reds = [e for e in ctx.events if e.kind == "red_light"]
    if ctx.ego_id < 0:
        return float(len(reds))
    return float(sum(1 for e in reds if e.actor == ctx.ego_id))
