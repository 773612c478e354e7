"""summary.json: the run's identity, what was audited, the metrics keyed by name, the blame."""

from __future__ import annotations

import dataclasses
from collections import Counter
from collections.abc import Mapping, Sequence
from typing import Any

from sffaudit import __version__
from sffaudit.audit.result import AuditConfig
from sffaudit.log.findings import Collision
from sffaudit.log.reader import RunLog
from sffaudit.metrics.registry import MetricResult
from sffaudit.provenance import git_commit, package_versions
from sffaudit.sff import SffConfig


def build_summary(
    log: RunLog,
    config: AuditConfig,
    sff_config: SffConfig,
    metrics: Mapping[str, MetricResult],
    collisions: Sequence[Collision],
    consistency: Mapping[str, Any],
    timings_s: Mapping[str, float],
    pair_pruning: Mapping[str, int] | None = None,
) -> dict[str, Any]:
    """A JSON-able dict; every number traces back to the log (SHA-256), the configuration and
    the code version. pair_pruning: how many pair-steps the SFF recomputation skipped and by
    which sound bound (`sff.AuditPairs.pruning`; empty for predictor claims)."""
    meta = log.meta
    at_fault = Counter(x for c in collisions for x in c.at_fault)
    planned = int(meta.steps_planned)
    return {
        "identity": {
            "log": log.path.name,
            "log_sha256": log.sha256,
            "schema_version": meta.schema_version,
            "source": meta.source,
            "recorded_with_commit": meta.git_commit,
            "recorded_with_packages": dict(meta.package_versions),
            "audited_with": {
                "sffaudit": __version__,
                "commit": git_commit(),
                "packages": package_versions(),
            },
        },
        "run": {
            "policy": meta.policy,
            "policy_params": dict(meta.policy_params),
            "seed": meta.seed,
            "dt_s": meta.dt_s,
            "ego_id": meta.ego_id,
            "scenario": dict(meta.scenario),
            "steps_planned": planned,
            "steps_audited": int(log.states.n_steps),
            "complete": log.complete,
            "truncated": log.truncated,
            "interrupted": log.interrupted,
            "recovered_steps": log.recovered_steps,
        },
        "audit_config": dataclasses.asdict(config),
        "sff_config": dataclasses.asdict(sff_config),
        "sff_pairs": {
            **{k: int(v) for k, v in (pair_pruning or {}).items()},
            "bounds": {
                "pruned_reach_discs": "centres farther apart than both reach radii (stopping "
                "arc length + 2 |lateral offset| + half diagonal + 0.5 m slack each)",
                "pruned_reach_window": "stopping reaches within the window cannot close the "
                "gap between the bounding circles",
            },
        },
        "metrics": {name: m.to_dict() for name, m in metrics.items()},
        "collisions": [
            {
                "step": c.step,
                "t_s": c.t_s,
                "a_id": c.a_id,
                "b_id": c.b_id,
                "source": c.source,
                "geometric_class": c.geometric_class,
                "at_fault": list(c.at_fault),
                "basis": c.basis,
                "triggers": list(c.triggers),
                "verdict": c.verdict,
                "avoidability": [a.to_dict() for a in c.avoidability],
            }
            for c in collisions
        ],
        "at_fault_by_actor": {str(k): v for k, v in sorted(at_fault.items())},
        "consistency": {k: v for k, v in consistency.items() if k != "per_step"},
        "timings_s": dict(timings_s),
    }
