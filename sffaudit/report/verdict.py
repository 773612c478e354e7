"""The verdict a reviewer reads first: what happened, who was at fault, the worst moment with its
time, and whether the recorded decisions match the recomputed ones.

`verdict_sentences(result)` gives plain sentences (the drive's own vehicle ids, unescaped);
`report.html` puts them first (escaped) and `trace.md` under its title.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from sffaudit.log.findings import Collision
from sffaudit.report.actors import actor_name, relabel, vehicle_id
from sffaudit.report.fmt import fmt_num, is_missing
from sffaudit.report.html_parts import esc

if TYPE_CHECKING:
    from sffaudit.audit.result import AuditResult


def _metric(result: AuditResult, name: str) -> float | None:
    m = result.metrics.get(name)
    if m is None or not m.valid or is_missing(m.value):
        return None
    return float(m.value)


def _count(n: float | int | None, one: str, many: str | None = None) -> str:
    if n is None:
        return f"no figure for {many or one + 's'}"
    k = int(n)
    return f"{k} {one if k == 1 else (many or one + 's')}"


def _depth(c: Collision) -> float:
    return (
        float(c.penetration_m)
        if c.penetration_m is not None and math.isfinite(c.penetration_m)
        else -1.0
    )


def worst_collision(collisions: list[Collision]) -> Collision | None:
    """The collision of the deepest penetration (the first one when no depth is known)."""
    if not collisions:
        return None
    return max(collisions, key=lambda c: (_depth(c), -c.step))


def _happened(result: AuditResult) -> str:
    log, meta = result.log, result.log.meta
    n = len(result.steps)
    dur = n * float(meta.dt_s)
    trunc = " (the log is cut short)" if log.truncated else ""
    events = Counter(e.kind for e in result.events)
    triggers = _count(events.get("trigger", 0), "triggering condition")
    collisions = _count(len(result.collisions), "collision")
    if int(meta.ego_id) < 0:
        n_vehicles = int(log.states.valid.any(axis=0).sum())
        outside: set[int] = set()
        pairs = result.pairs
        if not pairs.empty and "violation_a" in pairs.columns:
            outside = set(pairs.loc[pairs["violation_a"].astype(bool), "a_id"].astype(int))
            outside |= set(pairs.loc[pairs["violation_b"].astype(bool), "b_id"].astype(int))
        return (
            f"A drive without an ego ({meta.source} log {log.path.name}): {n_vehicles} vehicles "
            f"over {n} steps ({dur:.1f} s){trunc}. The audit found {collisions}, "
            f"{_count(events.get('red_light', 0), 'red-light violation')} and {triggers}; "
            f"{_count(len(outside), 'vehicle')} left the SFF constraint at some step."
        )
    ego = actor_name(meta, log.states, int(meta.ego_id))
    arrivals = _metric(result, "arrivals")
    return (
        f"The ego ({ego}, policy {meta.policy}) was audited over {n} steps ({dur:.1f} s){trunc}: "
        f"{collisions}, {_count(arrivals, 'arrival')}, "
        f"{_count(_metric(result, 'red_light_violations'), 'red-light violation')}, "
        f"{_count(_metric(result, 'ego_constraint_violations'), 'step')} outside the SFF "
        f"constraint and {triggers}."
    )


def _fault(result: AuditResult) -> str:
    meta = result.log.meta
    cs = result.collisions
    if not cs:
        return "Nobody was at fault: there was no collision."
    blamed = sum(1 for c in cs if c.at_fault)
    none = f"; {len(cs) - blamed} without a party at fault" if blamed < len(cs) else ""
    ego_id = int(meta.ego_id)
    if ego_id >= 0:
        mine = sum(1 for c in cs if ego_id in c.at_fault)
        return f"The ego was at fault in {mine} of {len(cs)} collisions{none}."
    by = Counter(a for c in cs for a in c.at_fault)
    listed = ", ".join(
        f"{vehicle_id(meta, a)} ({k})" for a, k in sorted(by.items(), key=lambda x: (-x[1], x[0]))
    )
    return f"At fault (vehicle, collisions): {listed or 'nobody'}{none}."


def _who(result: AuditResult, actor: int) -> str:
    """'the ego' or 'car #<the drive's id>'."""
    meta = result.log.meta
    if actor == int(meta.ego_id):
        return "the ego"
    return actor_name(meta, result.log.states, actor)


