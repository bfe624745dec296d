"""GracefulStop: signals request a stop instead of killing the run."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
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
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)
            pytest.fail("second SIGINT did not interrupt")
        finally:
            stop.disarm()  # this process lives on: no watchdog
    err = capfd.readouterr().err
    assert "stopping after this episode" in err and "Ctrl-C again to abort now" in err
    assert signal.getsignal(signal.SIGINT) is before


def test_a_sigterm_notice_offers_no_ctrl_c(capfd) -> None:
    """A batch job's SIGTERM cannot be followed by a Ctrl-C: its notice does not offer one."""
    with GracefulStop() as stop:
        os.kill(os.getpid(), signal.SIGTERM)
        _wait_for(lambda: stop.stop_requested)
    err = capfd.readouterr().err
    assert "SIGTERM received: stopping after this episode" in err and "Ctrl-C" not in err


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


# A cleanup that never ends after the second SIGINT, as a KeyboardInterrupt raised inside a
# library's lock can leave one: the watchdog ends the process.
HANGING_ABORT = """
import os, signal, threading, time
from cosil.runs import signals
signals.ABORT_GRACE_S = 1.0
with signals.GracefulStop(notify=False) as stop:
    os.kill(os.getpid(), signal.SIGINT)
    while not stop.stop_requested:
        time.sleep(0.01)
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(10)
    except KeyboardInterrupt:
        threading.Event().wait()  # a lock that is never released
"""


def test_an_abort_whose_cleanup_hangs_is_ended_by_the_watchdog_with_every_stack() -> None:
    start = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-c", HANGING_ABORT], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 1 and time.monotonic() - start < 30
    assert "Timeout" in done.stderr and "most recent call first" in done.stderr


def test_an_aborted_run_does_not_wait_for_the_tensorboard_thread(tmp_path, monkeypatch) -> None:
    """A second Ctrl-C can land inside tensorboardX's queue, whose thread ``close`` then joins
    forever: an aborted run drops the writer instead (seen: a hang of minutes)."""
    from cosil.coadapt.loop import CoDesignRun
    from cosil.coadapt.presets import make_config
    from cosil.runs import metrics
    from cosil.runs.lifecycle import train
    from cosil.runs.rundir import RunDir

    calls = []
    monkeypatch.setattr(metrics.TBWriter, "close", lambda self: calls.append("close"))
    monkeypatch.setattr(metrics.TBWriter, "abandon", lambda self: calls.append("abandon"))

    def second_ctrl_c(self):
        raise KeyboardInterrupt

    monkeypatch.setattr(CoDesignRun, "run", second_ctrl_c)
    config = make_config("halfcheetah", "coadapt", "smoke", cache_dir=str(tmp_path / "c"))
    with pytest.raises(KeyboardInterrupt):
        train(config, tmp_path / "run", interactive=False)
    assert calls == ["abandon"]
    assert RunDir(tmp_path / "run").status == "stopped"


# `cosil train` aborted (the lifecycle's train raises the second Ctrl-C's KeyboardInterrupt),
# in a process where a library's exit handler would wait forever, as one can on a lock the
# interrupt left held.
ABORT_WITH_A_HANGING_EXIT = """
import atexit, sys, threading
import cosil.runs.lifecycle
from cosil.cli import console

def aborted(config, out, *args, **kwargs):
    raise KeyboardInterrupt

atexit.register(lambda: threading.Event().wait())
cosil.runs.lifecycle.train = aborted
sys.argv = ["cosil", "train", "halfcheetah", "--preset", "smoke", "--out", sys.argv[1]]
console()
"""


def test_the_cosil_command_ends_at_once_after_an_abort(tmp_path) -> None:
    done = subprocess.run(
        [sys.executable, "-c", ABORT_WITH_A_HANGING_EXIT, str(tmp_path / "run")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 128 + signal.SIGINT, done.stderr
    assert done.stderr.rstrip().endswith("cosil: aborted"), done.stderr


def test_main_returns_the_abort_status_in_a_process_that_lives_on(tmp_path, monkeypatch) -> None:
    import cosil.runs.lifecycle
    from cosil.cli import ABORTED, main

    def aborted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cosil.runs.lifecycle, "train", aborted)
    out = str(tmp_path / "run")
    assert main(["train", "halfcheetah", "--preset", "smoke", "--out", out]) == ABORTED
