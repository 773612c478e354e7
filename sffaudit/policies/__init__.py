"""Ego policies and their registry.

`make_policy(name, **params)` builds one by name. Each entry names a module and a class and is
imported only when asked for, so a missing or broken policy module does not break the others.
Adding a policy is one line in `_REGISTRY`.
"""

from __future__ import annotations

import importlib
from typing import Any

from sffaudit.errors import ConfigError
from sffaudit.policies.base import Observation, Policy

_REGISTRY: dict[str, str] = {
    "none": "sffaudit.policies.none:NonePolicy",
    "autopilot": "sffaudit.policies.autopilot:AutopilotPolicy",
    "rss": "sffaudit.policies.rss:RssPolicy",
    "sff": "sffaudit.policies.sff:SffPolicy",
}


def policy_names() -> tuple[str, ...]:
    """The registered policy names, sorted."""
    return tuple(sorted(_REGISTRY))


def make_policy(name: str, **params: Any) -> Policy:
    """A new policy `name` built with `params`; ConfigError for an unknown name."""
    target = _REGISTRY.get(name)
    if target is None:
        raise ConfigError(
            f"Unknown policy {name!r}; choose one of: {', '.join(policy_names())}."
        )
    module_name, cls_name = target.split(":")
    cls = getattr(importlib.import_module(module_name), cls_name)
    try:
        return cls(**params)
    except TypeError as exc:
        raise ConfigError(f"Policy {name!r} does not take these parameters ({exc}).") from None


__all__ = ["Observation", "Policy", "make_policy", "policy_names"]
