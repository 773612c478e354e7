"""The comparison of a counterfactual with the log: for each world, the replaced actor's first
contact (step, with whom, depth), its smallest box-to-box distance to anyone [m], its highest
safety potential with anyone at every step [m^2 s] (the audit's exact recomputation,
`audit.sff_replay.recompute_pairs`) and its trajectory."""

from __future__ import annotations

from typing import Any

import numpy as np

from sffaudit.audit.box_distance import min_box_distance_m
from sffaudit.audit.geometry import detect_contacts
from sffaudit.audit.sff_replay import recompute_pairs
from sffaudit.log.reader import RunLog
from sffaudit.log.types import StateSeries
from sffaudit.sff import SffConfig
from sffaudit.whatif.replay import Counterfactual, describe


def _world(log: RunLog, s: StateSeries, col: int, sff: SffConfig) -> dict[str, Any]:
    """The facts of one world for the actor in column `col` (see the module text)."""
    contacts = detect_contacts(s)
    mine = (contacts["a"] == col) | (contacts["b"] == col)
    contact = None
    if mine.any():
        i = int(np.flatnonzero(mine)[np.argmin(contacts["row"][mine])])
        other = contacts["b"][i] if contacts["a"][i] == col else contacts["a"][i]
        contact = {"step": int(s.steps[contacts["row"][i]]), "other": int(s.ids[other]),
                   "penetration_m": float(contacts["penetration_m"][i])}
    others = np.arange(s.n_actors) != col
    live = s.valid[:, others] & s.valid[:, col : col + 1]
    fields = ("x", "y", "yaw", "length", "width")
    dist = min_box_distance_m(tuple(getattr(s, f)[:, col : col + 1] for f in fields),
                              tuple(getattr(s, f)[:, others] for f in fields), live)
    pairs, _, _ = recompute_pairs(s, log.road_map, log.meta.specs, sff)
    aid = int(s.ids[col])
    rho = np.zeros(s.n_steps)
    if len(pairs):
        hit = (pairs["a_id"].to_numpy() == aid) | (pairs["b_id"].to_numpy() == aid)
        row = np.searchsorted(s.steps, pairs["step"].to_numpy()[hit])
        np.maximum.at(rho, row, pairs["rho"].to_numpy()[hit])
    finite = dist[np.isfinite(dist)]
    return {
        "contact": contact,
        "min_distance_m": float(finite.min()) if finite.size else None,
        "distance_m": [float(d) if np.isfinite(d) else None for d in dist],
        "max_rho_m2s": rho.tolist(),
        "trajectory": {"x": s.x[:, col].tolist(), "y": s.y[:, col].tolist(),
                       "speed_mps": s.speed[:, col].tolist()},
    }


def compare(log: RunLog, c: Counterfactual, sff: SffConfig | None = None) -> dict[str, Any]:
    """JSON-able comparison of the logged and the counterfactual world of `c`."""
    sff = sff or SffConfig()
    return {
        "log": log.path.name,
        "log_sha256": log.sha256,
        **describe(c),
        "steps_list": c.logged.steps.tolist(),
        "t_s": c.logged.t_s.tolist(),
        "logged": _world(log, c.logged, c.actor_col, sff),
        "counterfactual": _world(log, c.counterfactual, c.actor_col, sff),
    }
