"""Ctrl-C taken at a step boundary, never inside a compiled kernel.

Python raises `KeyboardInterrupt` at whatever bytecode runs when SIGINT arrives. In a loop that
calls numba kernels that can be the argument typing inside numba's dispatcher, and a
`KeyboardInterrupt` there crashed the process (SIGSEGV, about one Ctrl-C in three on the
recording loop) instead of closing the log. `deferred_sigint` swaps the SIGINT handler for one
that only sets a flag; the loop checks `requested` between steps and stops cleanly. A second
Ctrl-C before the loop has stopped raises `KeyboardInterrupt` at once (the user insists).

`sigint_blocked` holds SIGINT back (handed on when the block ends) around a few writes that
must happen together: a step's messages, a file's close, a lock's release.

`Interrupted` is a `KeyboardInterrupt` that says what the interrupted command kept (the CLI
prints it after "interrupted;"); a plain `KeyboardInterrupt` means nothing half-written was left.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType


@contextmanager
def sigint_blocked() -> Iterator[None]:
    """A SIGINT that arrives while the block runs is handed to the previous handler when it ends.

    On the main thread the Python handler is swapped for one that only remembers the signal
    (a thread mask would not do: the kernel hands a process signal to any thread, and Python
    then runs its handler on the main thread at once). Off the main thread, where handlers
    cannot be set, SIGINT is masked for the thread.
    """
    if threading.current_thread() is not threading.main_thread():
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            yield
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        return
    caught: list[FrameType | None] = []
    previous = signal.signal(signal.SIGINT, lambda _signum, frame: caught.append(frame))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if caught and callable(previous):
            previous(signal.SIGINT, caught[-1])  # may raise KeyboardInterrupt: now, after
        elif caught and previous == signal.SIG_DFL:
            os.kill(os.getpid(), signal.SIGINT)


_KEPT: list[str] = []  # what the last `Interrupted` of this process said it kept


class Interrupted(KeyboardInterrupt):
    """Ctrl-C, with one clause saying what was kept, e.g. "run.mcap is closed, marked
    interrupted after 812 steps, and readable". The clause is also remembered for `last_kept`,
    as click and typer turn a KeyboardInterrupt into an exit code and drop the exception."""

    def __init__(self, kept: str) -> None:
        super().__init__(kept)
        _KEPT[:] = [kept]


def last_kept() -> str:
    """The clause of the last `Interrupted` raised in this process ("" if none)."""
    return _KEPT[0] if _KEPT else ""


class StopRequest:
    """Whether Ctrl-C was pressed while the `deferred_sigint` block runs."""

    def __init__(self) -> None:
        self.requested = False

    def _on_sigint(self, signum: int, frame: FrameType | None) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True


@contextmanager
def deferred_sigint() -> Iterator[StopRequest]:
    """Within the block, SIGINT sets `StopRequest.requested` instead of raising.

    Off the main thread, or when SIGINT is not Python's default handler (ignored, or a caller's
    own handler), the handler is left alone and `requested` stays False.
    """
    stop = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    previous = signal.getsignal(signal.SIGINT)
    if previous is not signal.default_int_handler:
        yield stop
        return
    signal.signal(signal.SIGINT, stop._on_sigint)
    try:
        yield stop
    finally:
        signal.signal(signal.SIGINT, previous)
