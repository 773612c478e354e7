"""Run metrics as small pure functions in a registry (arrivals, accident-free time, ...)."""

from sffaudit.metrics import comfort, progress, rules, safety, sff_rss  # noqa: F401  (registers)
from sffaudit.metrics.registry import REGISTRY, MetricContext, MetricRegistry, MetricResult

__all__ = ["REGISTRY", "MetricContext", "MetricRegistry", "MetricResult", "compute_metrics"]


def compute_metrics(ctx: MetricContext) -> dict[str, MetricResult]:
    """All registered metrics for one audited run."""
    return REGISTRY.compute(ctx)
