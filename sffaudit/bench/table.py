"""`sffaudit bench table`: the paper's experiment — policies x aggression levels x iterations —
every run recorded, every log audited, the table aggregated from the audit summaries.

Work units are whole runs (`sffaudit.bench.units`); results come back as small summary dicts
while logs stay on disk. Paired design: iteration i uses world seed `seed_base + i` for every
policy and level. Seeds: tuning and development below `units.EVAL_SEED_BASE` (50000; the
default base is 1000), the published table on `seed_base=50000`. Resumable: finished units are
not redone. Every published file is then written from runs.parquet (`sffaudit.bench.publish`).
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from sffaudit.bench.units import SEED_BASE, WorkUnit, run_unit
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
    seed_base: int = SEED_BASE,
    session: str = "",
    town: str = TOWNS[0],
) -> list[WorkUnit]:
    """The grid, validated. Ordered iteration-major so partial results cover every cell.
    Iteration i runs world seed `seed_base + i`; `session` stamps the units of one call.
    The `sff-predictor` row runs only the first `predictor_iterations` iterations when given
    (its policy costs ~30x more per step); every run is in the town preset `town`. Raises
    `ConfigError` for an empty or unknown policy or level list, a negative seed base or an
    unknown town, `InputFileError` for an unreadable predictor checkpoint: before any work."""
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
    if seed_base < 0:
        raise ConfigError(f"--seed-base must be >= 0, got {seed_base}.")
    if town not in TOWNS:
        raise ConfigError(f"unknown town {town!r}; choose from {', '.join(TOWNS)}.")
    if "sff-predictor" in policies and not predictor:
        raise ConfigError("the sff-predictor row needs --predictor PATH.")
    sha = checkpoint_sha256(predictor) if predictor else None
    code = git_commit()
    n_pred = iterations if predictor_iterations is None else min(predictor_iterations, iterations)
    return [
        WorkUnit(p, lv, i, steps, str(runs_dir), predictor, sha, code, seed_base, session, town)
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
    seed_base: int = SEED_BASE,
    readme: Path | None = None,
    town: str = TOWNS[0],
) -> str:
    """The whole benchmark: runs the grid (world seeds `seed_base + i`), writes runs.parquet and
    every published file into `out_dir` (`sffaudit.bench.publish`; with `readme`, its results
    block too) and returns a one-line summary."""
    from datetime import UTC, datetime

    from sffaudit.bench.publish import check_readme, publish
    from sffaudit.progress import progress_bar

    if readme is not None:
        check_readme(readme)  # a README without the results markers fails before any run

    policies = list(policies)
    if predictor and "sff-predictor" not in policies:
        policies.append("sff-predictor")
    out_dir = Path(out_dir)
    session = datetime.now(UTC).isoformat(timespec="milliseconds")
    units = make_units(
        iterations,
        steps,
        policies,
        list(levels),
        out_dir / "runs",
        predictor,
        predictor_iterations,
        seed_base,
        session,
        town,
    )
    t0 = time.perf_counter()
    with progress_bar(len(units), "bench table") as advance:
        rows = execute(
            units, backend=backend, workers=workers, address=address, on_done=lambda _row: advance()
        )
    wall_s = time.perf_counter() - t0
    df = pd.DataFrame(rows)
    paths = publish(df, out_dir, readme, with_runs=True)  # runs.parquet and its tables: one set
    return f"{len(rows)} runs in {wall_s:,.0f} s; table: {paths['table.md']}"
