"""Timeline plots of the ego: speed, acceleration (chosen and nominal), max safety potential and
constraint margin, with events as vertical lines (collision red, red light black, arrival green,
hard brake orange, triggering condition purple)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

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


NO_DATA = "no data"


def draw_panel(
    ax: Axes,
    t_s: np.ndarray,
    series: Sequence[tuple[np.ndarray, str, str]],
    ylabel: str,
    markers: Sequence[Marker] = (),
    *,
    non_negative: bool = False,
    zero_line: bool = False,
    step_lines: bool = False,
) -> None:
    """One panel over t_s (T,) [s]: each (values (T,), label, colour) of `series` with a finite
    value, the markers as vertical lines. A panel without a finite value says "no data"; a
    non-negative quantity starts at 0 and, when it is 0 throughout, gets the axis [0, 1] and a
    note instead of matplotlib's +-0.05 around zero. The legend (panels of two or more series)
    sits above the panel, outside the data."""
    drawn = 0
    finite_max = -np.inf
    for y, label, color in series:
        ok = np.isfinite(y)
        if not ok.any():
            continue
        drawn += 1
        finite_max = max(finite_max, float(np.max(y[ok])))
        if step_lines:
            ax.step(t_s, y, where="post", color=color, lw=1.1, label=label)
        else:
            ax.plot(t_s, y, color=color, lw=1.1, label=label)
    ax.set_ylabel(ylabel, fontsize=9)
    ax.grid(True, color="#e5e5e5", lw=0.6)
    ax.tick_params(labelsize=8)
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    for mk in markers:
        ax.axvline(mk.t_s, color=MARKER_COLORS[mk.kind], lw=1.0, alpha=0.85)
    if not drawn:
        ax.set_yticks([])
        ax.text(
            0.5,
            0.5,
            NO_DATA,
            transform=ax.transAxes,
            ha="center",
            va="center",
            fontsize=10,
            color="#5b6b7c",
        )
        return
    if zero_line:
        ax.axhline(0.0, color="#888888", lw=0.8, ls="--")
    if non_negative:
        if finite_max <= 0.0:
            ax.set_ylim(0.0, 1.0)
            ax.text(
                0.01,
                0.9,
                "0 at every step",
                transform=ax.transAxes,
                ha="left",
                va="top",
                fontsize=8,
                color="#5b6b7c",
            )
        else:
            ax.set_ylim(0.0, finite_max * 1.08)
    if drawn > 1:
        ax.legend(
            fontsize=8,
            loc="lower right",
            bbox_to_anchor=(1.0, 1.0),
            ncol=drawn,
            frameon=False,
            borderaxespad=0.1,
        )


def finish_time_axis(axes: Sequence[Axes], t_s: np.ndarray) -> None:
    """x label on the last panel and the x range of the finite times (T,) [s]."""
    axes[-1].set_xlabel("t [s]", fontsize=9)
    ok = t_s[np.isfinite(t_s)]
    if ok.size:
        lo, hi = float(ok.min()), float(ok.max())
        axes[-1].set_xlim(lo, hi if hi > lo else lo + 1.0)


def timeline_figure(steps: pd.DataFrame, markers: Sequence[Marker]) -> Figure:
    """Four stacked panels of the ego over t [s]. steps: the audit's per-step frame (t_s,
    ego_speed_mps, ego_accel_mps2, decision_nominal_mps2, ego_max_rho, ego_min_margin)."""
    t = _col(steps, "t_s")
    fig = new_figure(11.0, 8.6)
    axes = fig.subplots(4, 1, sharex=True)
    fig.subplots_adjust(left=0.08, right=0.985, top=0.96, bottom=0.06, hspace=0.22)
    draw_panel(
        axes[0],
        t,
        ((_col(steps, "ego_speed_mps"), "speed", "#1f4e79"),),
        "ego speed [m/s]",
        markers,
        non_negative=True,
    )
    draw_panel(
        axes[1],
        t,
        (
            (_col(steps, "ego_accel_mps2"), "executed", "#1f4e79"),
            (_col(steps, "decision_nominal_mps2"), "nominal (policy)", "#9aa9b8"),
        ),
        "acceleration [m/s²]",
        markers,
    )
    draw_panel(
        axes[2],
        t,
        ((_col(steps, "ego_max_rho"), "ego max ρ", "#7b2d8b"),),
        "max safety potential ρ [m²·s]",
        markers,
        non_negative=True,
    )
    draw_panel(
        axes[3],
        t,
        ((_col(steps, "ego_min_margin"), "min margin", "#00787a"),),
        "constraint margin [m²]",
        markers,
        zero_line=True,
    )
    finish_time_axis(axes, t)
    return fig


def timeline_png(steps: pd.DataFrame, markers: Sequence[Marker]) -> str:
    """`timeline_figure` as a PNG data URI."""
    return png_data_uri(timeline_figure(steps, markers), dpi=100)
