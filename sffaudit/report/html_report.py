"""`report.html`: one self-contained page for a safety reviewer (inline CSS, inline PNG images,
no scripts, no external URLs).

Every string that comes from a log or the audit (file names, rationale, detail, verdicts,
parameters and their keys) is passed through `esc` (html.escape) before it reaches the page.
"""

from __future__ import annotations

import html
from collections.abc import Iterable, Mapping, Sequence
from importlib import resources
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from sffaudit.report.fmt import (
    NA,
    decision_rows,
    fault_text,
    first_violator,
    flatten,
    fmt_num,
    is_missing,
    margin_text,
    moment_time_s,
    number_rows,
    why_text,
)
from sffaudit.report.scene import BINDING_COLOR, EGO_COLOR, RoadArt, SceneRenderer, claimed_outlines
from sffaudit.report.timeline import MARKER_COLORS, MARKER_LABELS, collect_markers, timeline_png
from sffaudit.report.trace_md import truncation_note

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
# Pictures are drawn for at most this many moments, most important first.
MAX_SCENES = 16
MOMENT_PRIORITY = {"collision": 0, "constraint_violation": 1, "hard_brake": 2, "high_potential": 3}
MAX_EVENT_ROWS = 300


def esc(value: Any) -> str:
    """HTML-escaped text of any value (quotes too, so it is safe inside attributes)."""
    return html.escape(str(value), quote=True)


def _kv_table(rows: Iterable[tuple[Any, Any]], header: tuple[str, str] = ("key", "value")) -> str:
    body = "".join(
        f"<tr><td>{esc(k)}</td><td class='mono'>{esc(fmt_num(v))}</td></tr>" for k, v in rows
    )
    if not body:
        body = "<tr><td colspan='2' class='na'>none recorded</td></tr>"
    return (
        f"<table><thead><tr><th>{esc(header[0])}</th><th>{esc(header[1])}</th></tr></thead>"
        f"<tbody>{body}</tbody></table>"
    )


