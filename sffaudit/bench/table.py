"""`sffaudit bench table`: the paper's experiment — policies x aggression levels x iterations —
every run recorded, every log audited, the table aggregated from the audit summaries.

Work units are whole runs (`sffaudit.bench.units`); results come back as small summary dicts
while logs stay on disk. Paired design: iteration i uses world seed `SEED_BASE + i` for every
policy and level. Resumable: finished units are not redone.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from sffaudit import atomic
from sffaudit.bench.units import WorkUnit, run_unit
from sffaudit.errors import ConfigError, InputFileError
from sffaudit.log.names import LEVELS, POLICIES, TOWNS
from sffaudit.provenance import git_commit


def checkpoint_sha256(path: str | Path) -> str:
    """SHA-256 of a predictor checkpoint file; `InputFileError` if it cannot be read."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
    except OSError as exc:
        raise InputFileError(
            f"predictor checkpoint {path} cannot be read ({exc.strerror or exc}); "
            "pass an existing .pt file with --predictor."
        ) from None
    return digest.hexdigest()


def make_units(
    iterations: int,
    steps: int,
    policies: Sequence[str],
    levels: Sequence[str],
    runs_dir: Path,
    predictor: str | None = None,
    predictor_iterations: int | None = None,
    town: str = TOWNS[0],
) -> list[WorkUnit]:
    """The grid, validated. Ordered iteration-major so partial results cover every cell.
    The `sff-predictor` row runs only the first `predictor_iterations` iterations when given
    (its policy costs ~30x more per step); every run is in the town preset `town`. Raises
    `ConfigError` for an empty or unknown policy or level list or an unknown town,
    `InputFileError` for an unreadable predictor checkpoint: before any work."""
    if not policies or not levels:
        raise ConfigError("--policies and --levels must each name at least one entry.")
    known = set(POLICIES) | {"sff-predictor"}
    bad = [p for p in policies if p not in known]
    if bad:
        raise ConfigError(f"unknown policies {bad}; choose from {sorted(known)}.")
    bad = [lv for lv in levels if lv not in LEVELS]
    if bad:
        raise ConfigError(f"unknown aggression levels {bad}; choose from {list(LEVELS)}.")
    if iterations <= 0 or steps <= 0:
        raise ConfigError("--iterations and --steps must be positive.")
    if town not in TOWNS:
        raise ConfigError(f"unknown town {town!r}; choose from {', '.join(TOWNS)}.")
    if "sff-predictor" in policies and not predictor:
        raise ConfigError("the sff-predictor row needs --predictor PATH.")
    sha = checkpoint_sha256(predictor) if predictor else None
    code = git_commit()
    n_pred = iterations if predictor_iterations is None else min(predictor_iterations, iterations)
    return [
        WorkUnit(p, lv, i, steps, str(runs_dir), predictor, sha, code, town=town)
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
    """Run the units on a local process pool or a Ray cluster (`sffaudit.parallel`, one
    `run_unit` per unit; a unit is deterministic given its seed, so the backends give identical
    rows); rows in the order of `units`, `on_done(row)` as each finishes."""
    from sffaudit.parallel import run

    if backend not in ("local", "ray"):
        raise ConfigError(f"--backend must be 'local' or 'ray', got {backend!r}.")
    rows: list[dict[str, Any] | None] = [None] * len(units)
    for i, row in run(run_unit, units, backend=backend, workers=workers, address=address):
        rows[i] = row
        if on_done:
            on_done(row)
    return rows  # type: ignore[return-value]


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
    town: str = TOWNS[0],
) -> str:
    """The whole benchmark; writes the table files into `out_dir` and returns a one-line summary."""
    from sffaudit.progress import progress_bar
    from sffaudit.report.bench_table import PAPER_TABLE1, write_bench_table

    policies = list(policies)
    if predictor and "sff-predictor" not in policies:
        policies.append("sff-predictor")
    out_dir = Path(out_dir)
    units = make_units(
        iterations, steps, policies, list(levels), out_dir / "runs", predictor,
        predictor_iterations, town,
    )
    t0 = time.perf_counter()
    with progress_bar(len(units), "bench table") as advance:
        rows = execute(
            units, backend=backend, workers=workers, address=address, on_done=lambda _row: advance()
        )
    wall_s = time.perf_counter() - t0
    df = pd.DataFrame(rows)
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic.write_with(out_dir / "runs.parquet", lambda tmp: df.to_parquet(tmp, index=False))
    paths = write_bench_table(df, out_dir, PAPER_TABLE1)
    meta = {
        "iterations": iterations,
        "steps": steps,
        "policies": policies,
        "levels": list(levels),
        "town": town,
        "backend": backend,
        "workers": workers,
        "wall_s": wall_s,
        "runs": len(rows),
        "record_s_total": float(df["record_s"].sum()),
        "audit_s_total": float(df["audit_s"].sum()),
        "code_version": units[0].code_version,
        "predictor": predictor,
        "predictor_sha256": units[0].predictor_sha256,
    }
    atomic.write_text(out_dir / "bench_meta.json", json.dumps(meta, indent=2) + "\n")
    return f"{len(rows)} runs in {wall_s:,.0f} s; table: {paths['table.md']}"
