"""`report.html`: one self-contained page for a safety reviewer (inline CSS, inline PNG images,
no scripts, no external URLs).

Every string that comes from a log or the audit (file names, rationale, detail, verdicts,
parameters and their keys) is passed through `esc` (html.escape) before it reaches the page.
"""

from __future__ import annotations

from collections.abc import Mapping
from importlib import resources
from typing import TYPE_CHECKING, Any

import pandas as pd

from sffaudit.report.fmt import (
    NA,
    fault_text,
    first_violator,
    flatten,
    fmt_num,
    is_missing,
    margin_text,
)
from sffaudit.report.html_moments import SceneMaker, moments_section
from sffaudit.report.html_parts import esc, kv_table, table
from sffaudit.report.timeline import MARKER_COLORS, MARKER_LABELS, collect_markers, timeline_png
from sffaudit.report.trace_md import truncation_note
from sffaudit.report.triggers import triggers_section

if TYPE_CHECKING:
    from sffaudit.audit.result import AuditResult

# Metrics shown as cards at the top, in this order (the full table lists all of them).
HEADLINE_METRICS = (
    "arrivals",
    "collisions",
    "at_fault_collisions",
    "accident_free_steps",
    "red_light_violations",
    "ego_constraint_violations",
    "hard_brakes",
    "min_ttc_s",
    "time_rho_positive_s",
    "rss_dangerous_time_s",
    "mean_speed_mps",
    "distance_driven_m",
)
# Metrics whose non-zero value is bad news (the card turns red).
ALERT_METRICS = frozenset(
    {"collisions", "at_fault_collisions", "red_light_violations", "ego_constraint_violations"}
)
MAX_EVENT_ROWS = 300


# --------------------------------------------------------------------------------- sections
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
        ("ego id", meta.ego_id),
    ]
    versions = [(f"version: {k}", v) for k, v in sorted((meta.package_versions or {}).items())]
    return (
        "<section id='identity'><h2>Run identity</h2><div class='cols'>"
        f"<div>{kv_table(rows, ('field', 'value'))}</div>"
        f"<div>{kv_table(versions, ('package (recording)', 'version'))}</div>"
        "</div></section>"
    )


def _parameters(result: AuditResult) -> str:
    meta = result.log.meta
    scenario = flatten(dict(meta.scenario or {}))
    policy = [("policy", meta.policy), *flatten(dict(meta.policy_params or {}), "param")]
    return (
        "<section id='parameters'><h2>Scenario and policy</h2><div class='cols'>"
        f"<div><h3>Scenario</h3>{kv_table(scenario, ('parameter', 'value'))}</div>"
        f"<div><h3>Policy</h3>{kv_table(policy, ('parameter', 'value'))}</div>"
        "</div></section>"
    )


def _metric_value(m: Any) -> tuple[str, bool]:
    valid = bool(getattr(m, "valid", False)) and not is_missing(getattr(m, "value", None))
    return (fmt_num(m.value) if valid else NA), valid


def _kpis(result: AuditResult) -> str:
    metrics = result.metrics
    cards = []
    for name in HEADLINE_METRICS:
        m = metrics.get(name)
        if m is None:
            continue
        text, valid = _metric_value(m)
        alert = valid and name in ALERT_METRICS and float(m.value) > 0
        unit = "" if m.unit in ("count",) else m.unit
        cards.append(
            f"<div class='kpi{' alert' if alert else ''}'><div class='n'>{esc(name)}</div>"
            f"<div><span class='v{'' if valid else ' na'}'>{esc(text)}</span>"
            f"<span class='u'>{esc(unit) if valid else ''}</span></div></div>"
        )
    rows = []
    for name, m in metrics.items():
        text, valid = _metric_value(m)
        rows.append((name, text, m.unit, m.kind, "yes" if valid else "no", m.description))
    return (
        "<section id='kpis'><h2>Key performance indicators</h2>"
        f"<div class='kpis'>{''.join(cards)}</div>"
        + table(("metric", "value", "unit", "kind", "valid", "description"), rows, num_cols=(1,))
        + "</section>"
    )


def _timeline(result: AuditResult) -> str:
    meta = result.log.meta
    markers = collect_markers(
        result.events, result.collisions, result.moments, int(meta.ego_id), float(meta.dt_s)
    )
    uri = timeline_png(result.steps, markers)
    legend = "".join(
        f"<span><i class='sw' style='background:{MARKER_COLORS[k]}'></i>"
        f"{esc(MARKER_LABELS[k])}</span>"
        for k in MARKER_COLORS
    )
    return (
        "<section id='timeline'><h2>Timeline of the ego</h2>"
        f"<p class='legend muted'>Vertical lines: {legend}</p>"
        f"<img class='plot' alt='timeline plots' src='{uri}'></section>"
    )


def _verdicts(result: AuditResult) -> str:
    rows = []
    for c in result.collisions:
        rows.append(
            (
                c.step,
                fmt_num(c.t_s),
                f"{c.a_id} / {c.b_id}",
                c.geometric_class or NA,
                fault_text(c.at_fault),
                first_violator(c),
                margin_text(c),
                c.basis or NA,
                c.verdict,
            )
        )
    header = (
        "step",
        "t [s]",
        "actors",
        "geometric class",
        "at fault",
        "first violator",
        "violation margins",
        "basis",
        "verdict",
    )
    return (
        f"<section id='blame'><h2>Blame verdicts ({len(rows)} collisions)</h2>"
        + table(header, rows, num_cols=(0, 1))
        + "</section>"
    )


