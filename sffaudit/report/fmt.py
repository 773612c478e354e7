"""Formatting helpers shared by the Markdown and HTML writers: numbers, nested parameters,
moments read defensively (their dicts may lack keys) and collision verdicts."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from sffaudit.log.findings import Collision

NA = "n/a"
MAX_LIST_ITEMS = 10  # a list value shows at most this many items

# Decision fields of a moment, in display order, with labels and units.
DECISION_FIELDS: tuple[tuple[str, str, str], ...] = (
    ("policy", "policy", ""),
    ("nominal_accel_mps2", "nominal accel", "m/s²"),
    ("accel_mps2", "chosen accel", "m/s²"),
    ("nominal_steer_rad", "nominal steer", "rad"),
    ("steer_rad", "chosen steer", "rad"),
    ("binding_actor", "binding actor", ""),
)


def is_missing(value: Any) -> bool:
    """True for None and non-finite floats."""
    if value is None:
        return True
    if isinstance(value, (float, np.floating)):
        return not math.isfinite(float(value))
    return False


def fmt_num(value: Any, digits: int = 3) -> str:
    """A number in `digits` significant digits (integers exact); `n/a` for None/NaN/inf."""
    if is_missing(value):
        return NA
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        f = float(value)
        if f == int(f) and abs(f) < 1e12:
            return str(int(f))
        return f"{f:.{digits}g}" if abs(f) < 1e-3 or abs(f) >= 1e5 else f"{f:.{digits}f}"
    if isinstance(value, (list, tuple, np.ndarray)):
        items = list(value)
        if not items:
            return "none"
        head = ", ".join(fmt_num(v, digits) for v in items[:MAX_LIST_ITEMS])
        return head + (f", … ({len(items)} in all)" if len(items) > MAX_LIST_ITEMS else "")
    return str(value)


def flatten(params: Any, prefix: str = "") -> list[tuple[str, Any]]:
    """Nested mappings -> sorted (dotted.key, leaf value) rows; lists of scalars stay leaves."""
    if not isinstance(params, Mapping):
        return [(prefix or "value", params)]
    rows: list[tuple[str, Any]] = []
    for key in sorted(params, key=str):
        name = f"{prefix}.{key}" if prefix else str(key)
        value = params[key]
        if isinstance(value, Mapping) and value:
            rows.extend(flatten(value, name))
        else:
            rows.append((name, value))
    return rows


def why_text(moment: Mapping[str, Any]) -> str:
    """The moment's reason(s) as one string."""
    why = moment.get("why", "")
    if isinstance(why, (list, tuple, set)):
        return ", ".join(str(w) for w in why)
    return str(why)


def moment_time_s(moment: Mapping[str, Any], dt_s: float) -> float:
    """The moment's time [s]: its own `t_s`, else step * dt_s."""
    t = moment.get("t_s")
    if is_missing(t):
        return float(moment.get("step", 0)) * dt_s
    return float(t)


def decision_rows(decision: Any) -> list[tuple[str, str]]:
    """(label, formatted value) rows of a moment's decision: known fields first, then extras."""
    if decision is None:
        return []
    if not isinstance(decision, Mapping):
        return [("decision", str(decision))]
    rows: list[tuple[str, str]] = []
    known = set()
    for key, label, unit in DECISION_FIELDS:
        if key in decision:
            known.add(key)
            v = fmt_num(decision[key])
            rows.append((label, f"{v} {unit}".strip() if v != NA else v))
    for key in decision:
        if key not in known and key != "rationale":
            rows.append((str(key), fmt_num(decision[key])))
    return rows


def number_rows(numbers: Any) -> list[tuple[str, str]]:
    """(readable name with unit, formatted value) rows of a moment's recomputed numbers
    (`labels.metric_label` of the column's unit), nested dicts dotted."""
    from sffaudit.report.labels import metric_label
    from sffaudit.report.parquet import unit_of

    if numbers is None:
        return []
    return (
        [(metric_label(k, unit_of(k)), fmt_num(v)) for k, v in flatten(numbers)]
        if isinstance(numbers, Mapping)
        else [("numbers", str(numbers))]
    )


def fault_text(at_fault: Any, name: Callable[[int], str] = str) -> str:
    """The at-fault actor list of a verdict as text ('none' when empty); `name` writes an
    actor id (the drive's own id, `actors.vehicle_id`)."""
    if at_fault is None:
        return "none"
    if isinstance(at_fault, (list, tuple, set, np.ndarray)):
        ids = [name(int(a)) if isinstance(a, (int, np.integer)) else str(a) for a in at_fault]
        return ", ".join(ids) if ids else "none"
    return str(at_fault)


def first_violator(collision: Collision, name: Callable[[int], str] = str) -> str:
    """Who left the SFF constraint first, from the verdict's `violation_a`/`violation_b`;
    'none' if nobody did."""
    va, vb = collision.violation_a, collision.violation_b
    fa = va.first_step if va is not None else None
    fb = vb.first_step if vb is not None else None
    a, b = name(collision.a_id), name(collision.b_id)
    if fa is None and fb is None:
        return "none"
    if fb is None or (fa is not None and fa < fb):
        return f"{a} (step {fa})"
    if fa is None or fb < fa:
        return f"{b} (step {fb})"
    return f"{a} and {b} (step {fa})"


def margin_text(collision: Collision, name: Callable[[int], str] = str) -> str:
    """Violation margins of a verdict: the min margin of each side over the blame window."""
    parts = [
        f"{name(actor)}: min {fmt_num(v.min_margin)} over {fmt_num(v.steps)} steps"
        for actor, v in (
            (collision.a_id, collision.violation_a),
            (collision.b_id, collision.violation_b),
        )
        if v is not None
    ]
    return "; ".join(parts) if parts else NA


def avoid_text(collision: Collision, name: Callable[[int], str] = str) -> str:
    """Avoidability of a verdict (`Collision.avoidability`), per vehicle: the last step from
    which its safety procedure / full braking in its lane still avoids the contact, with the
    margin kept [m], and whether it could when the other left the SFF constraint."""
    parts = []
    for actor in (collision.a_id, collision.b_id):
        got = [collision.avoid(actor, r) for r in ("procedure", "brake")]
        if any(a is None for a in got):
            continue
        bits = []
        for label, a in zip(("procedure", "brake"), got, strict=True):
            if a.last_step is None:
                bits.append(f"{label} never (from step {a.first_step})")
            else:
                bits.append(f"{label} until step {a.last_step} ({fmt_num(a.margin_m)} m)")
            if a.open_steps:
                bits[-1] += f" [{a.open_steps} starts undecided: still moving at the end]"
        flags = [a.at_other_violation for a in got if a.at_other_violation is not None]
        if flags:
            bits.append("avoidable at the other's violation: " + ("yes" if any(flags) else "no"))
        parts.append(f"{name(actor)}: " + ", ".join(bits))
    return "; ".join(parts) if parts else NA
