"""`report.html`: one self-contained page for a safety reviewer (inline CSS, inline PNG images,
no scripts, no external URLs).

It reads top-down: the verdict (what happened, who was at fault, the worst moment, the
consistency result), the key figures, the ego's timeline (the fleet summary for a drive without
an ego), the collisions with their blame verdicts, the triggering conditions, the explained
moments, the events, the consistency details and every metric; the configuration (run identity,
scenario, policy, audit options) comes last. Vehicles carry the drive's own ids
(`actors.vehicle_id`), metrics readable names with units (`labels.metric_label`).

Every string that comes from a log or the audit (file names, rationale, detail, verdicts,
parameters and their keys) is passed through `esc` (html.escape) before it reaches the page.
"""

from __future__ import annotations

from collections.abc import Mapping
from importlib import resources
from typing import TYPE_CHECKING, Any

import pandas as pd

from sffaudit.report.actors import relabel, vehicle_id
from sffaudit.report.fmt import NA, flatten, fmt_num, is_missing
from sffaudit.report.html_collisions import collisions_section
from sffaudit.report.html_config import configuration_sections
from sffaudit.report.html_moments import SceneMaker, moments_section
from sffaudit.report.html_parts import esc, kv_table, table
from sffaudit.report.labels import metric_label, unit_text
from sffaudit.report.timeline import MARKER_COLORS, MARKER_LABELS, collect_markers, timeline_png
from sffaudit.report.trace_md import truncation_note
from sffaudit.report.traffic import fleet_png
from sffaudit.report.triggers import triggers_section
from sffaudit.report.verdict import verdict_section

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
def _metric_value(m: Any) -> tuple[str, bool]:
    valid = bool(getattr(m, "valid", False)) and not is_missing(getattr(m, "value", None))
    return (fmt_num(m.value) if valid else NA), valid


def _cards(result: AuditResult) -> str:
    """The headline metrics as cards, under readable names with units (without an ego only
    those defined for the drive: the ego's figures are all n/a there)."""
    cards = []
    no_ego = int(result.log.meta.ego_id) < 0
    n_na = 0
    for name in HEADLINE_METRICS:
        m = result.metrics.get(name)
        if m is None:
            continue
        text, valid = _metric_value(m)
        if not valid and no_ego:
            continue
        n_na += not valid
        alert = valid and name in ALERT_METRICS and float(m.value) > 0
        label = metric_label(name, m.unit)
        cards.append(
            f"<div class='kpi{' alert' if alert else ''}' title='{esc(m.description)}'>"
            f"<div class='n'>{esc(label)}</div>"
            f"<div><span class='v{'' if valid else ' na'}'>{esc(text)}</span></div></div>"
        )
    return (
        "<section id='kpis'><h2>Key figures</h2>"
        f"<div class='kpis'>{''.join(cards)}</div>"
        + (
            "<p class='muted'>n/a: not defined for this log. Every metric with its description "
            "is listed under All metrics.</p>"
            if n_na
            else ""
        )
        + "</section>"
    )


def _metrics_table(result: AuditResult) -> str:
    """Every metric: readable name, value, unit, kind, validity, description, registry name."""
    rows = []
    for name, m in result.metrics.items():
        text, valid = _metric_value(m)
        rows.append(
            (
                metric_label(name, m.unit),
                text,
                unit_text(m.unit),
                m.kind,
                "yes" if valid else "no",
                m.description,
                name,
            )
        )
    return (
        "<section id='metrics'><h2>All metrics</h2>"
        + table(
            ("metric", "value", "unit", "kind", "valid", "description", "name in summary.json"),
            rows,
            num_cols=(1,),
        )
        + "</section>"
    )


def _timeline(result: AuditResult) -> str:
    meta = result.log.meta
    if int(meta.ego_id) < 0:
        return (
            "<section id='fleet'><h2>Fleet summary (a drive without an ego)</h2>"
            "<p class='legend muted'>All vehicles over time; vertical red lines: collisions."
            f"</p><img class='plot' alt='fleet summary plots' src='{fleet_png(result)}'>"
            "</section>"
        )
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
    meta = result.log.meta
    ego_id = int(meta.ego_id)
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
            vehicle_id(meta, e.actor) or NA,
            vehicle_id(meta, e.other) or NA,
            fmt_num(e.x),
            fmt_num(e.y),
            relabel(e.detail, meta),
            ", ".join(e.tags),
        )
        for e in shown[:MAX_EVENT_ROWS]
    ]
    more = (
        f"<p class='muted'>{len(shown) - MAX_EVENT_ROWS} more in events.json.</p>"
        if len(shown) > MAX_EVENT_ROWS
        else ""
    )
    title = "Events involving the ego" if ego_id >= 0 else "Events"
    return (
        f"<section id='events'><h2>{title} "
        f"({len(shown)} of {len(result.events)}, without spawns and despawns)</h2>"
        + table(
            (
                "step",
                "t [s]",
                "kind",
                "vehicle",
                "other vehicle",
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
        verdict_section(result),
        _cards(result),
        _timeline(result),
        collisions_section(result, maker),
        triggers_section(result, maker),
        moments_section(result, maker),
        _events(result),
        _consistency(result),
        _metrics_table(result),
        configuration_sections(result),
        "</main>",
        f"<footer>written by sffaudit at commit {esc(report_commit)} ({esc(versions)})</footer>",
    ]
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        f"<title>Safety audit: {esc(log.path.name)}</title>"
        "<meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<style>{css}</style></head><body>" + "".join(body) + "</body></html>\n"
    )
