"""Audit a fleet: many logs in one command, on a local process pool or on Ray.

    sffaudit audit PATH... -o OUT [--workers N] [--backend local|ray] [--address A]

Each log (a file, every `*.mcap` below a folder, or a glob's matches) is a work unit
(`fleet.units`): its report goes to `OUT/logs/<name>/` as for a single audit, keyed by the
log's SHA-256, the audit configuration and the code version, so a resumed run never redoes a
finished unit and never trusts a half-written one. Workers write their results to disk and
return small records; the driver then writes the fleet tables (`fleet.tables`: fleet,
triggers, collisions, moments as parquet), `fleet.html` (`fleet.html`) and `fleet_run.json`
(what ran where, how long, peak memory per worker). The tables depend only on the logs, the
configuration and the code: the same on both backends and across resumes.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sffaudit.atomic import write_text
from sffaudit.fleet import tables as fleet_tables
from sffaudit.fleet.units import FleetUnit, audit_unit, code_version, discover, plan


@dataclass(frozen=True)
class FleetResult:
    """What a fleet audit did: the tables (name -> DataFrame), the failed units' records, the
    paths written, and `meta` (the content of fleet_run.json)."""

    tables: dict[str, Any]
    failures: list[dict[str, Any]]
    paths: dict[str, Path]
    meta: dict[str, Any]

    def one_line(self) -> str:
        m = self.meta
        return (
            f"fleet: {m['units_ok']} of {m['units']} logs audited ({m['units_resumed']} reused, "
            f"{m['units_failed']} failed), {m['collisions']} collisions, {m['triggers']} "
            f"triggering conditions, {m['logs_per_minute']:.1f} logs/min"
        )


def _worker_peaks(records: Sequence[dict[str, Any]]) -> dict[str, float]:
    """Peak RSS [MB] per worker process (the largest a worker reported over its units)."""
    peaks: dict[str, float] = {}
    for rec in records:
        pid = str(rec.get("pid", "?"))
        peaks[pid] = max(peaks.get(pid, 0.0), float(rec.get("peak_rss_mb", 0.0)))
    return peaks


def _run_unit(unit: FleetUnit) -> dict[str, Any]:
    """`audit_unit` plus the worker's pid (module level, so process pools can pickle it)."""
    return {**audit_unit(unit), "pid": os.getpid()}


def run_fleet(
    paths: Sequence[str | Path],
    out: Path,
    config: Any,
    *,
    workers: int = 0,
    backend: str = "local",
    address: str | None = None,
    rrd: bool = True,
    on_progress: Callable[[int, int, dict[str, Any]], None] | None = None,
) -> FleetResult:
    """Audit every log under `paths` into `out` (see the module docstring). config: an
    `AuditConfig`. on_progress(done, total, record) is called as each unit finishes."""
    from sffaudit.fleet.html import render_fleet_html
    from sffaudit.parallel import run

    logs = discover(paths)
    out.mkdir(parents=True, exist_ok=True)
    units = plan(logs, out, config, rrd=rrd)
    t0 = time.perf_counter()
    records: list[dict[str, Any] | None] = [None] * len(units)
    for done, (i, rec) in enumerate(
        run(_run_unit, units, backend=backend, workers=workers, address=address), start=1
    ):
        records[i] = rec
        if on_progress:
            on_progress(done, len(units), rec)
    wall_s = time.perf_counter() - t0
    finished = [r for r in records if r is not None]
    failures = [r for r in finished if r["status"] != "ok"]
    tables = fleet_tables.build(finished)
    paths_out = fleet_tables.write(tables, out)
    fresh = [r for r in finished if not r.get("resumed")]
    meta = {
        "units": len(units),
        "units_ok": len(finished) - len(failures),
        "units_failed": len(failures),
        "units_resumed": sum(1 for r in finished if r.get("resumed")),
        "collisions": len(tables["collisions"]),
        "triggers": len(tables["triggers"]),
        "backend": backend,
        "workers": workers or os.cpu_count(),
        "wall_s": round(wall_s, 3),
        "audit_cpu_s": round(sum(float(r.get("cpu_s", 0.0)) for r in fresh), 3),
        "logs_per_minute": round(len(fresh) / wall_s * 60.0, 2) if fresh and wall_s > 0 else 0.0,
        "peak_rss_mb_per_worker": {k: round(v, 1) for k, v in _worker_peaks(finished).items()},
        "code": code_version(),
        "audit_config": units[0].config if units else {},
    }
    html_meta = {
        k: v for k, v in meta.items() if k not in ("peak_rss_mb_per_worker", "audit_config")
    }
    html_meta["peak RSS per worker [MB]"] = max(meta["peak_rss_mb_per_worker"].values(), default=0)
    paths_out["fleet.html"] = write_text(
        out / "fleet.html", render_fleet_html(tables, failures, html_meta)
    )
    paths_out["fleet_run.json"] = write_text(
        out / "fleet_run.json", json.dumps({**meta, "failures": failures}, indent=2, default=str)
    )
    return FleetResult(tables=tables, failures=failures, paths=paths_out, meta=meta)
