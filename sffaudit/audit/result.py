"""The audit's configuration and result types.

An `AuditResult` is everything the reports need; every number in it is recomputed from the log
(plus the log's own recorded decisions for comparison).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from sffaudit.errors import ConfigError
from sffaudit.log.findings import AuditEvent, Collision
from sffaudit.log.names import HARD_BRAKE_MPS2
from sffaudit.log.reader import RunLog
from sffaudit.metrics.registry import MetricResult


@dataclass(frozen=True)
class AuditConfig:
    """How to audit.

    claimed_sets: "procedure" (hand-written safety procedure, `sff_procedure`) or "predictor"
    (learned claimed sets from `predictor_path`). blame_window_s: how far before a contact the
    blame analysis looks [s]. hard_brake_mps2: threshold of a hard brake (decel below minus this).
    top_k: number of highest-potential moments in the trace. consistency_tol: relative/absolute
    tolerance for online-vs-recomputed decision terms. rss: whether to recompute RSS per step.
    violation_tol [m^2] and rise_tol_m2s [m^2 s]: a constraint violation is a margin below
    -violation_tol together with a rise of the exact potential to the next step of more than
    rise_tol_m2s * (1 + rho) (`sff_replay.mark_violations`). sff_integration: "exact"
    (continuous time, the default) or "grid" (slice sum, a fast approximation).
    avoid_window_s [s]: how far before each contact the avoidability analysis tries start steps
    (`sffaudit.audit.avoid`); avoid_max_collisions: at most this many collisions of a log are
    analysed, the ego's first (`AvoidConfig.max_collisions`).
    """

    claimed_sets: str = "procedure"
    predictor_path: str | None = None
    sff_procedure: str = "brake-along-lane"
    blame_window_s: float = 3.0
    hard_brake_mps2: float = HARD_BRAKE_MPS2
    top_k: int = 5
    consistency_tol: float = 0.05
    rss: bool = True
    ttc_horizon_s: float = 10.0
    violation_tol: float = 1e-3
    rise_tol_m2s: float = 1e-6
    sff_integration: str = "exact"
    avoid_window_s: float = 10.0
    avoid_max_collisions: int = 64

    def __post_init__(self) -> None:
        if self.claimed_sets not in ("procedure", "predictor"):
            raise ConfigError(
                f"--claimed-sets must be 'procedure' or 'predictor', got {self.claimed_sets!r}."
            )
        if self.claimed_sets == "predictor" and not self.predictor_path:
            raise ConfigError("--claimed-sets predictor needs --predictor PATH to a checkpoint.")
        if (self.blame_window_s <= 0 or self.top_k < 0 or not self.avoid_window_s > 0
                or self.avoid_max_collisions < 0):
            raise ConfigError("blame_window_s and avoid_window_s must be > 0, top_k and "
                              "avoid_max_collisions >= 0.")


@dataclass(frozen=True)
class AuditResult:
    """Result of auditing one log.

    steps: one row per logged step (columns documented in `sffaudit.audit.columns.STEP_COLUMNS`):
        step, t_s, ego_x, ego_y, ego_yaw, ego_speed_mps, ego_accel_mps2, ego_steer_rad,
        ego_jerk_mps3,
        ego_max_rho, ego_rho_actor, ego_min_margin, ego_violation, any_max_rho, n_pairs, min_ttc_s,
        ttc_actor, rss_dangerous, rss_actor, rss_lon_safe_m, rss_lon_current_m, decision_accel_mps2,
        decision_nominal_mps2, decision_rationale, consistent.
    pairs: one row per pair-step with rho > 0: step, t_s, a_id, b_id, rho, grad_a_{px,py,yaw,v},
        grad_b_{px,py,yaw,v}, margin_a, margin_b, dist_m.
    events: log events plus derived ones (`AuditEvent`: step, t_s, kind, actor, other, x, y,
        detail, tags: the SOTIF triggering conditions), sorted by (step, kind).
    collisions: one `Collision` per contact episode with its blame verdict (`audit.blame`).
    consistency: online-vs-recomputed comparison (n_compared, n_flagged, worst rows).
    metrics: keyed by metric name.
    moments: the explained moments of the trace (dicts: step, why, decision, rationale, numbers).
    summary: the JSON summary (identity, scenario, metrics) written to summary.json.
    """

    log: RunLog
    config: AuditConfig
    steps: pd.DataFrame
    pairs: pd.DataFrame
    events: list[AuditEvent]
    collisions: list[Collision]
    consistency: Mapping[str, Any]
    metrics: Mapping[str, MetricResult]
    moments: list[dict[str, Any]]
    summary: Mapping[str, Any]
    timings_s: Mapping[str, float] = field(default_factory=dict)

    def __repr__(self) -> str:
        """One line with what the result holds (the dataclass repr printed every table)."""
        n_fault = sum(1 for c in self.collisions if c.at_fault)
        trusted = self.consistency.get("trusted") if self.consistency else None
        return (
            f"AuditResult({self.log.path.name}: {len(self.steps)} steps, "
            f"{len(self.collisions)} collisions ({n_fault} with a party at fault), "
            f"consistency {'trusted' if trusted else 'FLAGGED' if trusted is False else 'n/a'}; "
            f".steps {len(self.steps)} x {len(self.steps.columns)}, .pairs {len(self.pairs)} rows, "
            f".events {len(self.events)}, .collisions {len(self.collisions)}, "
            f".metrics {len(self.metrics)}, .moments {len(self.moments)})"
        )

    def one_line(self) -> str:
        m = self.metrics

        def v(name: str) -> str:
            r = m.get(name)
            return "n/a" if r is None or not r.valid else f"{r.value:g}"

        trunc = " (TRUNCATED log)" if self.log.truncated else ""
        return (
            f"audited {self.log.path.name}: {len(self.steps)} steps{trunc}, "
            f"arrivals {v('arrivals')}, "
            f"collisions {v('collisions')} (at fault {v('at_fault_collisions')}), "
            f"ego constraint violations {v('ego_constraint_violations')}, "
            f"red-light violations {v('red_light_violations')}"
        )