def _table(
    header: Sequence[str], rows: Iterable[Sequence[Any]], num_cols: Iterable[int] = ()
) -> str:
    nums = set(num_cols)
    head = "".join(f"<th>{esc(h)}</th>" for h in header)
    body = []
    for row in rows:
        cells = []
        for j, v in enumerate(row):
            text = esc(v)
            cls = "num" if j in nums else ""
            if text == NA:
                cls += " na"
            cells.append(f"<td class='{cls.strip()}'>{text}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    if not body:
        body.append(f"<tr><td colspan='{len(header)}' class='na'>none</td></tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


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
        f"<div>{_kv_table(rows, ('field', 'value'))}</div>"
        f"<div>{_kv_table(versions, ('package (recording)', 'version'))}</div>"
        "</div></section>"
    )


def _parameters(result: AuditResult) -> str:
    meta = result.log.meta
    scenario = flatten(dict(meta.scenario or {}))
    policy = [("policy", meta.policy), *flatten(dict(meta.policy_params or {}), "param")]
    return (
        "<section id='parameters'><h2>Scenario and policy</h2><div class='cols'>"
        f"<div><h3>Scenario</h3>{_kv_table(scenario, ('parameter', 'value'))}</div>"
        f"<div><h3>Policy</h3>{_kv_table(policy, ('parameter', 'value'))}</div>"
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
        + _table(("metric", "value", "unit", "kind", "valid", "description"), rows, num_cols=(1,))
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
    dt_s = float(result.log.meta.dt_s)
    rows = []
    for c in result.collisions:
        step = int(c.get("step", 0))
        rows.append(
            (
                step,
                fmt_num(c.get("t_s", step * dt_s)),
                f"{c.get('a_id', '?')} / {c.get('b_id', '?')}",
                c.get("geometric_class", NA),
                fault_text(c.get("at_fault")),
                first_violator(c),
                margin_text(c),
                c.get("basis", NA),
                c.get("verdict", ""),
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
        + _table(header, rows, num_cols=(0, 1))
        + "</section>"
    )


def _state_row(states: Any, step: int) -> int:
    """Row of `step` in a StateSeries, or -1."""
    i = int(np.searchsorted(states.steps, step))
    return i if i < states.n_steps and int(states.steps[i]) == step else -1


def _other_actor(result: AuditResult, moment: Mapping[str, Any], ego_id: int) -> int:
    """The actor a moment is about: the other party of a collision at that step, else the
    decision's binding actor, else the actor of the highest potential, else the TTC actor."""
    step = int(moment.get("step", -1))
    if moment.get("why") == "collision":
        for c in result.collisions:
            if int(c.get("step", -2)) == step and ego_id in (c.get("a_id"), c.get("b_id")):
                return int(c["b_id"] if c["a_id"] == ego_id else c["a_id"])
    decision = moment.get("decision") or {}
    numbers = moment.get("numbers") or {}
    for value in (
        decision.get("binding_actor") if isinstance(decision, Mapping) else None,
        numbers.get("ego_rho_actor"),
        numbers.get("ttc_actor"),
        numbers.get("rss_actor"),
    ):
        if not is_missing(value) and int(value) >= 0 and int(value) != ego_id:
            return int(value)
    return -1


def _scenes(result: AuditResult) -> dict[int, tuple[str, bool]]:
    """Moment index -> (PNG data URI, claimed sets drawn) for the most important moments."""
    log = result.log
    states, ego_id = log.states, int(log.meta.ego_id)
    order = sorted(
        range(len(result.moments)),
        key=lambda i: (MOMENT_PRIORITY.get(str(result.moments[i].get("why")), 9), i),
    )[:MAX_SCENES]
    if not order or states.n_steps == 0:
        return {}
    renderer = SceneRenderer(RoadArt.from_road_map(log.road_map))
    try:  # resample the lanes once for every claimed-set computation below
        from sffaudit.sff import build_lane_table

        lanes: Any = build_lane_table(log.road_map)
    except ImportError:
        lanes = log.road_map
    procedure = getattr(result.config, "sff_procedure", "brake-along-lane")
    out: dict[int, tuple[str, bool]] = {}
    for i in order:
        moment = result.moments[i]
        k = _state_row(states, int(moment.get("step", -1)))
        if k < 0:
            continue
        snap = states.at(k)
        ego_row = snap.index_of(ego_id) if ego_id >= 0 else -1
        other = _other_actor(result, moment, ego_id)
        other_row = snap.index_of(other) if other >= 0 else -1
        rows = [r for r in (ego_row, other_row) if r >= 0]
        claims = (
            claimed_outlines(snap, rows, lanes, log.meta, procedure, float(states.t_s[k]))
            if rows
            else None
        )
        title = f"step {int(states.steps[k])}  t = {float(states.t_s[k]):.2f} s"
        out[i] = (renderer.render(snap, ego_row, other_row, title, claims), claims is not None)
    return out


def _moments(result: AuditResult) -> str:
    dt_s = float(result.log.meta.dt_s)
    scenes = _scenes(result)
    ego_id = int(result.log.meta.ego_id)
    procedure = getattr(result.config, "sff_procedure", "brake-along-lane")
    parts = []
    for i, moment in enumerate(result.moments):
        why = why_text(moment)
        tag = why if why in MOMENT_PRIORITY else "other"
        step = int(moment.get("step", 0))
        other = _other_actor(result, moment, ego_id)
        decision = decision_rows(moment.get("decision"))
        numbers = number_rows(moment.get("numbers"))
        rationale = moment.get("rationale") or ""
        detail = moment.get("detail") or ""
        if i in scenes:
            uri, with_claims = scenes[i]
            caption = (
                f"<span style='color:{EGO_COLOR}'>■</span> ego "
                f"<span style='color:{BINDING_COLOR}'>■</span> "
                f"actor {esc(other) if other >= 0 else NA}"
                + (
                    f"; shaded: claimed sets of the {esc(procedure)} procedure (union over time)"
                    if with_claims
                    else "; footprints only (sffaudit.sff not installed)"
                )
            )
            picture = (
                f"<div><img alt='scene at step {step}' src='{uri}'>"
                f"<div class='muted'>{caption}</div></div>"
            )
        else:
            picture = (
                "<div class='muted'>no picture (only the most important moments are drawn)</div>"
            )
        parts.append(
            "<div class='moment'>" + picture + "<div>"
            f"<h3><span class='tag {esc(tag)}'>{esc(why)}</span> step {step}, "
            f"t = {moment_time_s(moment, dt_s):.2f} s</h3>"
            + (f"<div>{esc(detail)}</div>" if detail else "")
            + "<div class='rationale'><b>rationale:</b> "
            + (esc(rationale) if rationale else "none recorded")
            + "</div>"
            + "<div class='cols'>"
            + f"<div>{_kv_table(decision, ('decision', 'value'))}</div>"
            + f"<div>{_kv_table(numbers, ('recomputed', 'value'))}</div>"
            + "</div></div></div>"
        )
    if not parts:
        parts.append(
            "<p class='muted'>No collision, constraint violation, hard brake or positive "
            "potential.</p>"
        )
    return (
        "<section id='trace'><h2>Decision trace: the moments that matter "
        f"({len(result.moments)})</h2>" + "".join(parts) + "</section>"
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
            + _table(("check", "compared", "flagged", "flagged steps"), rows, num_cols=(1, 2))
        )
        cons = {k: v for k, v in cons.items() if k != "checks"}
    for key, value in cons.items():
        if isinstance(value, pd.DataFrame):
            value = value.to_dict("records")
        if isinstance(value, list) and value and all(isinstance(r, Mapping) for r in value):
            cols = list(dict.fromkeys(k for r in value for k in r))
            rows = [[fmt_num(r.get(c)) for c in cols] for r in value]
            tables.append(f"<h3>{esc(key)}</h3>" + _table(cols, rows))
        elif isinstance(value, Mapping):
            scalars.extend(flatten(value, str(key)))
        else:
            scalars.append((key, value))
    return (
        "<section id='consistency'><h2>Consistency: online decisions vs recomputed</h2>"
        + _kv_table(scalars, ("check", "value"))
        + "".join(tables)
        + "</section>"
    )


def _events(result: AuditResult) -> str:
    ego_id = int(result.log.meta.ego_id)
    shown = [
        e
        for e in result.events
        if str(e.get("kind")) not in ("spawn", "despawn")
        and (ego_id < 0 or ego_id in (e.get("actor"), e.get("other")))
    ]
    rows = [
        (
            e.get("step"),
            fmt_num(e.get("t_s")),
            e.get("kind"),
            e.get("actor"),
            e.get("other"),
            fmt_num(e.get("x")),
            fmt_num(e.get("y")),
            e.get("detail", ""),
            ", ".join(map(str, e.get("tags") or [])),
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
        + _table(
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
        f"<div>{_kv_table(rows, ('option', 'value'))}</div>"
        f"<div>{_kv_table(timings, ('stage', 'seconds'))}</div></div></section>"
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
        _moments(result),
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
