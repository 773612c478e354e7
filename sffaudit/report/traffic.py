"""The fleet summary of a drive without an ego (an imported SUMO drive): what happened to all
vehicles over time, in place of the ego's timeline.

Three panels over t [s]: vehicles in the drive and pairs with a positive safety potential; the
vehicles outside the SFF constraint (a flagged violation of `audit.sff_replay`); the cumulative
counts of collisions, red-light violations and triggering conditions. Collisions are vertical
red lines in the first two panels.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from sffaudit.report.images import new_figure, png_data_uri
from sffaudit.report.timeline import Marker, draw_panel, finish_time_axis

if TYPE_CHECKING:
    from sffaudit.audit.result import AuditResult


def per_step_count(steps: np.ndarray, event_steps: Iterable[int]) -> np.ndarray:
    """(T,) how many of `event_steps` fall on each of `steps` (T,) (sorted step numbers)."""
    ev = np.sort(np.asarray(list(event_steps), dtype=np.int64))
    left = np.searchsorted(ev, steps, side="left")
    right = np.searchsorted(ev, steps, side="right")
    return (right - left).astype(np.float64)


def cumulative_count(steps: np.ndarray, event_steps: Iterable[int]) -> np.ndarray:
    """(T,) how many of `event_steps` happened at or before each of `steps` (T,)."""
    ev = np.sort(np.asarray(list(event_steps), dtype=np.int64))
    return np.searchsorted(ev, steps, side="right").astype(np.float64)


def violators_per_step(pairs: pd.DataFrame, steps: np.ndarray) -> np.ndarray:
    """(T,) number of distinct vehicles outside the SFF constraint at each of `steps`: a's of
    pair-steps with `violation_a`, b's of those with `violation_b` (pairs: `AuditResult.pairs`)."""
    if pairs.empty or "violation_a" not in pairs.columns:
        return np.zeros(len(steps))
    a = pairs.loc[pairs["violation_a"].astype(bool), ["step", "a_id"]].to_numpy()
    b = pairs.loc[pairs["violation_b"].astype(bool), ["step", "b_id"]].to_numpy()
    both = np.unique(np.concatenate([a, b]).astype(np.int64), axis=0)
    return per_step_count(steps, both[:, 0]) if both.size else np.zeros(len(steps))


def fleet_figure(result: AuditResult) -> Figure:
    """The three panels of the fleet summary (see the module docstring)."""
    states = result.log.states
    steps = np.asarray(states.steps, dtype=np.int64)
    t = np.asarray(states.t_s, dtype=np.float64)
    vehicles = np.asarray(states.valid, dtype=bool).sum(axis=1).astype(np.float64)
    positive = result.pairs["step"].to_numpy() if not result.pairs.empty else ()
    kinds = np.array([e.kind for e in result.events], dtype=object)
    ev_steps = np.array([e.step for e in result.events], dtype=np.int64)
    markers = [Marker(float(c.t_s), "collision") for c in result.collisions]
    fig = new_figure(11.0, 6.6)
    axes = fig.subplots(3, 1, sharex=True)
    fig.subplots_adjust(left=0.08, right=0.985, top=0.95, bottom=0.08, hspace=0.28)
    draw_panel(
        axes[0],
        t,
        (
            (vehicles, "vehicles in the drive", "#1f4e79"),
            (per_step_count(steps, positive), "pairs with ρ > 0", "#7b2d8b"),
        ),
        "count",
        markers,
        non_negative=True,
    )
    draw_panel(
        axes[1],
        t,
        ((violators_per_step(result.pairs, steps), "outside the constraint", "#b35900"),),
        "vehicles outside\nthe SFF constraint",
        markers,
        non_negative=True,
        step_lines=True,
    )
    draw_panel(
        axes[2],
        t,
        (
            (cumulative_count(steps, [c.step for c in result.collisions]), "collisions", "#d62728"),
            (
                cumulative_count(steps, ev_steps[kinds == "red_light"]),
                "red-light violations",
                "#111111",
            ),
            (
                cumulative_count(steps, ev_steps[kinds == "trigger"]),
                "triggering conditions",
                "#9467bd",
            ),
        ),
        "cumulative count",
        (),
        non_negative=True,
        step_lines=True,
    )
    finish_time_axis(axes, t)
    return fig


def fleet_png(result: AuditResult) -> str:
    """`fleet_figure` as a PNG data URI."""
    return png_data_uri(fleet_figure(result), dpi=100)
