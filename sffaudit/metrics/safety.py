"""Safety metrics: collisions, at-fault collisions, accident-free steps, minimum TTC."""

from __future__ import annotations

import numpy as np

from sffaudit.log.findings import Collision
from sffaudit.metrics.registry import REGISTRY, MetricContext


def _ego_collisions(ctx: MetricContext) -> list[Collision]:
    return [c for c in ctx.collisions if c.involves(ctx.ego_id)]


@REGISTRY.register(
    "collisions", "count", "count", "Collisions involving the ego (all pairs without ego)."
)
def collisions(ctx: MetricContext) -> float:
    return float(len(_ego_collisions(ctx) if ctx.ego_id >= 0 else ctx.collisions))


@REGISTRY.register(
    "at_fault_collisions",
    "count",
    "count",
    "Collisions where the ego (every actor without ego) is at fault.",
)
def at_fault_collisions(ctx: MetricContext) -> float:
    if ctx.ego_id < 0:
        return float(sum(1 for c in ctx.collisions if c.at_fault))
    return float(sum(1 for c in _ego_collisions(ctx) if ctx.ego_id in c.at_fault))


@REGISTRY.register(
    "accident_free_steps",
    "steps",
    "count",
    "Steps from the start to the ego's first collision (or the end).",
)
def accident_free_steps(ctx: MetricContext) -> tuple[float, bool]:
    if ctx.ego_id < 0:
        return float("nan"), False
    first = min((c.step for c in _ego_collisions(ctx)), default=None)
    steps = ctx.steps["step"].to_numpy()
    if first is None:
        return float(steps.size), True
    return float(np.count_nonzero(steps < first)), True


@REGISTRY.register("min_ttc_s", "s", "min", "Minimum time to collision of the ego with any actor.")
def min_ttc_s(ctx: MetricContext) -> tuple[float, bool]:
    ttc = ctx.steps["min_ttc_s"].to_numpy()
    finite = ttc[np.isfinite(ttc)]
    return (
        float(finite.min()) if finite.size else float("inf")
    ), ctx.ego_id >= 0 and finite.size > 0
