"""The notebook API: `sffaudit.load(path)` and `sffaudit.audit(path_or_log)`.

    >>> import sffaudit
    >>> log = sffaudit.load("recordings/sample.mcap")
    >>> log.states_long().head()          # one row per actor-step
    >>> result = sffaudit.audit(log)      # or a path; AuditConfig options as keywords
    >>> result.steps, result.pairs        # DataFrames

`import sffaudit` stays light: the top-level package resolves these two names on first use
(PEP 562 `__getattr__`), so numba, pandas and torch load only when they are needed.
`sffaudit.audit` is the `sffaudit.audit` package itself, which is callable (`audit_any`).
"""

from __future__ import annotations

from pathlib import Path

import sffaudit.audit as audit
from sffaudit.log import RunLog, read


def load(path: str | Path) -> RunLog:
    """The recording at `path` (`sffaudit.log.read`): `.states` (T, N) arrays and
    `.states_long()`, `.decisions` and `.events` DataFrames, `.meta`, `.road_map`."""
    return read(path)


__all__ = ["audit", "load"]