def _consistency(result: AuditResult) -> str:
    cons = result.consistency or {}
    scalars, tables = [], []
    checks = cons.get("checks")
    if isinstance(checks, Mapping) and all(isinstance(c, Mapping) for c in checks.values()):
        rows = [
            (
                name,
                fmt_num(c.get("n_compared")),
                fmt_num(c.get("n_flagged")),
                fmt_num(c.get("flagged_steps", [])),
            )
            for name, c in checks.items()
        ]
        tables.append(
            "<h3>Checks</h3>"
            + table(("check", "compared", "flagged", "flagged steps"), rows, num_cols=(1, 2))
        )
        cons = {k: v for k, v in cons.items() if k != "checks"}
    for key, value in cons.items():
        if isinstance(value, pd.DataFrame):
            value = value.to_dict("records")
        if isinstance(value, list) and value and all(isinstance(r, Mapping) for r in value):
            cols = list(dict.fromkeys(k for r in value for k in r))
            rows = [[fmt_num(r.get(c)) for c in cols] for r in value]
            tables.append(f"<h3>{esc(key)}</h3>" + table(cols, rows))
        elif isinstance(value, Mapping):
            scalars.extend(flatten(value, str(key)))
        else:
            scalars.append((key, value))
    return (
        "<section id='consistency'><h2>Consistency: online decisions vs recomputed</h2>"
        + kv_table(scalars, ("check", "value"))
        + "".join(tables)
        + "</section>"
    )


def _events(result: AuditResult) -> str:
    ego_id = int(result.log.meta.ego_id)
    shown = [
        e
        for e in result.events
        if e.kind not in ("spawn", "despawn") and (ego_id < 0 or e.involves(ego_id))
    ]
    rows = [
        (
            e.step,
            fmt_num(e.t_s),
            e.kind,
            e.actor,
            e.other,
            fmt_num(e.x),
            fmt_num(e.y),
            e.detail,
            ", ".join(e.tags),
        )
        for e in shown[:MAX_EVENT_ROWS]
    ]
    more = (
        f"<p class='muted'>{len(shown) - MAX_EVENT_ROWS} more in events.json.</p>"
        if len(shown) > MAX_EVENT_ROWS
        else ""
    )
    return (
        "<section id='events'><h2>Events involving the ego "
        f"({len(shown)} of {len(result.events)})</h2>"
        + table(
            (
                "step",
                "t [s]",
                "kind",
                "actor",
                "other",
                "x [m]",
                "y [m]",
                "detail",
                "triggering conditions",
            ),
            rows,
            num_cols=(0, 1, 5, 6),
        )
        + more
        + "</section>"
    )


def _audit_config(result: AuditResult) -> str:
    import dataclasses

    cfg = result.config
    rows = list(dataclasses.asdict(cfg).items()) if dataclasses.is_dataclass(cfg) else []
    timings = [(f"time: {k} [s]", v) for k, v in (result.timings_s or {}).items()]
    return (
        "<section id='audit-config'><h2>Audit configuration</h2><div class='cols'>"
        f"<div>{kv_table(rows, ('option', 'value'))}</div>"
        f"<div>{kv_table(timings, ('stage', 'seconds'))}</div></div></section>"
    )


def render_html(result: AuditResult, report_versions: Mapping[str, str], report_commit: str) -> str:
    """The whole page. report_versions/report_commit: provenance of the code writing the report."""
    log = result.log
    css = resources.files("sffaudit.report").joinpath("report.css").read_text(encoding="utf-8")
    note = truncation_note(result)
    status = (
        "<span class='pill bad'>TRUNCATED</span>"
        if getattr(log, "truncated", False)
        else "<span class='pill bad'>INTERRUPTED</span>"
        if getattr(log, "interrupted", False)
        else "<span class='pill ok'>complete log</span>"
    )
    versions = ", ".join(f"{k} {v}" for k, v in sorted(report_versions.items()))
    maker = SceneMaker(result)
    body = [
        f"<header><h1>Safety audit: {esc(log.path.name)}{status}</h1>"
        f"<div class='sub'>policy {esc(log.meta.policy)} · source {esc(log.meta.source)} · "
        f"seed {esc(log.meta.seed)} · {len(result.steps)} steps audited · "
        f"SHA-256 <span class='mono'>{esc(log.sha256)}</span></div></header><main>",
        f"<div class='banner'>{esc(note)}</div>" if note else "",
        _kpis(result),
        _identity(result),
        _parameters(result),
        _timeline(result),
        _verdicts(result),
        triggers_section(result, maker),
        moments_section(result, maker),
        _consistency(result),
        _events(result),
        _audit_config(result),
        "</main>",
        f"<footer>written by sffaudit at commit {esc(report_commit)} ({esc(versions)})</footer>",
    ]
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        f"<title>Safety audit: {esc(log.path.name)}</title>"
        "<meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<style>{css}</style></head><body>" + "".join(body) + "</body></html>\n"
    )
