"""The offline audit: RunLog -> AuditResult (per-step SFF/RSS recompute, blame, triggers,
consistency, metrics). Never imports the simulator."""

from sffaudit.audit.result import AuditConfig, AuditResult
from sffaudit.audit.run import audit, audit_file

__all__ = ["AuditConfig", "AuditResult", "audit", "audit_file"]
