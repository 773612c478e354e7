"""Collision blame: a traffic rule broken by one of the two, else who left the SFF constraint
first before contact, beside the nuPlan-style geometric class.

The verdict for a collision between A and B at step k_c:
1. Traffic rules, when exactly one of the two broke one (a law-abiding driver may rely on the
   others keeping them, so the SFF claims of the one with priority do not count against it):
   a red light run in the window [k_c - W, k_c] (basis "red_light"), then the junction's right
   of way when the log carries one (`right_of_way`: the actor whose link had to yield and was
   still moving at contact, e.g. a left turn on a permissive green against oncoming traffic;
   basis "right_of_way").
2. SFF: each actor's constraint margins against the other over the window (pair rows with
   rho > 0; rho = 0 means zero force and a satisfied constraint). The actor that violated first
   (margin < -tol) is at fault ("sff"); if both started violating within `tie_s` of each other
   geometry decides ("sff+geometry"); if neither did, geometry alone ("geometry").
3. Geometry (nuPlan's taxonomy), from A's point of view: stopped_ego (A at standstill: not at
   fault), stopped_track (B at standstill: A at fault), active_front (A's front hit B), active_rear
   (B hit A from behind: not at fault), active_lateral (side contact: the actor moving towards the
   other laterally is at fault).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import pandas as pd

from sffaudit.audit.right_of_way import RightOfWay
from sffaudit.log.findings import AuditEvent, Collision, Violation
from sffaudit.log.types import StateSeries

STOPPED_MPS = 0.1


def geometric_class(series: StateSeries, row: int, col_a: int, col_b: int) -> str:
    """nuPlan-style class of a contact at `row` from actor A's point of view."""
    va, vb = series.speed[row, col_a], series.speed[row, col_b]
    if va < STOPPED_MPS:
        return "stopped_ego"
    if vb < STOPPED_MPS:
        return "stopped_track"
    x_rel, lengthwise = _lengthwise(series, row, col_a, col_b)
    if lengthwise:
        return "active_front" if x_rel > 0 else "active_rear"
    return "active_lateral"


def _lengthwise(series: StateSeries, row: int, col: int, other: int) -> tuple[float, bool]:
    """`other`'s offset [m] along `col`'s heading at `row`, and whether it lies more ahead or
    behind than beside (relative to the two boxes' summed half lengths and half widths)."""
    c, s = np.cos(series.yaw[row, col]), np.sin(series.yaw[row, col])
    dx = series.x[row, other] - series.x[row, col]
    dy = series.y[row, other] - series.y[row, col]
    x_rel, y_rel = c * dx + s * dy, -s * dx + c * dy
    half_l = 0.5 * (series.length[row, col] + series.length[row, other])
    half_w = 0.5 * (series.width[row, col] + series.width[row, other])
    return float(x_rel), bool(abs(x_rel) / half_l >= abs(y_rel) / half_w)


def _struck_from_behind(series: StateSeries, row: int, col: int, other: int) -> bool:
    """Is `other` behind actor `col` at `row` (in `col`'s frame, more behind than beside) and
    heading the same way (within 45 degrees): a rear-end of `col`?"""
    x_rel, lengthwise = _lengthwise(series, row, col, other)
    behind = x_rel < 0 and lengthwise
    d_yaw = np.angle(np.exp(1j * (series.yaw[row, other] - series.yaw[row, col])))
    return bool(behind and abs(d_yaw) <= np.pi / 4)


