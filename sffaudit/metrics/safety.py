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


def _finite_extreme(ctx: MetricContext, column: str, how: str) -> tuple[float, bool]:
    if column not in ctx.steps:
        return float("nan"), False
    v = ctx.steps[column].to_numpy(dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return (float("inf") if how == "min" else float("nan")), False
    return float(v.min() if how == "min" else v.max()), ctx.ego_id >= 0


@REGISTRY.register(
    "min_ttc_s",
    "s",
    "min",
    "Minimum time to collision of the ego with any actor: first contact of the two boxes at "
    "constant velocity (sffaudit.metrics.criticality.ttc_cv), crossing paths included.",
)
def min_ttc_s(ctx: MetricContext) -> tuple[float, bool]:
    return _finite_extreme(ctx, "min_ttc_s", "min")


@REGISTRY.register(
    "min_ttc_ca_s",
    "s",
    "min",
    "Minimum time to collision of the ego with any actor at constant acceleration "
    "(sffaudit.metrics.criticality.ttc_ca).",
)
def min_ttc_ca_s(ctx: MetricContext) -> tuple[float, bool]:
    return _finite_extreme(ctx, "min_ttc_ca_s", "min")


@REGISTRY.register(
    "min_thw_s",
    "s",
    "min",
    "Minimum time headway of the ego: time to reach any actor's present box at constant "
    "velocity (sffaudit.metrics.criticality.time_headway).",
)
def min_thw_s(ctx: MetricContext) -> tuple[float, bool]:
    return _finite_extreme(ctx, "min_thw_s", "min")


@REGISTRY.register(
    "max_drac_mps2",
    "m/s^2",
    "max",
    "Largest finite deceleration the ego required to avoid its TTC partner "
    "(sffaudit.metrics.criticality.required_deceleration); unavoidable steps are left out.",
)
def max_drac_mps2(ctx: MetricContext) -> tuple[float, bool]:
    return _finite_extreme(ctx, "drac_mps2", "max")
