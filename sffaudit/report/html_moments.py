"""The decision-trace section of `report.html`: each explained moment with its decision, the
recomputed numbers and, for the most important ones, a picture of the scene with the claimed
sets of the ego and the actor the moment is about."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from sffaudit.report.actors import actor_name, relabel, vehicle_id, with_vehicle_ids
from sffaudit.report.fmt import (
    decision_rows,
    is_missing,
    moment_time_s,
    number_rows,
    why_text,
)
from sffaudit.report.html_parts import esc, kv_table
from sffaudit.report.scene import BINDING_COLOR, EGO_COLOR, RoadArt, SceneRenderer, claimed_outlines

if TYPE_CHECKING:
    from sffaudit.audit.result import AuditResult

# Pictures are drawn for at most this many moments, most important first.
MAX_SCENES = 16
FIT_MARGIN_M = 12.0  # room around two actors fitted into one picture [m]
MOMENT_PRIORITY = {"collision": 0, "constraint_violation": 1, "hard_brake": 2, "high_potential": 3}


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
            if c.step == step and c.involves(ego_id):
                return c.other(ego_id)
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


class SceneMaker:
    """Draws scenes of one audit: up to two highlighted actors (the first blue, the second red)
    with their claimed sets, the other vehicles grey (the lanes are resampled once for all
    pictures). Actors are named by `actors.actor_name` (the drive's own ids)."""

    COLORS = (EGO_COLOR, BINDING_COLOR)

    def __init__(self, result: AuditResult) -> None:
        self.result = result
        self._renderer: SceneRenderer | None = None
        self._lanes: Any = None
        self.procedure = getattr(result.config, "sff_procedure", "brake-along-lane")

    def _prepare(self) -> tuple[SceneRenderer, Any]:
        """The renderer and the resampled lanes, built on the first picture."""
        if self._renderer is None:
            from sffaudit.sff import build_lane_table

            road_map = self.result.log.road_map
            self._renderer = SceneRenderer(RoadArt.from_road_map(road_map))
            self._lanes = build_lane_table(road_map)
        return self._renderer, self._lanes

    def name(self, actor: int) -> str:
        """'ego (car #0)' for the ego, else 'car #<the drive's id>'."""
        log = self.result.log
        text = actor_name(log.meta, log.states, actor)
        return f"ego ({text})" if actor == int(log.meta.ego_id) else text

    def draw(
        self,
        step: int,
        actors: Sequence[int],
        centre_xy: tuple[float, float] | None = None,
        half_window_m: float | None = None,
    ) -> tuple[str, str] | None:
        """(PNG data URI, caption HTML) of the scene at `step` with `actors` (ids, at most two;
        negative ids are skipped) highlighted, centred on `centre_xy` [m] (default: the first
        actor; two actors: their midpoint), half_window_m [m] wide each side (default 35,
        widened until both actors fit); None when the step is not in the log."""
        log = self.result.log
        states = log.states
        k = _state_row(states, step)
        if k < 0:
            return None
        renderer, lanes = self._prepare()
        snap = states.at(k)
        wanted = [int(a) for a in actors if int(a) >= 0][: len(self.COLORS)]
        rows = {a: snap.index_of(a) for a in wanted}
        present = [a for a in wanted if rows[a] >= 0]
        highlight = {rows[a]: self.COLORS[i] for i, a in enumerate(wanted) if rows[a] >= 0}
        claims = claimed_outlines(
            snap, [rows[a] for a in present], lanes, log.meta, self.procedure, float(states.t_s[k])
        )
        labels = {
            rows[a]: "ego" if a == int(log.meta.ego_id) else vehicle_id(log.meta, a)
            for a in present
        }
        title = f"step {int(states.steps[k])}  t = {float(states.t_s[k]):.2f} s"
        if centre_xy is None and len(present) > 1:
            # both actors in the picture, however far apart (a cut-in "ahead" along the route
            # can be a block away)
            xy = np.stack([snap.xy[rows[a]] for a in present])
            centre_xy = (float(xy[:, 0].mean()), float(xy[:, 1].mean()))
            span_m = float(np.max(xy.max(axis=0) - xy.min(axis=0)))
            base = renderer.half_window_m if half_window_m is None else half_window_m
            half_window_m = max(base, span_m / 2.0 + FIT_MARGIN_M)
        uri = renderer.render(snap, highlight, title, claims, centre_xy, labels, half_window_m)
        return uri, self._caption(wanted, present)

    def _caption(self, wanted: Sequence[int], present: Sequence[int]) -> str:
        """The legend under a picture (HTML, escaped)."""
        parts = [
            f"<span style='color:{self.COLORS[i]}'>■</span> {esc(self.name(a))}"
            for i, a in enumerate(wanted)
            if a in present
        ]
        missing = [esc(self.name(a)) for a in wanted if a not in present]
        text = " ".join(parts) if parts else "no actor highlighted"
        if present:
            text += (
                f"; shaded: their claimed sets of the {esc(self.procedure)} procedure "
                "(union over time)"
            )
        if missing:
            text += "; not in the log at this step: " + ", ".join(missing)
        return text


def _scenes(
    result: AuditResult, maker: SceneMaker, shown: Sequence[int]
) -> dict[int, tuple[str, str]]:
    """Moment index -> (PNG data URI, caption) for the most important of the `shown` moments."""
    ego_id = int(result.log.meta.ego_id)
    order = sorted(
        shown,
        key=lambda i: (MOMENT_PRIORITY.get(str(result.moments[i].get("why")), 9), i),
    )[:MAX_SCENES]
    out: dict[int, tuple[str, str]] = {}
    for i in order:
        moment = result.moments[i]
        drawn = maker.draw(
            int(moment.get("step", -1)), (ego_id, _other_actor(result, moment, ego_id))
        )
        if drawn is not None:
            out[i] = drawn
    return out


def moments_section(result: AuditResult, maker: SceneMaker) -> str:
    """The `trace` section: every moment of `result.moments` in order. Without an ego the
    collisions have their own section (`collisions_section`) and are not repeated here."""
    meta = result.log.meta
    dt_s = float(meta.dt_s)
    ego_id = int(meta.ego_id)
    shown = [i for i, m in enumerate(result.moments) if ego_id >= 0 or m.get("why") != "collision"]
    scenes = _scenes(result, maker, shown)
    parts = []
    for i in shown:
        moment = result.moments[i]
        why = why_text(moment)
        tag = why if why in MOMENT_PRIORITY else "other"
        step = int(moment.get("step", 0))
        decision = decision_rows(with_vehicle_ids(moment.get("decision"), meta))
        numbers = number_rows(with_vehicle_ids(moment.get("numbers"), meta))
        rationale = moment.get("rationale") or ""
        detail = relabel(str(moment.get("detail") or ""), meta)
        if i in scenes:
            uri, caption = scenes[i]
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
            + f"<div>{kv_table(decision, ('decision', 'value'))}</div>"
            + f"<div>{kv_table(numbers, ('recomputed', 'value'))}</div>"
            + "</div></div></div>"
        )
    skipped = len(result.moments) - len(shown)
    if skipped:
        parts.append(
            f"<p class='muted'>{skipped} collision moments are shown under Collisions, one "
            "picture each.</p>"
        )
    elif not parts:
        parts.append(
            "<p class='muted'>No collision, constraint violation, hard brake or positive "
            "potential.</p>"
        )
    return (
        "<section id='trace'><h2>Decision trace: the moments that matter "
        f"({len(shown)})</h2>" + "".join(parts) + "</section>"
    )
