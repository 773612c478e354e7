"""Ctrl-C inside `deferred_sigint` sets a flag instead of raising; a second one raises."""

from __future__ import annotations

import os
import signal
import threading

import pytest

from sffaudit.interrupt import deferred_sigint


def _ctrl_c() -> None:
    os.kill(os.getpid(), signal.SIGINT)


def test_first_ctrl_c_only_sets_the_flag_and_the_handler_is_restored() -> None:
    before = signal.getsignal(signal.SIGINT)
    assert before is signal.default_int_handler
    with deferred_sigint() as stop:
        assert stop.requested is False
        _ctrl_c()
        assert stop.requested is True
    assert signal.getsignal(signal.SIGINT) is before
    with pytest.raises(KeyboardInterrupt):
        _ctrl_c()


def test_a_second_ctrl_c_raises_at_once() -> None:
    with pytest.raises(KeyboardInterrupt), deferred_sigint():
        _ctrl_c()
        _ctrl_c()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_callers_own_handler_is_left_alone() -> None:
    seen: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: seen.append(signum))
    try:
        with deferred_sigint() as stop:
            _ctrl_c()
        assert seen == [signal.SIGINT] and stop.requested is False
    finally:
        signal.signal(signal.SIGINT, previous)


def test_off_the_main_thread_nothing_is_installed() -> None:
    handlers: list[object] = []

    def body() -> None:
        with deferred_sigint() as stop:
            handlers.append(signal.getsignal(signal.SIGINT))
            handlers.append(stop.requested)

    t = threading.Thread(target=body)
    t.start()
    t.join()
    assert handlers == [signal.default_int_handler, False]
