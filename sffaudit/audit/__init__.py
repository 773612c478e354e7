"""The offline audit: RunLog -> AuditResult (per-step SFF/RSS recompute, blame, triggers,
consistency, metrics). Never imports the simulator.

The package itself is callable, `sffaudit.audit(path_or_log, **AuditConfig options)`
(`audit_any`), so that the notebook spelling works although `sffaudit.audit` names this
package; `sffaudit.audit.audit(log, config)` is the function on a `RunLog`.
"""

import sys
import types
from pathlib import Path
from typing import Any

from sffaudit.audit.result import AuditConfig, AuditResult
from sffaudit.audit.run import audit, audit_file
from sffaudit.log import RunLog, read


def audit_any(
    log: str | Path | RunLog, config: AuditConfig | None = None, **options: Any
) -> AuditResult:
    """Audit a recording given as a path or a `RunLog`: with `config`, or with
    `AuditConfig(**options)` (e.g. `sff_integration="grid"`, `rss=False`)."""
    if config is not None and options:
        raise TypeError("give either config or AuditConfig options, not both")
    run = log if isinstance(log, RunLog) else read(log)
    return audit(run, config or AuditConfig(**options))


class _CallablePackage(types.ModuleType):
    """This package's module type: calling it is `audit_any`."""

    def __call__(
        self, log: str | Path | RunLog, config: AuditConfig | None = None, **options: Any
    ) -> AuditResult:
        return audit_any(log, config, **options)


sys.modules[__name__].__class__ = _CallablePackage

__all__ = ["AuditConfig", "AuditResult", "audit", "audit_any", "audit_file"]
