"""Graceful stop on SIGINT/SIGTERM: finish the episode, checkpoint, exit cleanly.

The first SIGINT or SIGTERM only sets ``stop_requested``; the loop checks it at each episode
boundary, writes a checkpoint and returns. A second SIGINT (an impatient Ctrl-C) raises
``KeyboardInterrupt`` at once. Repeated SIGTERMs are ignored: schedulers follow SIGTERM with
SIGKILL after a grace period, and that is the escalation path there.

An exception raised at an arbitrary point can land inside a library's lock (a queue of the
TensorBoard writer's thread, say), and the cleanup that follows can then wait on it forever.
So the second SIGINT also arms a watchdog (``faulthandler``'s, a C thread that needs no Python
lock): if the cleanup has not ended (:meth:`GracefulStop.disarm`) ``ABORT_GRACE_S`` seconds
later, it prints every thread's stack and exits with status 1. That is no worse for the run
than a SIGKILL, which it survives. The watchdog is cancelled when the outermost
:func:`graceful_stop` ends (a notebook's kernel lives on); the ``cosil`` command then ends its
process at once, without the libraries' exit handlers, which such a lock can hang as well
(``cosil.cli.console``).
"""

from __future__ import annotations

import contextlib
import faulthandler
import os
import signal
import threading
from collections.abc import Iterator
from types import FrameType
from typing import Any

__all__ = ["ABORT_GRACE_S", "GracefulStop", "graceful_stop", "signal_exit_code"]

#: Seconds an aborted process (a second Ctrl-C) has to exit before the watchdog ends it.
ABORT_GRACE_S = 30.0


class GracefulStop:
    """Context manager installing SIGINT/SIGTERM handlers that request a stop.

    Must be entered in the main thread (Python only delivers signals there). The previous
    handlers are restored on exit. ``notify`` writes a one-line notice to stderr when a stop
    is requested (with ``os.write``, which is safe inside a signal handler).
    """

    def __init__(
        self, signals: tuple[int, ...] = (signal.SIGINT, signal.SIGTERM), *, notify: bool = True
    ) -> None:
        self.signals = tuple(signals)
        self.notify = notify
        self.stop_requested = False
        self.signal_name: str | None = None
        self._previous: dict[int, Any] = {}

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.stop_requested and signum == signal.SIGINT:
            faulthandler.dump_traceback_later(ABORT_GRACE_S, exit=True)
            raise KeyboardInterrupt
        if self.stop_requested:
            return
        self.stop_requested = True
        self.signal_name = signal.Signals(signum).name
        if self.notify:
            # Only a second SIGINT aborts: a batch job's SIGTERM is told nothing it cannot do.
            again = " (Ctrl-C again to abort now)" if signum == signal.SIGINT else ""
            msg = (
                f"\n{self.signal_name} received: stopping after this episode (or the design "
                f"choice or expert under way) and writing a checkpoint{again}\n"
            )
            with contextlib.suppress(OSError):
                os.write(2, msg.encode())

    @staticmethod
    def disarm() -> None:
        """The abort's cleanup is done: cancel the watchdog the second SIGINT armed (if any);
        the process, a notebook's kernel say, may live on."""
        faulthandler.cancel_dump_traceback_later()

    def request(self, reason: str = "requested") -> None:
        """Request a stop programmatically (same effect as the first signal)."""
        if not self.stop_requested:
            self.stop_requested = True
            self.signal_name = reason

    def __enter__(self) -> GracefulStop:
        if threading.current_thread() is not threading.main_thread():
            raise RuntimeError(
                "GracefulStop must be used in the main thread (signal handlers "
                "can only be installed there)"
            )
        for s in self.signals:
            self._previous[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for s, prev in self._previous.items():
            # None means the old handler was installed from C; the default is the best restore.
            signal.signal(s, prev if prev is not None else signal.SIG_DFL)
        self._previous.clear()


_installed: GracefulStop | None = None  # the one graceful_stop() installed, while it is


@contextlib.contextmanager
def graceful_stop() -> Iterator[GracefulStop]:
    """The process's :class:`GracefulStop`: the one installed already (a session inside
    ``train``, the shared bootstrap inside a run), else one installed for the block. A run
    holds it from before its directory says ``running`` to the end, so a signal in between
    (while it prepares or adopts the bootstrap) is a stop it acts on, never the default
    death that leaves ``running`` behind."""
    global _installed
    if _installed is not None:
        yield _installed
        return
    try:
        with GracefulStop() as stop:
            _installed = stop
            yield stop
    finally:
        _installed = None
        GracefulStop.disarm()  # an abort's cleanup ended: no watchdog for a process living on


def signal_exit_code(name: str | None) -> int:
    """128 + the number of the signal ``name`` (``SIGTERM``: 143), as a shell reports a process
    a signal ended; 1 for anything else."""
    return 128 + signal.Signals[name] if name in signal.Signals.__members__ else 1