def _worst_moment(result: AuditResult) -> str:
    meta = result.log.meta
    c = worst_collision(result.collisions)
    if c is not None:
        depth = f", {fmt_num(c.penetration_m)} m deep" if _depth(c) >= 0 else ""
        a, b = sorted((c.a_id, c.b_id), key=lambda x: x != int(meta.ego_id))
        return (
            f"Worst moment: t = {c.t_s:.2f} s (step {c.step}), {_who(result, a)} and "
            f"{_who(result, b)} collided{depth}; {relabel(c.verdict, meta)}"
        )
    ranked = _ranked_moment(result.moments)
    if ranked is None:
        return "Worst moment: none; no constraint violation, hard brake or positive potential."
    m, what = ranked
    t = m.get("t_s")
    t_s = float(t) if not is_missing(t) else int(m.get("step", 0)) * float(meta.dt_s)
    return f"Worst moment: t = {t_s:.2f} s (step {int(m.get('step', 0))}), {what}."


def _ranked_moment(moments: list[dict[str, Any]]) -> tuple[Mapping[str, Any], str] | None:
    """The most serious non-collision moment: the lowest constraint margin, else the hardest
    brake, else the highest potential."""

    def num(m: Mapping[str, Any], key: str) -> float:
        v = (m.get("numbers") or {}).get(key)
        return float(v) if not is_missing(v) else math.nan

    for why, key, sign, text in (
        (
            "constraint_violation",
            "ego_min_margin",
            1.0,
            "the ego left the SFF constraint (margin {} m²)",
        ),
        ("hard_brake", "ego_accel_mps2", 1.0, "the ego braked hard ({} m/s²)"),
        ("high_potential", "ego_max_rho", -1.0, "the ego's safety potential peaked (ρ = {} m²·s)"),
    ):
        cands = [m for m in moments if m.get("why") == why]
        if cands:
            best = min(
                cands, key=lambda m: sign * num(m, key) if math.isfinite(num(m, key)) else math.inf
            )
            return best, text.format(fmt_num(num(best, key)))
    return None


def _consistency(result: AuditResult) -> str:
    cons = result.consistency or {}
    compared = int(cons.get("n_compared", 0) or 0)
    flagged = int(cons.get("n_flagged", 0) or 0)
    if compared == 0:
        return "Consistency check: no recorded decisions to compare with the recomputation."
    if cons.get("trusted") and flagged == 0:
        return (
            f"Consistency check passed: the recorded decisions match the recomputed ones at all "
            f"{compared} compared steps."
        )
    return (
        f"Consistency check FLAGGED: {flagged} of {compared} compared steps differ from the "
        "recomputation; treat the recorded decision terms with care."
    )


def verdict_sentences(result: AuditResult) -> list[str]:
    """What happened; who was at fault; the worst moment with its time; the consistency result."""
    return [_happened(result), _fault(result), _worst_moment(result), _consistency(result)]


def verdict_section(result: AuditResult) -> str:
    """The verdict paragraph, the first section of `report.html`."""
    s = verdict_sentences(result)
    bad = bool(result.collisions) or "FLAGGED" in s[3]
    return (
        f"<section id='verdict' class='verdict{' bad' if bad else ''}'><h2>Verdict</h2>"
        f"<p>{esc(s[0])} {esc(s[1])}</p><p><b>{esc(s[2])}</b></p><p>{esc(s[3])}</p></section>"
    )
