"""The protocol an ego policy implements.

The world builds an `Observation` (a data-contract type, `sffaudit.log.observation`) each step;
a policy returns a `sffaudit.log.Decision`. A policy never touches the world.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from sffaudit.log import Decision
from sffaudit.log.observation import Observation

__all__ = ["Observation", "Policy"]


@runtime_checkable
class Policy(Protocol):
    """An ego policy: `reset` at the start of a run, `decide` every step."""

    name: str

    def reset(self, obs: Observation) -> None: ...

    def decide(self, obs: Observation) -> Decision: ...