def _geometric_fault(series: StateSeries, row: int, col_a: int, col_b: int, cls: str) -> list[int]:
    """Column(s) at fault by geometry alone."""
    if cls == "stopped_ego":
        return [] if series.speed[row, col_b] < STOPPED_MPS else [col_b]
    if cls == "stopped_track":
        return [col_a]
    if cls == "active_front":
        # A's front hit B; if B's front also points at A (head-on), both share it.
        back = geometric_class(series, row, col_b, col_a)
        return [col_a, col_b] if back == "active_front" else [col_a]
    if cls == "active_rear":
        return [col_b]
    # Lateral: the one whose velocity points more towards the other is at fault.
    dx = series.x[row, col_b] - series.x[row, col_a]
    dy = series.y[row, col_b] - series.y[row, col_a]
    n = np.hypot(dx, dy) or 1.0
    toward_a = (
        series.speed[row, col_a]
        * (np.cos(series.yaw[row, col_a]) * dx + np.sin(series.yaw[row, col_a]) * dy)
        / n
    )
    toward_b = (
        -series.speed[row, col_b]
        * (np.cos(series.yaw[row, col_b]) * dx + np.sin(series.yaw[row, col_b]) * dy)
        / n
    )
    return [col_a] if toward_a >= toward_b else [col_b]


class _PairRows:
    """The pair-step table grouped once by ordered pair: row numbers of each (a_id, b_id),
    ascending by step, and the columns blame reads as numpy arrays (one pass over the table;
    each lookup then costs the pair's own rows, not the whole table's: a pile-up of 51 actors
    has 1,275 colliding pairs)."""

    def __init__(self, pairs: pd.DataFrame) -> None:
        self.empty = pairs.empty
        self.rows: dict[tuple[int, int], np.ndarray] = {}
        self.cols: dict[str, np.ndarray] = {}
        if self.empty:
            return
        for name in ("step", "margin_a", "margin_b", "violation_a", "violation_b"):
            if name in pairs:
                self.cols[name] = pairs[name].to_numpy()
        a, b = pairs["a_id"].to_numpy(), pairs["b_id"].to_numpy()
        order = np.lexsort((self.cols["step"], b, a))
        a, b = a[order], b[order]
        first = np.flatnonzero(np.concatenate(([True], (a[1:] != a[:-1]) | (b[1:] != b[:-1]))))
        stops = np.append(first[1:], order.shape[0])
        for i, j in zip(first.tolist(), stops.tolist(), strict=True):
            self.rows[(int(a[i]), int(b[i]))] = order[i:j]


def _first_violation(
    table: _PairRows, actor: int, other: int, lo: int, hi: int, tol: float
) -> Violation:
    """First step in [lo, hi] where `actor` violated its constraint against `other` (the
    `violation_a` / `violation_b` columns of `sff_replay.mark_violations`; without them, a
    margin below -tol); min_margin over the window's steps."""
    if table.empty:
        return Violation(first_step=None, min_margin=0.0, steps=0)
    steps, margins, bads = [], [], []
    for key, side in (((actor, other), "a"), ((other, actor), "b")):
        rows = table.rows.get(key)
        if rows is None:
            continue
        step = table.cols["step"][rows]
        rows = rows[(step >= lo) & (step <= hi)]
        m = table.cols[f"margin_{side}"][rows].astype(np.float64)
        flag = table.cols.get(f"violation_{side}")
        steps.append(table.cols["step"][rows])
        margins.append(m)
        bads.append(flag[rows].astype(bool) if flag is not None else m < -tol)
    step = np.concatenate(steps) if steps else np.zeros(0, dtype=np.int64)
    m = np.concatenate(margins) if margins else np.zeros(0)
    bad = np.concatenate(bads) if bads else np.zeros(0, dtype=bool)
    if not bad.any():
        return Violation(first_step=None, min_margin=float(m.min()) if m.size else 0.0, steps=0)
    return Violation(
        first_step=int(step[bad].min()), min_margin=float(m[bad].min()), steps=int(bad.sum())
    )


