"""A synthetic, deterministic `AuditResult` of any size, for the report tests and the report
benchmark (the audit itself is measured elsewhere). Actors drive at constant speed along the
lanes of a small two-by-two street grid; the ego brakes hard once, has a collision, runs a red
light and arrives; log strings carry `hostile_text` so escaping can be checked."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sffaudit.log import SCHEMA_VERSION, ActorFlag, RoadMap, RunMeta, StateSeries
from sffaudit.log.findings import AuditEvent, Collision, Violation
from sffaudit.log.synthetic import grid_town

HOSTILE = "<script>alert(1)</script>"


def grid_road_map(spacing_m: float = 100.0, lane_offset_m: float = 1.75) -> RoadMap:
    """Two east-west and two north-south roads, one lane each way (8 lanes of 3 vertices, so
    multi-segment drawing is exercised)."""
    return grid_town(
        2, spacing_m, margin_m=60.0, lane_offset_m=lane_offset_m, mid_vertex=True, name="grid"
    )


def _states(rm: RoadMap, n_steps: int, n_actors: int, dt_s: float, rng: np.random.Generator):
    steps = np.arange(n_steps, dtype=np.int64)
    t_s = steps * dt_s
    lane = np.arange(n_actors) % rm.n_lanes
    speed = rng.uniform(4.0, 12.0, n_actors)
    speed[0] = 8.0
    length = rm.lane_length_m[lane]
    s0 = rng.uniform(0.0, 1.0, n_actors) * length
    s0[0] = 0.3 * length[0]
    if n_actors > 1:  # actor 1 follows 12 m ahead of the ego in its lane: the binding actor
        lane[1], speed[1] = lane[0], speed[0]
        length[1], s0[1] = length[0], s0[0] + 12.0
    s = (s0[None, :] + speed[None, :] * t_s[:, None]) % length[None, :]  # (T, N)
    lanes_tn = np.broadcast_to(lane, (n_steps, n_actors))
    x, y, yaw = rm.pose_at(lanes_tn.ravel(), s.ravel())
    shape = (n_steps, n_actors)
    valid = np.ones(shape, dtype=bool)
    valid[: n_steps // 10, n_actors - 1] = False  # a late spawn
    flags = np.zeros(shape, dtype=np.uint32)
    flags[:, 0] = np.uint32(ActorFlag.EGO)

    def masked(a: np.ndarray) -> np.ndarray:
        return np.where(valid, a, 0).astype(a.dtype)

    return StateSeries(
        steps=steps,
        t_s=t_s,
        ids=np.arange(n_actors, dtype=np.int64),
        valid=valid,
        kind=masked(np.broadcast_to((np.arange(n_actors) % 4).astype(np.int8), shape).copy()),
        x=masked(x.reshape(shape)),
        y=masked(y.reshape(shape)),
        yaw=masked(yaw.reshape(shape)),
        speed=masked(np.broadcast_to(speed, shape).copy()),
        accel=np.zeros(shape),
        steer=np.zeros(shape),
        length=masked(np.full(shape, 4.6)),
        width=masked(np.full(shape, 1.9)),
        lane=masked(lanes_tn.astype(np.int32)),
        flags=masked(flags),
    )


def synthetic_result(
    n_steps: int = 400,
    n_actors: int = 12,
    seed: int = 0,
    truncated: bool = False,
    hostile_text: str = HOSTILE,
) -> Any:
    """A complete `AuditResult` (real `RunLog`, `AuditConfig`, `MetricResult` types)."""
    from sffaudit.audit.result import AuditConfig, AuditResult
    from sffaudit.log.reader import RunLog
    from sffaudit.metrics.registry import MetricResult

    rng = np.random.default_rng(seed)
    dt_s = 0.05
    rm = grid_road_map()
    series = _states(rm, n_steps, n_actors, dt_s, rng)
    t_s = series.t_s
    k_brake, k_coll, k_red, k_arr = (int(n_steps * f) for f in (0.2, 0.5, 0.3, 0.8))
    accel = np.zeros(n_steps)
    accel[k_brake : k_brake + 10] = -6.0
    rho = np.clip(np.sin(np.linspace(0, 12, n_steps)), 0, None) * 3.0
    margin = np.where(rho > 0, 0.5 - rho / 2.0, np.nan)
    violation = np.nan_to_num(margin, nan=1.0) < 0
    steps = pd.DataFrame(
        {
            "step": series.steps,
            "t_s": t_s,
            "ego_x": series.x[:, 0],
            "ego_y": series.y[:, 0],
            "ego_yaw": series.yaw[:, 0],
            "ego_speed_mps": series.speed[:, 0] + accel * 0.1,
            "ego_accel_mps2": accel,
            "ego_steer_rad": np.zeros(n_steps),
            "ego_jerk_mps3": np.gradient(accel, dt_s),
            "ego_max_rho": rho,
            "ego_rho_actor": np.where(rho > 0, 1, -1),
            "ego_min_margin": margin,
            "ego_violation": violation,
            "any_max_rho": rho * 1.2,
            "n_pairs": (rho > 0).astype(np.int64),
            "min_ttc_s": np.where(rho > 0, 4.0 - rho, np.inf),
            "ttc_actor": np.where(rho > 0, 1, -1),
            "rss_dangerous": rho > 2.5,
            "rss_actor": np.where(rho > 2.5, 1, -1),
            "rss_lon_safe_m": np.full(n_steps, 20.0),
            "rss_lon_current_m": 30.0 - 4.0 * rho,
            "decision_accel_mps2": accel,
            "decision_nominal_mps2": np.full(n_steps, 0.5),
            "decision_rationale": [f"keep lane {hostile_text}"] * n_steps,
            "consistent": np.ones(n_steps, dtype=bool),
        }
    )
    pos = np.flatnonzero(rho > 0)
    pairs = pd.DataFrame(
        {
            "step": series.steps[pos],
            "t_s": t_s[pos],
            "a_id": np.zeros(pos.size, dtype=np.int64),
            "b_id": np.ones(pos.size, dtype=np.int64),
            "rho": rho[pos],
            **{f"grad_a_{c}": rng.normal(size=pos.size) for c in ("px", "py", "yaw", "v")},
            **{f"grad_b_{c}": rng.normal(size=pos.size) for c in ("px", "py", "yaw", "v")},
            "margin_a": margin[pos],
            "margin_b": np.full(pos.size, 0.2),
            "dist_m": np.full(pos.size, 8.0),
        }
    )

    def event(k: int, kind: str, other: int = -1) -> AuditEvent:
        return AuditEvent(
            step=k,
            t_s=float(t_s[k]),
            kind=kind,
            actor=0,
            other=other,
            x=float(series.x[k, 0]),
            y=float(series.y[k, 0]),
            detail=f"detail {hostile_text}",
            tags=("occlusion",),
        )

    events = [event(k_red, "red_light"), event(k_coll, "collision", 1), event(k_arr, "arrival")]
    collisions = [
        Collision(
            row=k_coll,
            step=k_coll,
            t_s=float(t_s[k_coll]),
            a_id=0,
            b_id=1,
            geometric_class="active_front",
            violation_a=Violation(first_step=k_coll - 20, min_margin=-0.8, steps=12),
            violation_b=Violation(first_step=None, min_margin=0.1, steps=0),
            at_fault=(0,),
            basis="sff",
            verdict=f"#0 at fault (sff) {hostile_text}",
        )
    ]

    def moment(k: int, why: str) -> dict[str, Any]:
        return {
            "step": k,
            "t_s": float(t_s[k]),
            "why": why,
            "detail": f"{why} {hostile_text}",
            "decision": {
                "nominal_accel_mps2": 0.5,
                "accel_mps2": float(accel[k]),
                "steer_rad": 0.0,
            },
            "rationale": f"brake for #1 {hostile_text}",
            "numbers": {
                "ego_max_rho": float(rho[k]),
                "ego_min_margin": float(margin[k]),
                "min_ttc_s": float(steps["min_ttc_s"].iloc[k]),
                "ego_rho_actor": 1,
                "rss_dangerous": bool(rho[k] > 2.5),
            },
        }

    moments = [
        moment(k_brake, "hard_brake"),
        moment(k_coll, "collision"),
        moment(int(np.argmax(rho)), "high_potential"),
    ]
    metrics = {
        "arrivals": MetricResult("arrivals", "count", "count", 1.0, True, "Ego arrivals."),
        "collisions": MetricResult("collisions", "count", "count", 1.0, True, "Collisions."),
        "min_ttc_s": MetricResult("min_ttc_s", "s", "min", float("nan"), False, "Min TTC."),
        "mean_speed_mps": MetricResult("mean_speed_mps", "m/s", "mean", 8.0, True, "Mean speed."),
    }
    end = None if truncated else {"steps_written": n_steps, "interrupted": False, "reason": ""}
    meta = RunMeta(
        schema_version=SCHEMA_VERSION,
        source="sffaudit-sim",
        seed=seed,
        dt_s=dt_s,
        steps_planned=n_steps * (2 if truncated else 1),
        policy="sff",
        policy_params={"target_speed_mps": 8.0, hostile_text: hostile_text},
        scenario={"name": f"grid {hostile_text}", "aggression": "high", "npcs": n_actors - 1},
        ego_id=0,
        vehicle_specs={},
        package_versions={"numpy": np.__version__},
        git_commit="0" * 40,
    )
    name = f"run_{hostile_text.replace('/', '_')}.mcap"
    log = RunLog(
        path=Path("/tmp") / name,
        sha256=hashlib.sha256(name.encode()).hexdigest(),
        meta=meta,
        road_map=rm,
        states=series,
        light_ids=np.zeros(0, dtype=np.int32),
        lights=np.zeros((n_steps, 0), dtype=np.int8),
        decisions=pd.DataFrame(),
        events=pd.DataFrame([e.to_dict() for e in events]),
        complete=not truncated,
        interrupted=False,
        recovered_steps=n_steps,
        truncated=truncated,
        end=end,
    )
    summary = {
        "identity": {"file": name, "sha256": log.sha256},
        "metrics": {k: m.to_dict() for k, m in metrics.items()},
        "worst_margin": float("-inf"),
        "nan_value": float("nan"),
    }
    return AuditResult(
        log=log,
        config=AuditConfig(),
        steps=steps,
        pairs=pairs,
        events=events,
        collisions=collisions,
        consistency={
            "n_compared": n_steps,
            "n_flagged": 1,
            "worst": [
                {
                    "step": k_coll,
                    "term": "rho",
                    "online": 1.0,
                    "recomputed": 1.3,
                    "note": hostile_text,
                }
            ],
        },
        metrics=metrics,
        moments=moments,
        summary=summary,
    )
