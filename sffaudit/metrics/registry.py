"""A registry of run metrics: small pure functions, each returning name, unit, value and validity.

Following waymax and nuPlan: registering an existing name is an error, asking for an unknown name
is an error, and a metric that cannot be computed from the log says so with `valid=False`
instead of returning a made-up number.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from sffaudit.errors import ConfigError
from sffaudit.log.findings import AuditEvent, Collision
from sffaudit.log.names import HARD_BRAKE_MPS2


@dataclass(frozen=True)
class MetricContext:
    """What a metric may look at. steps/pairs/events as in `AuditResult`; collisions with their
    blame verdicts; dt_s the log's step [s]; ego_id the ego's actor id (-1 if none)."""

    steps: pd.DataFrame
    pairs: pd.DataFrame
    events: Sequence[AuditEvent]
    collisions: Sequence[Collision]
    dt_s: float
    ego_id: int
    hard_brake_mps2: float = HARD_BRAKE_MPS2
    extra: Mapping[str, Any] | None = None


@dataclass(frozen=True)
class MetricResult:
    """One metric value. kind: count | mean | max | min | ratio | sum | duration."""

    name: str
    unit: str
    kind: str
    value: float
    valid: bool = True
    description: str = ""

    def to_dict(self) -> dict[str, Any]:
        value = float(self.value) if self.valid and np.isfinite(self.value) else None
        return {
            "name": self.name,
            "unit": self.unit,
            "kind": self.kind,
            "value": value,
            "valid": bool(self.valid and value is not None),
            "description": self.description,
        }


MetricFn = Callable[[MetricContext], float | tuple[float, bool]]


@dataclass(frozen=True)
class MetricSpec:
    name: str
    unit: str
    kind: str
    description: str
    fn: MetricFn


class MetricRegistry:
    """Name -> metric. Immutable once built via `register` calls at import of the metric modules."""

    def __init__(self) -> None:
        self._specs: dict[str, MetricSpec] = {}

    def register(
        self, name: str, unit: str, kind: str, description: str
    ) -> Callable[[MetricFn], MetricFn]:
        """Decorator. Raises ConfigError on a duplicate name."""

        def deco(fn: MetricFn) -> MetricFn:
            if name in self._specs:
                raise ConfigError(f"metric {name!r} is registered twice.")
            self._specs[name] = MetricSpec(name, unit, kind, description, fn)
            return fn

        return deco

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._specs)

    def spec(self, name: str) -> MetricSpec:
        if name not in self._specs:
            raise ConfigError(f"unknown metric {name!r}; known: {', '.join(self._specs)}.")
        return self._specs[name]

    def compute(
        self, ctx: MetricContext, names: Iterable[str] | None = None
    ) -> dict[str, MetricResult]:
        """Compute the named metrics (all when None), in registration order."""
        out: dict[str, MetricResult] = {}
        for name in self.names if names is None else names:
            spec = self.spec(name)
            raw = spec.fn(ctx)
            value, valid = raw if isinstance(raw, tuple) else (raw, True)
            value = float(value)
            out[name] = MetricResult(
                name,
                spec.unit,
                spec.kind,
                value,
                bool(valid and np.isfinite(value)),
                spec.description,
            )
        return out


REGISTRY = MetricRegistry()
