"""The configuration sections at the end of `report.html`: the run's identity, the scenario and
policy parameters (a list of records, such as the vehicle blueprints, as a table of its own) and
the audit's configuration with the time of each stage."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from sffaudit.report.fmt import flatten, fmt_num
from sffaudit.report.html_parts import esc, kv_table, table

if TYPE_CHECKING:
    from sffaudit.audit.result import AuditResult


def _identity(result: AuditResult) -> str:
    log, meta = result.log, result.log.meta
    rows: list[tuple[str, Any]] = [
        ("file", log.path.name),
        ("SHA-256", log.sha256),
        ("schema version", meta.schema_version),
        ("source", meta.source),
        ("git commit (recording)", meta.git_commit),
        ("seed", meta.seed),
        ("dt [s]", meta.dt_s),
        ("steps planned", meta.steps_planned),
        ("steps recovered", getattr(log, "recovered_steps", len(result.steps))),
        ("complete", bool(getattr(log, "complete", True))),
        ("truncated", bool(getattr(log, "truncated", False))),
        ("interrupted", bool(getattr(log, "interrupted", False))),
        ("ego id", meta.ego_id if int(meta.ego_id) >= 0 else "none (a drive without an ego)"),
    ]
    versions = [(f"version: {k}", v) for k, v in sorted((meta.package_versions or {}).items())]
    return (
        "<section id='identity'><h2>Run identity</h2><div class='cols'>"
        f"<div>{kv_table(rows, ('field', 'value'))}</div>"
        f"<div>{kv_table(versions, ('package (recording)', 'version'))}</div>"
        "</div></section>"
    )


def is_record_list(value: Any) -> bool:
    """A non-empty list whose items are all mappings (e.g. the vehicle blueprints)."""
    return (
        isinstance(value, (list, tuple))
        and bool(value)
        and all(isinstance(v, Mapping) for v in value)
    )


def record_table(title: str, records: list[Mapping[str, Any]]) -> str:
    """One row per record, one column per key (first seen first, `name` and `kind` leading);
    nested values flattened into dotted columns."""
    flat = [dict(flatten(dict(r))) for r in records]
    cols = list(dict.fromkeys(k for r in flat for k in r))
    cols.sort(key=lambda k: (k not in ("name", "kind"), k != "name"))
    rows = [[fmt_num(r.get(c)) for c in cols] for r in flat]
    return f"<h3>{esc(title)}</h3>" + table(cols, rows)


def parameter_tables(params: Mapping[str, Any]) -> tuple[list[tuple[str, Any]], list[str]]:
    """(key-value rows, HTML tables): lists of records become tables of their own."""
    rows, tables = [], []
    for key, value in flatten(dict(params)):
        if is_record_list(value):
            tables.append(record_table(key, list(value)))
        else:
            rows.append((key, value))
    return rows, tables


def _parameters(result: AuditResult) -> str:
    meta = result.log.meta
    scenario, scenario_tables = parameter_tables(meta.scenario or {})
    policy, policy_tables = parameter_tables(meta.policy_params or {})
    policy = [("policy", meta.policy), *[(f"param.{k}", v) for k, v in policy]]
    return (
        "<section id='parameters'><h2>Scenario and policy</h2><div class='cols'>"
        f"<div><h3>Scenario</h3>{kv_table(scenario, ('parameter', 'value'))}</div>"
        f"<div><h3>Policy</h3>{kv_table(policy, ('parameter', 'value'))}"
        f"{''.join(policy_tables)}</div>"
        "</div>" + "".join(scenario_tables) + "</section>"
    )


def _audit_config(result: AuditResult) -> str:
    cfg = result.config
    rows = list(dataclasses.asdict(cfg).items()) if dataclasses.is_dataclass(cfg) else []
    timings = [(f"time: {k} [s]", v) for k, v in (result.timings_s or {}).items()]
    return (
        "<section id='audit-config'><h2>Audit configuration</h2><div class='cols'>"
        f"<div>{kv_table(rows, ('option', 'value'))}</div>"
        f"<div>{kv_table(timings, ('stage', 'seconds'))}</div></div></section>"
    )


def configuration_sections(result: AuditResult) -> str:
    """Identity, scenario and policy, audit configuration: the end of the page."""
    return _identity(result) + _parameters(result) + _audit_config(result)
