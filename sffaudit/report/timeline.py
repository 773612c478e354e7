"""Timeline plots of the ego: speed, acceleration (chosen and nominal), max safety potential and
constraint margin, with events as vertical lines (collision red, red light black, arrival green,
hard brake orange, triggering condition purple)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from sffaudit.log.findings import AuditEvent, Collision
from sffaudit.report.images import new_figure, png_data_uri

MARKER_COLORS: Mapping[str, str] = {
    "collision": "#d62728",
    "red_light": "#111111",
    "arrival": "#2ca02c",
    "hard_brake": "#ff7f0e",
    "trigger": "#9467bd",
}
MARKER_LABELS: Mapping[str, str] = {
    "collision": "collision",
    "red_light": "red-light violation",
    "arrival": "arrival",
    "hard_brake": "hard brake",
    "trigger": "triggering condition",
}


@dataclass(frozen=True)
class Marker:
    """An event drawn as a vertical line at t_s [s]."""

    t_s: float
    kind: str


def collect_markers(
    events: Iterable[AuditEvent],
    collisions: Iterable[Collision],
    moments: Iterable[Mapping[str, Any]],
    ego_id: int,
    dt_s: float,
) -> list[Marker]:
    """Markers for the ego's collisions, red-light violations, arrivals, hard brakes and
    triggering conditions.

    Events are kept when they involve the ego (all events when there is no ego, ego_id < 0).
    Collisions come from the blame verdicts; hard brakes from events of kind `hard_brake` or,
    failing that, from moments whose reason mentions a hard brake. One marker per (kind, step).
    """
    seen: set[tuple[str, int]] = set()
    out: list[Marker] = []

    def add(kind: str, step: int, t_s: Any) -> None:
        if (kind, step) in seen:
            return
        seen.add((kind, step))
        t = float(t_s) if t_s is not None and np.isfinite(float(t_s)) else step * dt_s
        out.append(Marker(t, kind))

    def involves_ego(a: Any, b: Any) -> bool:
        return ego_id < 0 or ego_id in (a, b)

    for c in collisions:
        if involves_ego(c.a_id, c.b_id):
            add("collision", c.step, c.t_s)
    for e in events:
        if e.kind in MARKER_COLORS and involves_ego(e.actor, e.other):
            add(e.kind, e.step, e.t_s)
    if not any(m.kind == "hard_brake" for m in out):
        for m in moments:
            why = m.get("why", "")
            why_s = " ".join(map(str, why)) if isinstance(why, (list, tuple)) else str(why)
            if "hard" in why_s.lower() and "brake" in why_s.lower():
                add("hard_brake", int(m.get("step", 0)), m.get("t_s"))
    return sorted(out, key=lambda m: (m.t_s, m.kind))


def _col(steps: pd.DataFrame, name: str) -> np.ndarray:
    if name in steps.columns:
        return pd.to_numeric(steps[name], errors="coerce").to_numpy(dtype=np.float64)
    return np.full(len(steps), np.nan)


def timeline_png(steps: pd.DataFrame, markers: Sequence[Marker]) -> str:
    """Four stacked panels over t [s]; returns a PNG data URI. steps: the audit's per-step
    frame (t_s, ego_speed_mps, ego_accel_mps2, decision_nominal_mps2, ego_max_rho,
    ego_min_margin)."""
    t = _col(steps, "t_s")
    panels = (
        ("ego speed [m/s]", (("ego_speed_mps", "speed", "#1f4e79"),)),
        (
            "acceleration [m/s²]",
            (
                ("ego_accel_mps2", "executed", "#1f4e79"),
                ("decision_nominal_mps2", "nominal (policy)", "#9aa9b8"),
            ),
        ),
        ("max safety potential ρ [m²·s]", (("ego_max_rho", "ego max ρ", "#7b2d8b"),)),
        ("constraint margin [m²]", (("ego_min_margin", "min margin", "#00787a"),)),
    )
    fig = new_figure(11.0, 8.2)
    axes = fig.subplots(len(panels), 1, sharex=True)
    fig.subplots_adjust(left=0.08, right=0.985, top=0.98, bottom=0.06, hspace=0.12)
    for ax, (ylabel, series) in zip(axes, panels, strict=True):
        for col, label, color in series:
            y = _col(steps, col)
            if np.any(np.isfinite(y)):
                ax.plot(t, y, color=color, lw=1.1, label=label)
        if ylabel.startswith("constraint"):
            ax.axhline(0.0, color="#888888", lw=0.8, ls="--")
        ax.set_ylabel(ylabel, fontsize=9)
        ax.grid(True, color="#e5e5e5", lw=0.6)
        ax.tick_params(labelsize=8)
        for side in ("top", "right"):
            ax.spines[side].set_visible(False)
        for mk in markers:
            ax.axvline(mk.t_s, color=MARKER_COLORS[mk.kind], lw=1.0, alpha=0.85)
        if len(series) > 1:
            ax.legend(fontsize=8, loc="upper right", frameon=False)
    axes[-1].set_xlabel("t [s]", fontsize=9)
    if t.size:
        axes[-1].set_xlim(float(np.nanmin(t)), float(np.nanmax(t)) if t.size > 1 else 1.0)
    return png_data_uri(fig, dpi=100)
