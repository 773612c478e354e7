"""Run independent work units in parallel: a local process pool or a Ray cluster (a leaf every
part may import).

Both backends call the same module-level function on each unit and yield `(index, result)` as
units finish, so a caller can stream results to disk: the driver never holds more than one
result it has not yet handled, and each worker holds one unit at a time. Units are
deterministic given their inputs, so the backends give identical results.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, TypeVar

U = TypeVar("U")


def limit_threads() -> None:
    """One BLAS/torch thread per worker process: the parallelism is across units."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass


def _call_limited(fn: Callable[[U], Any], unit: U) -> Any:
    limit_threads()
    return fn(unit)


def run_local(
    fn: Callable[[U], Any], units: Sequence[U], *, workers: int = 0
) -> Iterator[tuple[int, Any]]:
    """`fn(unit)` for every unit on a pool of `workers` local processes (0 = all cores; 1 runs
    in this process), yielding `(index, result)` in completion order."""
    n = min(workers or os.cpu_count() or 1, max(len(units), 1))
    if n == 1:
        for i, unit in enumerate(units):
            yield i, _call_limited(fn, unit)
        return
    with ProcessPoolExecutor(max_workers=n) as pool:
        futures = {pool.submit(_call_limited, fn, u): i for i, u in enumerate(units)}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()


def run_ray(
    fn: Callable[[U], Any],
    units: Sequence[U],
    *,
    address: str | None = None,
    workers: int = 0,
) -> Iterator[tuple[int, Any]]:
    """`fn(unit)` for every unit as Ray tasks (one CPU each) on the cluster at `address`, or on
    a local Ray cluster of `workers` CPUs (0 = all cores) started here and shut down after;
    yields `(index, result)` in completion order."""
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
        remote = ray.remote(num_cpus=1)(_call_limited)
        refs = [remote.remote(fn, u) for u in units]
        index = {ref: i for i, ref in enumerate(refs)}
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                yield index[ref], ray.get(ref)
    finally:
        if started:
            ray.shutdown()


def run(
    fn: Callable[[U], Any],
    units: Sequence[U],
    *,
    backend: str = "local",
    workers: int = 0,
    address: str | None = None,
) -> Iterator[tuple[int, Any]]:
    """Dispatch to `run_local` or `run_ray` by `backend` ("local" | "ray")."""
    if backend == "ray":
        return run_ray(fn, units, address=address, workers=workers)
    return run_local(fn, units, workers=workers)
