"""Where work units run: a local process pool (default: all cores) or a Ray cluster.

Both call the same `run_unit`; a unit is deterministic given its seed, so the backends give
identical rows for the same grid.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from sffaudit.bench.units import WorkUnit, run_unit

OnDone = Callable[[dict[str, Any]], None] | None


def _limit_threads() -> None:
    """One BLAS/torch thread per worker process: the parallelism is across runs."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass


def _run_unit_limited(unit: WorkUnit) -> dict[str, Any]:
    _limit_threads()
    return run_unit(unit)


def run_local(
    units: list[WorkUnit], *, workers: int = 0, on_done: OnDone = None
) -> list[dict[str, Any]]:
    """Run on a local process pool of `workers` processes (0 = all cores)."""
    n = workers or os.cpu_count() or 1
    rows: list[dict[str, Any] | None] = [None] * len(units)
    if n == 1:
        for i, u in enumerate(units):
            rows[i] = _run_unit_limited(u)
            if on_done:
                on_done(rows[i])
        return rows  # type: ignore[return-value]
    with ProcessPoolExecutor(max_workers=n) as pool:
        futures = {pool.submit(_run_unit_limited, u): i for i, u in enumerate(units)}
        for fut in as_completed(futures):
            rows[futures[fut]] = fut.result()
            if on_done:
                on_done(rows[futures[fut]])
    return rows  # type: ignore[return-value]


def run_ray(
    units: list[WorkUnit], *, address: str | None = None, workers: int = 0, on_done: OnDone = None
) -> list[dict[str, Any]]:
    """Run on a Ray cluster at `address`, or on a local Ray cluster started here when None."""
    import ray

    started = False
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address:
            ray.init(address=address, **kwargs)
        else:
            ray.init(num_cpus=workers or os.cpu_count(), **kwargs)
            started = True
    try:
        remote = ray.remote(num_cpus=1)(_run_unit_limited)
        refs = [remote.remote(u) for u in units]
        index = {ref: i for i, ref in enumerate(refs)}
        rows: list[dict[str, Any] | None] = [None] * len(units)
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                rows[index[ref]] = ray.get(ref)
                if on_done:
                    on_done(rows[index[ref]])
        return rows  # type: ignore[return-value]
    finally:
        if started:
            ray.shutdown()
