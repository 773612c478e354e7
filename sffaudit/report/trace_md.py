"""`trace.md`: the explainable decision trace — the moments that matter and the blame verdicts.

Every string that comes from a log (rationale, detail, verdict, parameters) goes through
`md_escape`, so a log cannot inject Markdown structure or raw HTML into the trace.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from functools import partial
from typing import TYPE_CHECKING, Any

from sffaudit.log import RunMeta
from sffaudit.log.findings import Collision
from sffaudit.report.actors import relabel, vehicle_id, with_vehicle_ids
from sffaudit.report.fmt import (
    avoid_text,
    decision_rows,
    fault_text,
    first_violator,
    fmt_num,
    margin_text,
    moment_time_s,
    number_rows,
    why_text,
)
from sffaudit.report.triggers import ego_triggers, trigger_rows
from sffaudit.report.verdict import verdict_sentences

if TYPE_CHECKING:
    from sffaudit.audit.result import AuditResult

# CommonMark lets any ASCII punctuation be backslash-escaped; these are the ones that can start
# structure (emphasis, links, code, tables, HTML) anywhere inside a line.
_MD_SPECIAL = set("\\`*_{}[]()<>#|!~&")


def md_escape(text: Any) -> str:
    """`text` as inert Markdown inline text: specials backslash-escaped, line breaks -> spaces."""
    s = " ".join(str(text).splitlines())
    return "".join("\\" + ch if ch in _MD_SPECIAL else ch for ch in s)


def _table(header: Iterable[str], rows: Iterable[Iterable[str]]) -> list[str]:
    header = list(header)
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out.extend("| " + " | ".join(row) + " |" for row in rows)
    return out


def truncation_note(result: AuditResult) -> str:
    """One sentence about an incomplete log, or '' when the log is complete."""
    log = result.log
    planned = int(getattr(log.meta, "steps_planned", 0) or 0)
    recovered = int(getattr(log, "recovered_steps", len(result.steps)))
    if getattr(log, "truncated", False):
        return (
            f"TRUNCATED LOG: audited up to the recovered step {recovered} of {planned} planned; "
            "the file was cut short and later steps are missing."
        )
    if getattr(log, "interrupted", False):
        end = getattr(log, "end", None) or {}
        reason = end.get("reason", "") if isinstance(end, Mapping) else ""
        return (
            f"INTERRUPTED RUN: the recording stopped after {recovered} of {planned} planned steps"
            + (f" ({reason})." if reason else ".")
        )
    return ""


def moment_lines(
    index: int, moment: Mapping[str, Any], dt_s: float, meta: RunMeta | None = None
) -> list[str]:
    """Markdown lines of one explained moment (actors by the drive's own ids when `meta`)."""
    step = int(moment.get("step", 0))
    t_s = moment_time_s(moment, dt_s)
    lines = [f"### {index}. step {step} (t = {t_s:.2f} s): {md_escape(why_text(moment))}", ""]
    if meta is not None:
        moment = {
            **moment,
            "decision": with_vehicle_ids(moment.get("decision"), meta),
            "numbers": with_vehicle_ids(moment.get("numbers"), meta),
            "detail": relabel(str(moment.get("detail") or ""), meta),
        }
    decision = moment.get("decision")
    drows = decision_rows(decision)
    if drows:
        lines.append(
            "- **decision:** " + "; ".join(f"{md_escape(k)} {md_escape(v)}" for k, v in drows)
        )
    rationale = moment.get("rationale")
    if rationale is None and isinstance(decision, Mapping):
        rationale = decision.get("rationale")
    lines.append(f"- **rationale:** {md_escape(rationale) if rationale else 'none recorded'}")
    if moment.get("detail"):
        lines.append(f"- **detail:** {md_escape(moment['detail'])}")
    nrows = number_rows(moment.get("numbers"))
    if nrows:
        lines += [
            "",
            *_table(("recomputed", "value"), ((md_escape(k), md_escape(v)) for k, v in nrows)),
        ]
    lines.append("")
    return lines


def verdict_rows(collisions: Iterable[Collision], meta: RunMeta) -> list[list[str]]:
    """One row per collision verdict: step, t, pair, class, at fault, first violator, margins,
    avoidability (`fmt.avoid_text`), verdict text, vehicles by the drive's own ids — all escaped."""
    name = partial(vehicle_id, meta)
    return [
        [
            str(c.step),
            fmt_num(c.t_s),
            md_escape(f"{name(c.a_id)} / {name(c.b_id)}"),
            md_escape(c.geometric_class or "n/a"),
            md_escape(fault_text(c.at_fault, name)),
            md_escape(first_violator(c, name)),
            md_escape(margin_text(c, name)),
            md_escape(avoid_text(c, name)),
            md_escape(relabel(c.verdict, meta)),
        ]
        for c in collisions
    ]


def render_trace(result: AuditResult) -> str:
    """The whole `trace.md` text."""
    log = result.log
    meta = log.meta
    dt_s = float(meta.dt_s)
    lines = [
        f"# Decision trace: {md_escape(log.path.name)}",
        "",
        f"- SHA-256: `{md_escape(log.sha256)}`",
        f"- policy: {md_escape(meta.policy)}; source: {md_escape(meta.source)}; seed: {meta.seed}",
        f"- steps audited: {len(result.steps)} of {meta.steps_planned} planned, dt {dt_s:g} s",
    ]
    note = truncation_note(result)
    if note:
        lines += ["", f"> **{md_escape(note)}**"]
    lines += ["", "## Verdict", ""]
    lines += [f"{md_escape(sentence)}\n" for sentence in verdict_sentences(result)]
    lines += [f"## Moments that matter ({len(result.moments)})", ""]
    if not result.moments:
        lines += ["No collision, constraint violation, hard brake or positive potential.", ""]
    for i, moment in enumerate(result.moments, start=1):
        lines += moment_lines(i, moment, dt_s, meta)
    triggers = ego_triggers(result)
    lines += [f"## Triggering conditions ({len(triggers)})", ""]
    if triggers:
        header = ("step", "t [s]", "condition", "actor", "detail")
        rows = ([md_escape(c) for c in row] for row in trigger_rows(result, triggers))
        lines += [*_table(header, rows), ""]
    else:
        lines += ["No triggering condition was found.", ""]
    lines += [f"## Blame verdicts ({len(result.collisions)} collisions)", ""]
    if result.collisions:
        header = (
            "step",
            "t [s]",
            "actors",
            "class",
            "at fault",
            "first violator",
            "margins",
            "avoidable until",
            "verdict",
        )
        lines += _table(header, verdict_rows(result.collisions, meta))
    else:
        lines.append("No collisions.")
    lines.append("")
    return "\n".join(lines)
