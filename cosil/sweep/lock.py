"""``DIR/.sweep/lock``: one sweep process per sweep directory."""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

from cosil.runs.atomic import RunDirError, open_nofollow
from cosil.runs.files import check_dir

__all__ = ["SweepLock"]


class SweepLock:
    """An exclusive ``flock`` on ``<DIR>/.sweep/lock``, released when its process exits however
    it exits; the file names the holder, for the message another sweep gets."""

    def __init__(self, out: Path) -> None:
        self.path = out / ".sweep" / "lock"
        self.fd: int | None = None

    def __enter__(self) -> SweepLock:
        check_dir(self.path.parent.parent)
        check_dir(self.path.parent, create=True)
        for name in ("logs", "results"):  # where jobs write: refused now, not mid-sweep
            if os.path.lexists(self.path.parent / name):
                check_dir(self.path.parent / name)
        fd = open_nofollow(self.path, os.O_RDWR | os.O_CREAT)  # a planted link is refused
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.read(fd, 200).decode(errors="replace").strip()
            os.close(fd)
            raise RunDirError(
                f"another sweep is working on {self.path.parent.parent} ({holder or 'unknown'}); "
                "wait for it or stop it first",
                self.path,
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()} on {os.uname().nodename}\n".encode())
        self.fd = fd
        return self

    def __exit__(self, *exc: object) -> None:
        if self.fd is not None:
            os.close(self.fd)
