"""Progress bars with ETA for long work (rich; silent when stderr is not a terminal), the
first-run check of numba's kernel cache, and a clock of numba's compile time (so that speed
figures can leave it out)."""

from __future__ import annotations

import importlib
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

COMPILE_NOTICE = "compiling kernels (once, about a minute)..."

_CLOCK: list[Any] = []  # the process's one compile-time listener, registered on first use


def compile_seconds() -> float:
    """Seconds numba has spent preparing kernels in this process since the first call of this
    function: compiling them, and loading or saving them in its cache (the `numba:compiler_lock`
    events, which bracket exactly that; a nested hold counts once). 0.0 without numba's event API.

    numba is imported by name: this file defines no kernel, and a plain import statement would
    put it among `sffaudit.jit.kernel_sources`, so that editing it would recompile them all."""
    if not _CLOCK:
        try:
            event = importlib.import_module("numba.core.event")
        except ImportError:
            return 0.0

        class _Clock(event.Listener):  # type: ignore[name-defined, misc]
            def __init__(self) -> None:
                self.depth, self.total_s, self.since = 0, 0.0, 0.0

            def on_start(self, _event: Any) -> None:
                if self.depth == 0:
                    self.since = time.perf_counter()
                self.depth += 1

            def on_end(self, _event: Any) -> None:
                self.depth -= 1
                if self.depth == 0:
                    self.total_s += time.perf_counter() - self.since

        _CLOCK.append(_Clock())
        event.register("numba:compiler_lock", _CLOCK[0])
    clock = _CLOCK[0]
    running = time.perf_counter() - clock.since if clock.depth else 0.0
    return clock.total_s + running


def kernels_cold() -> bool:
    """True when numba's cache folder for this version of the sources holds no compiled kernel
    (no `*.nbi` index file), i.e. the next run compiles every kernel it calls."""
    from sffaudit.jit import cache_dir

    try:
        return next(cache_dir().rglob("*.nbi"), None) is None
    except OSError:
        return False


def _ignore(*_args: Any, **_kwargs: Any) -> None:
    """The update function of a progress bar that is not shown."""


@contextmanager
def progress_bar(total: int | None, description: str) -> Iterator[Callable[..., None]]:
    """Yields `update(done=None, total=None, description=None)`: with no argument it advances
    by one; with `done` it sets the position (and the total, when given); `description`
    renames the task (a stage name). Shows done/total, elapsed and remaining time; with
    `total=None` a pulsing bar and the elapsed time."""
    if not sys.stderr.isatty():  # no bar at all (a disabled rich bar may still print a newline)
        yield _ignore
        return
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    bar = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("eta"),
        TimeRemainingColumn(),
        transient=True,
    )
    with bar:
        task = bar.add_task(description, total=total)

        def update(
            done: int | None = None, total_: int | None = None, description: str | None = None
        ) -> None:
            if description is not None:
                bar.update(task, description=description)
            if done is None:
                if description is None:
                    bar.advance(task)
            else:
                bar.update(task, completed=done, total=total_)

        yield update


@contextmanager
def stage(description: str) -> Iterator[None]:
    """A spinner with the elapsed time around one long call that reports no progress of its
    own (silent when stderr is not a terminal)."""
    if not sys.stderr.isatty():
        yield
        return
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    spinner = Progress(
        SpinnerColumn(),
        TextColumn("[bold]{task.description}"),
        TimeElapsedColumn(),
        transient=True,
    )
    with spinner:
        spinner.add_task(description, total=None)
        yield
