"""The decision-trace section of `report.html`: each explained moment with its decision, the
recomputed numbers and, for the most important ones, a picture of the scene with the claimed
sets of the ego and the actor the moment is about."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from sffaudit.report.fmt import (
    NA,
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
    """Draws scenes of one audit: the ego, one other actor and, where `sffaudit.sff` is
    installed, both claimed sets (the lanes are resampled once for all pictures)."""

    def __init__(self, result: AuditResult) -> None:
        self.result = result
        self._renderer: SceneRenderer | None = None
        self._lanes: Any = None
        self.procedure = getattr(result.config, "sff_procedure", "brake-along-lane")

    def _prepare(self) -> tuple[SceneRenderer, Any]:
        """The renderer and the resampled lanes, built on the first picture."""
        if self._renderer is None:
            road_map = self.result.log.road_map
            self._renderer = SceneRenderer(RoadArt.from_road_map(road_map))
            try:
                from sffaudit.sff import build_lane_table

                self._lanes = build_lane_table(road_map)
            except ImportError:
                self._lanes = road_map
        return self._renderer, self._lanes

    def draw(self, step: int, other: int) -> tuple[str, bool] | None:
        """(PNG data URI, claimed sets drawn) of the scene at `step` with actor `other` (-1:
        the ego alone); None when the step is not in the log."""
        log = self.result.log
        states, ego_id = log.states, int(log.meta.ego_id)
        k = _state_row(states, step)
        if k < 0:
            return None
        renderer, lanes = self._prepare()
        snap = states.at(k)
        ego_row = snap.index_of(ego_id) if ego_id >= 0 else -1
        other_row = snap.index_of(other) if other >= 0 else -1
        rows = [r for r in (ego_row, other_row) if r >= 0]
        claims = (
            claimed_outlines(snap, rows, lanes, log.meta, self.procedure, float(states.t_s[k]))
            if rows
            else None
        )
        title = f"step {int(states.steps[k])}  t = {float(states.t_s[k]):.2f} s"
        return renderer.render(snap, ego_row, other_row, title, claims), claims is not None

    def caption(self, other: int, with_claims: bool) -> str:
        """The legend under a picture (HTML)."""
        return (
            f"<span style='color:{EGO_COLOR}'>■</span> ego "
            f"<span style='color:{BINDING_COLOR}'>■</span> "
            f"actor {esc(other) if other >= 0 else NA}"
            + (
                f"; shaded: claimed sets of the {esc(self.procedure)} procedure (union over time)"
                if with_claims
                else "; footprints only (sffaudit.sff not installed)"
            )
        )


def _scenes(result: AuditResult, maker: SceneMaker) -> dict[int, tuple[str, bool]]:
    """Moment index -> (PNG data URI, claimed sets drawn) for the most important moments."""
    ego_id = int(result.log.meta.ego_id)
    order = sorted(
        range(len(result.moments)),
        key=lambda i: (MOMENT_PRIORITY.get(str(result.moments[i].get("why")), 9), i),
    )[:MAX_SCENES]
    out: dict[int, tuple[str, bool]] = {}
    for i in order:
        moment = result.moments[i]
        drawn = maker.draw(int(moment.get("step", -1)), _other_actor(result, moment, ego_id))
        if drawn is not None:
            out[i] = drawn
    return out


def moments_section(result: AuditResult, maker: SceneMaker) -> str:
    """The `trace` section: every moment of `result.moments` in order."""
    dt_s = float(result.log.meta.dt_s)
    scenes = _scenes(result, maker)
    ego_id = int(result.log.meta.ego_id)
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
            caption = maker.caption(other, with_claims)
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
    if not parts:
        parts.append(
            "<p class='muted'>No collision, constraint violation, hard brake or positive "
            "potential.</p>"
        )
    return (
        "<section id='trace'><h2>Decision trace: the moments that matter "
        f"({len(result.moments)})</h2>" + "".join(parts) + "</section>"
    )
