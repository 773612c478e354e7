"""`sffaudit bench table`: the paper's experiment — policies x aggression levels x iterations —
every run recorded, every log audited, the table aggregated from the audit summaries.

Work units are whole runs (`run_unit`); results come back as small summary dicts while logs stay
on disk. Paired design: iteration i uses world seed `seed_base + i` for every policy and level.
Resumable: a unit whose summary is on disk (with the same steps) is not redone; a unit's log and
summary are written under temporary names and renamed when complete, so an interrupted bench never
leaves a half-written result that a later run would trust.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from sffaudit.errors import ConfigError

POLICIES = ("none", "autopilot", "rss", "sff")
LEVELS = ("no", "low", "intermediate", "high")
SEED_BASE = 1000


@dataclass(frozen=True)
class WorkUnit:
    """One run of the grid. `policy` may be "sff-predictor" (sff with learned claimed sets)."""

    policy: str
    level: str
    iteration: int
    steps: int
    runs_dir: str
    predictor: str | None = None

    @property
    def seed(self) -> int:
        return SEED_BASE + self.iteration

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

    Idempotent: returns the stored summary if it is already on disk for the same steps.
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
        force=True,
        policy_params=params,
    )
    os.replace(partial, unit.log_path)
    t1 = time.perf_counter()
    result = audit(read(unit.log_path), AuditConfig())
    t2 = time.perf_counter()
    row: dict[str, Any] = {
        **asdict(unit),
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
    """The stored row of a finished unit, or None (missing, unreadable, or other steps)."""
    try:
        row = json.loads(unit.summary_path.read_text())
    except (OSError, ValueError):
        return None
    if row.get("steps") != unit.steps or not unit.log_path.exists():
        return None
    return row


def make_units(
    iterations: int,
    steps: int,
    policies: Sequence[str],
    levels: Sequence[str],
    runs_dir: Path,
    predictor: str | None = None,
    predictor_iterations: int | None = None,
) -> list[WorkUnit]:
    """The grid, validated. Ordered iteration-major so partial results cover every cell.
    The `sff-predictor` row runs only the first `predictor_iterations` iterations when given
    (its policy costs ~30x more per step)."""
    known = set(POLICIES) | {"sff-predictor"}
    bad = [p for p in policies if p not in known]
    if bad:
        raise ConfigError(f"unknown policies {bad}; choose from {sorted(known)}.")
    bad = [lv for lv in levels if lv not in LEVELS]
    if bad:
        raise ConfigError(f"unknown aggression levels {bad}; choose from {list(LEVELS)}.")
    if iterations <= 0 or steps <= 0:
        raise ConfigError("--iterations and --steps must be positive.")
    n_pred = iterations if predictor_iterations is None else min(predictor_iterations, iterations)
    return [
        WorkUnit(p, lv, i, steps, str(runs_dir), predictor)
        for i in range(iterations)
        for lv in levels
        for p in policies
        if p != "sff-predictor" or i < n_pred
    ]


def execute(
    units: list[WorkUnit],
    *,
    backend: str = "local",
    workers: int = 0,
    address: str | None = None,
    on_done: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run the units on a local process pool or a Ray cluster; rows in the order of `units`."""
    if backend == "local":
        from sffaudit.bench.backends import run_local

        rows = run_local(units, workers=workers, on_done=on_done)
    elif backend == "ray":
        from sffaudit.bench.backends import run_ray

        rows = run_ray(units, address=address, workers=workers, on_done=on_done)
    else:
        raise ConfigError(f"--backend must be 'local' or 'ray', got {backend!r}.")
    return rows


def run_table(
    *,
    iterations: int = 50,
    steps: int = 5000,
    policies: Iterable[str] = POLICIES,
    levels: Iterable[str] = LEVELS,
    workers: int = 0,
    backend: str = "local",
    address: str | None = None,
    out_dir: Path = Path("reports/bench"),
    predictor: str | None = None,
    predictor_iterations: int | None = None,
    echo: Callable[[str], None] = print,
) -> str:
    """The whole benchmark; writes the table files into `out_dir` and returns a one-line summary."""
    from sffaudit.progress import progress_bar
    from sffaudit.report.bench_table import PAPER_TABLE1, write_bench_table

    policies = list(policies)
    if predictor and "sff-predictor" not in policies:
        policies.append("sff-predictor")
    out_dir = Path(out_dir)
    units = make_units(
        iterations, steps, policies, list(levels), out_dir / "runs", predictor, predictor_iterations
    )
    t0 = time.perf_counter()
    with progress_bar(len(units), "bench table") as advance:
        rows = execute(
            units, backend=backend, workers=workers, address=address, on_done=lambda _row: advance()
        )
    wall_s = time.perf_counter() - t0
    df = pd.DataFrame(rows)
    out_dir.mkdir(parents=True, exist_ok=True)
    df.to_parquet(out_dir / "runs.parquet", index=False)
    paths = write_bench_table(df, out_dir, PAPER_TABLE1)
    meta = {
        "iterations": iterations,
        "steps": steps,
        "policies": policies,
        "levels": list(levels),
        "backend": backend,
        "workers": workers,
        "wall_s": wall_s,
        "runs": len(rows),
        "record_s_total": float(df["record_s"].sum()),
        "audit_s_total": float(df["audit_s"].sum()),
    }
    (out_dir / "bench_meta.json").write_text(json.dumps(meta, indent=2))
    return f"{len(rows)} runs in {wall_s:,.0f} s; table: {paths['table.md']}"
