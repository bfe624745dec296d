"""The one-writer lock of a run directory: an exclusive ``flock`` on ``<run>/.lock``, and who
holds it (read from the kernel's lock table, without taking the lock)."""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
from pathlib import Path

from cosil.runs.atomic import RunDirError, describe_os_error, open_nofollow

__all__ = ["LOCK_NAME", "WriterLock", "is_written", "writer_pid"]

LOCK_NAME = ".lock"


class WriterLock:
    """An exclusive ``flock`` on ``<run>/.lock``, released on ``release()`` or process exit.

    ``announce``: write this process's PID into the file at once; else only on
    :meth:`announce`, so that a writer which decides to change nothing leaves the file as it
    was (and removes it again if it created it: see :meth:`release`)."""

    def __init__(self, run_path: Path, *, announce: bool = True) -> None:
        self.path, self.announced = run_path / LOCK_NAME, False
        while True:
            self.fd, self.created = _open_lock_file(self.path)
            try:
                fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                error = self._held_elsewhere(run_path, exc)
                os.close(self.fd)
                raise error from None
            if _names(self.path, self.fd):
                break
            os.close(self.fd)  # removed by a holder that changed nothing: lock the new file
        if announce:
            self.announce()

    def _held_elsewhere(self, run_path: Path, exc: OSError) -> RunDirError:
        if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
            return RunDirError(f"cannot lock {self.path}: {describe_os_error(exc)}", self.path)
        # the kernel's word first: the file may still hold the PID of the run's last writer
        holder = writer_pid(run_path) or (
            os.pread(self.fd, 32, 0).decode(errors="replace").strip() or "unknown"
        )
        return RunDirError(
            f"run directory {run_path} is being written by another cosil process "
            f"(PID {holder}); one writer per run directory: wait for it or stop it",
            run_path,
        )

    def announce(self) -> None:
        """Write this process's PID into the lock file (the holder a second writer is told)."""
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, f"{os.getpid()}\n".encode(), 0)
        self.announced = True

    def release(self) -> None:
        if self.fd >= 0:
            if self.created and not self.announced:
                # Still held, so no writer can be using this file; one that opened it meanwhile
                # sees that the name has gone once it locks (see __init__) and locks anew.
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(self.path)
            os.close(self.fd)  # closing the descriptor drops the flock
            self.fd = -1


def _open_lock_file(path: Path) -> tuple[int, bool]:
    """A descriptor of ``path`` (never through a link) and whether this call created it."""
    while True:
        try:
            return open_nofollow(path, os.O_RDWR | os.O_CREAT | os.O_EXCL), True
        except RunDirError as exc:
            if exc.errno != errno.EEXIST:
                raise
        try:
            return open_nofollow(path, os.O_RDWR), False
        except RunDirError as exc:
            if exc.errno != errno.ENOENT:  # removed since: create it
                raise


def _names(path: Path, fd: int) -> bool:
    """Whether ``path`` still names the file open as ``fd``."""
    with contextlib.suppress(FileNotFoundError):
        st, info = os.stat(path, follow_symlinks=False), os.fstat(fd)
        return (st.st_dev, st.st_ino) == (info.st_dev, info.st_ino)
    return False


def writer_pid(run_path: Path) -> int | None:
    """The PID of the process writing the run now (it holds ``<run>/.lock``), else None.

    Read from the kernel's table of locks (Linux ``/proc/locks``) without touching the lock,
    so that asking can never make a starting writer fail; None where that table is missing.
    """
    try:
        st = os.stat(run_path / LOCK_NAME, follow_symlinks=False)
        with open("/proc/locks", encoding="ascii") as f:
            table = f.read()
    except OSError:
        return None
    here = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    for line in table.splitlines():
        fields = line.split()  # "1: FLOCK ADVISORY WRITE 7533 08:01:1234 0 EOF"; "->" waits
        if len(fields) >= 6 and fields[1] == "FLOCK" and fields[5] == here:
            return int(fields[4])
    return None


def is_written(run_path: Path) -> bool | None:
    """Whether a process of this machine writes the run now (holds its lock); None where this
    machine cannot tell (no readable ``/proc/locks``). A writer on another machine sharing the
    folder is not seen: ask only about runs this machine wrote last."""
    try:
        open("/proc/locks", encoding="ascii").close()
    except OSError:
        return None
    return writer_pid(run_path) is not None
