"""One audited log's rows of the fleet tables: its `fleet.parquet` row, its triggering
conditions, collisions and worst moments (plain JSON-able dicts, built in the worker).

Exposure (what rates are per): for a log with an ego, the ego's distance driven and time; for a
drive without an ego (a SUMO import), the sum over every vehicle (vehicle-km, vehicle-hours),
named in `exposure_basis`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

if TYPE_CHECKING:
    from sffaudit.audit.result import AuditResult
    from sffaudit.log.findings import Collision


def _exposure(result: AuditResult) -> dict[str, Any]:
    """With an ego: its `distance_driven_m` metric (the one number the report shows) and its
    time in the log; without one: speed integrated over every vehicle's valid steps."""
    log = result.log
    s = log.states
    dt_s = log.dt_s
    ego_col = s.column(int(log.meta.ego_id)) if int(log.meta.ego_id) >= 0 else -1
    driven = result.metrics.get("distance_driven_m")
    if ego_col >= 0 and driven is not None and driven.valid:
        dist_m = float(driven.value)
        hours = float(s.valid[:, ego_col].sum() * dt_s / 3600.0)
        basis = "ego"
    else:
        dist_m = float(np.sum(np.abs(np.where(s.valid, s.speed, 0.0))) * dt_s)
        hours = float(s.valid.sum() * dt_s / 3600.0)
        basis = "all vehicles"
    return {"exposure_km": dist_m / 1000.0, "exposure_h": hours, "exposure_basis": basis}


def _avoid_columns(c: Collision) -> dict[str, Any]:
    """{a,b}_{procedure,brake}_avoid_step (the last step from which that response of the
    collision's vehicle a / b still avoids it; None: from none) and ..._margin_m (`audit.avoid`)."""
    out: dict[str, Any] = {}
    for side, actor in (("a", c.a_id), ("b", c.b_id)):
        for response in ("procedure", "brake"):
            got = c.avoid(actor, response)
            step = None if got is None else got.last_step
            out[f"{side}_{response}_avoid_step"] = step
            out[f"{side}_{response}_margin_m"] = (
                None if got is None or step is None else float(got.margin_m)
            )
    return out


def _pair_rho(pairs: pd.DataFrame, a: int, b: int, lo_step: int, hi_step: int) -> float:
    """Largest potential [m^2 s] of pair (a, b) over steps [lo_step, hi_step] (0 if none)."""
    if pairs.empty or a < 0 or b < 0:
        return 0.0
    lo, hi = min(a, b), max(a, b)
    ids_lo = np.minimum(pairs["a_id"].to_numpy(), pairs["b_id"].to_numpy())
    ids_hi = np.maximum(pairs["a_id"].to_numpy(), pairs["b_id"].to_numpy())
    step = pairs["step"].to_numpy()
    hit = (ids_lo == lo) & (ids_hi == hi) & (step >= lo_step) & (step <= hi_step)
    return float(pairs["rho"].to_numpy()[hit].max()) if hit.any() else 0.0


def unit_rows(result: AuditResult, name: str) -> dict[str, Any]:
    """{"fleet": one row, "triggers": [...], "collisions": [...], "moments": [...]} of `result`
    (its log's folder is `logs/<name>/`)."""
    log = result.log
    meta = log.meta
    ego = int(meta.ego_id)
    scenario = dict(meta.scenario) if isinstance(meta.scenario, dict) else {}
    aggression = scenario.get("aggression")
    level = aggression.get("name") if isinstance(aggression, dict) else aggression
    fleet: dict[str, Any] = {
        "log": name,
        "file": log.path.name,
        "log_sha256": log.sha256,
        "source": meta.source,
        "policy": meta.policy,
        "level": None if level is None else str(level),
        "scenario": str(scenario.get("name", "")),
        "seed": int(meta.seed),
        "has_ego": ego >= 0 and log.states.column(ego) >= 0,
        "steps": int(log.states.n_steps),
        "duration_s": float(log.states.n_steps * log.dt_s),
        "truncated": bool(log.truncated),
        **_exposure(result),
        "n_collisions": len(result.collisions),
        "n_at_fault_collisions": sum(1 for c in result.collisions if c.at_fault),
        "n_triggers": sum(1 for e in result.events if e.kind == "trigger"),
        "consistency_trusted": result.consistency.get("trusted"),
    }
    for m in result.metrics.values():
        ok = bool(m.valid and np.isfinite(m.value))
        fleet[m.name] = float(m.value) if ok else None
        fleet[f"{m.name}_valid"] = ok
    window = int(round(result.config.blame_window_s / log.dt_s))
    collisions = [
        {
            "log": name,
            "step": int(c.step),
            "t_s": float(c.t_s),
            "a_id": int(c.a_id),
            "b_id": int(c.b_id),
            "ego_involved": ego in (c.a_id, c.b_id),
            "source": c.source,
            "at_fault": ",".join(str(a) for a in c.at_fault),
            "ego_at_fault": ego in c.at_fault,
            "basis": c.basis,
            "geometric_class": c.geometric_class,
            "penetration_m": float(c.penetration_m),
            "rho_max_m2s": _pair_rho(result.pairs, c.a_id, c.b_id, c.step - window, c.step),
            "triggers": ",".join(c.triggers),
            **_avoid_columns(c),
            "verdict": c.verdict,
        }
        for c in result.collisions
    ]
    triggers = [
        {
            "log": name,
            "step": int(e.step),
            "t_s": float(e.t_s),
            "kind": tag,
            "actor": int(e.actor),
            "other": int(e.other),
            "x_m": float(e.x),
            "y_m": float(e.y),
            "rho_m2s": _pair_rho(result.pairs, e.actor, e.other, e.step, e.step),
            "detail": e.detail,
        }
        for e in result.events
        if e.kind == "trigger"
        for tag in (e.tags or ("unspecified",))
    ]
    moments = [
        {
            "log": name,
            "step": int(m["step"]),
            "t_s": float(m["t_s"]),
            "why": str(m.get("why", "")),
            "detail": str(m.get("detail", "")),
            "rho_m2s": float((m.get("numbers") or {}).get("ego_max_rho", 0.0) or 0.0),
        }
        for m in result.moments
    ]
    return {"fleet": fleet, "triggers": triggers, "collisions": collisions, "moments": moments}
