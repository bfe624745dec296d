"""GracefulStop: signals request a stop instead of killing the run."""

from __future__ import annotations

import os
import signal
import time

import pytest

from cosil.runs.signals import GracefulStop


def _wait_for(flag, timeout: float = 2.0) -> None:
    end = time.monotonic() + timeout
    while not flag() and time.monotonic() < end:
        time.sleep(0.01)  # signal handlers run between bytecodes of the main thread


def test_sigterm_sets_flag_and_does_not_kill() -> None:
    before_term = signal.getsignal(signal.SIGTERM)
    before_int = signal.getsignal(signal.SIGINT)
    with GracefulStop(notify=False) as stop:
        assert not stop.stop_requested
        os.kill(os.getpid(), signal.SIGTERM)
        _wait_for(lambda: stop.stop_requested)
        assert stop.stop_requested and stop.signal_name == "SIGTERM"
        os.kill(os.getpid(), signal.SIGTERM)  # repeated SIGTERM: still alive
        time.sleep(0.05)
    assert signal.getsignal(signal.SIGTERM) is before_term
    assert signal.getsignal(signal.SIGINT) is before_int


def test_second_sigint_raises_keyboard_interrupt(capfd) -> None:
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt), GracefulStop() as stop:
        os.kill(os.getpid(), signal.SIGINT)
        _wait_for(lambda: stop.stop_requested)
        assert stop.signal_name == "SIGINT"
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1.0)
        pytest.fail("second SIGINT did not interrupt")
    assert "stopping after this episode" in capfd.readouterr().err
    assert signal.getsignal(signal.SIGINT) is before


def test_request_and_thread_check() -> None:
    import threading

    with GracefulStop(notify=False) as stop:
        stop.request("time limit")
        assert stop.stop_requested and stop.signal_name == "time limit"
    errors = []

    def in_thread() -> None:
        try:
            GracefulStop().__enter__()
        except RuntimeError as exc:
            errors.append(str(exc))

    t = threading.Thread(target=in_thread)
    t.start()
    t.join()
    assert errors and "main thread" in errors[0]