def blame(
    series: StateSeries,
    collisions: Sequence[Collision],
    pairs: pd.DataFrame,
    events: Sequence[AuditEvent],
    *,
    dt_s: float,
    window_s: float = 3.0,
    tie_s: float = 0.25,
    tol: float = 1e-6,
    right_of_way: RightOfWay | None = None,
) -> list[Collision]:
    """Each collision with its blame verdict filled in (from step, row, a_id, b_id)."""
    window = int(round(window_s / dt_s))
    tie = int(round(tie_s / dt_s))
    table = _PairRows(pairs)
    red_steps = np.array([e.step for e in events if e.kind == "red_light"], dtype=np.int64)
    red_actors = np.array([e.actor for e in events if e.kind == "red_light"], dtype=np.int64)
    out = []
    for c in collisions:
        a_id, b_id, step, row = c.a_id, c.b_id, c.step, c.row
        ca, cb = series.column(a_id), series.column(b_id)
        cls = geometric_class(series, row, ca, cb)
        va = _first_violation(table, a_id, b_id, step - window, step, tol)
        vb = _first_violation(table, b_id, a_id, step - window, step, tol)
        in_window = (red_steps >= step - window) & (red_steps <= step)
        red = {int(x) for x in red_actors[in_window]}
        at_fault, basis, why = _rules(series, row, ca, cb, red, right_of_way, window)
        fa, fb = va.first_step, vb.first_step
        if basis:
            pass
        elif fa is not None or fb is not None:
            if fb is None or (fa is not None and fa < fb - tie):
                at_fault, basis = [a_id], "sff"
            elif fa is None or fb < fa - tie:
                at_fault, basis = [b_id], "sff"
            else:  # both left the constraint at about the same time
                at_fault = [int(series.ids[x]) for x in _geometric_fault(series, row, ca, cb, cls)]
                basis = "sff+geometry"
        else:
            at_fault = [int(series.ids[x]) for x in _geometric_fault(series, row, ca, cb, cls)]
            basis = "geometry"
        verdict = _verdict_text(a_id, b_id, cls, va, vb, at_fault, basis, red)
        if why:
            verdict = verdict[:-1] + f"; right of way: {why}."
        out.append(
            dataclasses.replace(
                c,
                geometric_class=cls,
                violation_a=va,
                violation_b=vb,
                red_light_runners=tuple(sorted(red & {a_id, b_id})),
                at_fault=tuple(at_fault),
                basis=basis,
                verdict=verdict,
            )
        )
    return out


def _rules(
    series: StateSeries,
    row: int,
    ca: int,
    cb: int,
    red: set[int],
    right_of_way: RightOfWay | None,
    window: int,
) -> tuple[list[int], str, str]:
    """The one of the two that broke a traffic rule: (actor ids at fault, basis, why); basis
    "" when no rule decides."""
    a_id, b_id = int(series.ids[ca]), int(series.ids[cb])
    runners = [x for x in (a_id, b_id) if x in red]
    if len(runners) == 1:
        runner, other = (ca, cb) if runners[0] == a_id else (cb, ca)
        if not _struck_from_behind(series, row, runner, other):  # a rear-end is the follower's
            return runners, "red_light", ""
    if right_of_way is not None and not runners:
        col, why = right_of_way.who_yields(series, row, ca, cb, window)
        if col is not None and series.speed[row, col] >= STOPPED_MPS:
            return [int(series.ids[col])], "right_of_way", why
    return [], "", ""


def _verdict_text(
    a: int,
    b: int,
    cls: str,
    va: Violation,
    vb: Violation,
    at_fault: list[int],
    basis: str,
    red: set[int],
) -> str:
    def viol(actor: int, v: Violation) -> str:
        if v.first_step is None:
            return f"#{actor} kept the SFF constraint"
        return (
            f"#{actor} left the SFF constraint at step {v.first_step} "
            f"(min margin {v.min_margin:.3g}, {v.steps} steps)"
        )

    who = " and ".join(f"#{x}" for x in at_fault) if at_fault else "nobody"
    parts = [
        f"{who} at fault ({basis})",
        viol(a, va),
        viol(b, vb),
        f"geometry: {cls.replace('_', ' ')} from #{a}'s view",
    ]
    runners = sorted(red & {a, b})
    if runners:
        parts.append("red light run by " + ", ".join(f"#{x}" for x in runners))
    return "; ".join(parts) + "."
