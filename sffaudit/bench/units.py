"""A work unit of the benchmark grid: one whole run, recorded, audited and summarised.

`run_unit` is what every backend (`sffaudit.parallel`) calls; a unit is deterministic given
its seed, so the backends give identical rows. Resumable: a unit whose summary is on disk with the
same run key (`WorkUnit.key`: policy, level, seed, steps, code version and the predictor
checkpoint's SHA-256, everything that determines the run) is not redone; its log and summary are
written under temporary names and renamed when complete, so an interrupted bench never leaves a
half-written result that a later run would trust.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from sffaudit.errors import ConfigError
from sffaudit.log.names import TOWNS

SEED_BASE = 1000
"""Evaluation seeds: iteration i runs world seed SEED_BASE + i (tuning seeds stay below)."""


@dataclass(frozen=True)
class WorkUnit:
    """One run of the grid. `policy` may be "sff-predictor" (sff with learned claimed sets);
    `predictor_sha256` is the SHA-256 of its checkpoint file (None without one) and
    `code_version` the code's version (`sffaudit.provenance.git_commit`) when the grid was made;
    `town` the town preset (`simulator.presets`); iteration i runs world seed seed_base + i."""

    policy: str
    level: str
    iteration: int
    steps: int
    runs_dir: str
    predictor: str | None = None
    predictor_sha256: str | None = None
    code_version: str = ""
    town: str = TOWNS[0]
    seed_base: int = SEED_BASE

    @property
    def key(self) -> dict[str, Any]:
        """Everything that determines the run: a stored row is reused only if this matches."""
        return {
            "policy": self.policy,
            "level": self.level,
            "seed": self.seed,
            "steps": self.steps,
            "town": self.town,
            "code_version": self.code_version,
            "predictor_sha256": self.predictor_sha256 if self.policy == "sff-predictor" else None,
        }

    @property
    def seed(self) -> int:
        return self.seed_base + self.iteration

    @property
    def stem(self) -> str:
        return f"{self.policy}_{self.level}_{self.iteration:03d}"

    @property
    def summary_path(self) -> Path:
        return Path(self.runs_dir) / f"{self.stem}.summary.json"

    @property
    def log_path(self) -> Path:
        return Path(self.runs_dir) / f"{self.stem}.mcap"


def _policy_and_params(unit: WorkUnit) -> tuple[str, dict[str, Any]]:
    if unit.policy == "sff-predictor":
        if not unit.predictor:
            raise ConfigError("the sff-predictor row needs --predictor PATH.")
        return "sff", {"claimed_sets": "predictor", "predictor_path": unit.predictor}
    return unit.policy, {}


def run_unit(unit: WorkUnit) -> dict[str, Any]:
    """Record, audit, and summarise one run; returns the row of the runs table.

    Idempotent: returns the stored summary if it is already on disk for the same run key.
    """
    from sffaudit.audit import AuditConfig, audit
    from sffaudit.log import read
    from sffaudit.record import record_run

    done = _load_done(unit)
    if done is not None:
        return done
    policy, params = _policy_and_params(unit)
    Path(unit.runs_dir).mkdir(parents=True, exist_ok=True)
    partial = unit.log_path.with_suffix(".mcap.partial")
    t0 = time.perf_counter()
    rec = record_run(
        partial,
        policy=policy,
        aggression=unit.level,
        seed=unit.seed,
        steps=unit.steps,
        town=unit.town,
        force=True,
        policy_params=params,
    )
    os.replace(partial, unit.log_path)
    t1 = time.perf_counter()
    result = audit(read(unit.log_path), AuditConfig())
    t2 = time.perf_counter()
    row: dict[str, Any] = {
        **asdict(unit),
        **unit.key,
        "seed": unit.seed,
        "log": unit.log_path.name,
        "log_sha256": result.summary["identity"]["log_sha256"],
        "steps_recorded": rec.steps,
        "record_s": t1 - t0,
        "audit_s": t2 - t1,
        **{name: (m.value if m.valid else None) for name, m in result.metrics.items()},
    }
    tmp = unit.summary_path.with_suffix(".json.partial")
    tmp.write_text(json.dumps(row, allow_nan=False, default=str))
    os.replace(tmp, unit.summary_path)
    return row


def _load_done(unit: WorkUnit) -> dict[str, Any] | None:
    """The stored row of a finished unit, or None (missing, unreadable, or another run key: other
    steps, code version or predictor checkpoint)."""
    try:
        row = json.loads(unit.summary_path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(row, dict) or not unit.log_path.exists():
        return None
    if any(row.get(name, "missing") != value for name, value in unit.key.items()):
        return None
    return row
