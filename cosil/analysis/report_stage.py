"""Where ``build_report`` writes: a hidden folder inside ``--out`` whose files become the
report only once every one of them is written. A report cut short (a full disk, an error)
leaves the report already in ``--out`` as it was, never part old and part new, and leaves no
half-written file behind."""

from __future__ import annotations

import contextlib
import errno
import os
import re
import shutil
import socket
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path

from cosil.runs.atomic import RunDirError, describe_os_error, fsync_dir
from cosil.runs.files import HeldDir

__all__ = ["DISK_FULL", "disk_full", "staged"]

#: The errors of a disk that has no room left: no figure or video of the report can be written.
DISK_FULL = (errno.ENOSPC, errno.EDQUOT)

#: A clip replaces the stale clip of the other format (the page must not show an old video).
_OTHER_CLIP = {"-best.mp4": "-best.gif", "-best.gif": "-best.mp4"}


def disk_full(exc: BaseException) -> bool:
    """Whether ``exc`` is a write that failed for want of space (a real failure of the report,
    not one figure's: nothing else can be written either)."""
    return isinstance(exc, RunDirError) and exc.errno in DISK_FULL


@contextlib.contextmanager
def staged(out: Path) -> Iterator[Path]:
    """A fresh hidden folder in ``out`` (created if missing; a link under its name is refused)
    to write the report into. When the body ends its files are moved into ``out``, the page
    last; if the body raises, the folder is removed and ``out`` is left as it was."""
    held = HeldDir(out, create=True)
    try:
        _remove_abandoned(out, held.check())
        try:
            stage = Path(tempfile.mkdtemp(prefix=f"{_stage_prefix()}{os.getpid()}-", dir=out))
        except OSError as exc:
            why = describe_os_error(exc)
            raise RunDirError(
                f"cannot write the report into {out}: {why}", out, exc.errno
            ) from None
        try:
            yield stage
            _commit(stage, out, held)
        except RunDirError as exc:
            raise _named_in_out(exc, stage, out) from None
        finally:
            shutil.rmtree(stage, ignore_errors=True)
    finally:
        held.close()


def _stage_prefix() -> str:
    return f".report-{re.sub(r'[^A-Za-z0-9.-]', '_', socket.gethostname())}-"


def _remove_abandoned(out: Path, fd: int) -> None:
    """Remove the stages of reports into ``out`` killed before they could (SIGKILL): those of
    this host whose process is gone. A live report's stage, another host's, or anything else
    under such a name that is not a plain folder is left alone."""
    pattern = re.compile(re.escape(_stage_prefix()) + r"(\d+)-\w+")
    for name in os.listdir(fd):
        match = pattern.fullmatch(name)
        if match is None or _alive(int(match.group(1))):
            continue
        with contextlib.suppress(OSError):
            if stat.S_ISDIR(os.stat(name, dir_fd=fd, follow_symlinks=False).st_mode):
                shutil.rmtree(name, dir_fd=fd)  # descriptor-based: never follows a link


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True  # another user's process, or no pid at all: not ours to judge
    return True


def _commit(stage: Path, out: Path, held: HeldDir) -> None:
    """Move every file of ``stage`` into ``out`` (index.html last, so the page appears only
    with what it shows in place), refusing first a folder in the way of any of them."""
    names = sorted(os.listdir(stage), key=lambda name: (name == "index.html", name))
    fd = held.check()
    for name in names:
        with contextlib.suppress(FileNotFoundError):
            if stat.S_ISDIR(os.stat(name, dir_fd=fd, follow_symlinks=False).st_mode):
                raise RunDirError(
                    f"{out / name} is a directory; the report writes a file of that name "
                    "(move it away, or choose another --out)",
                    out / name,
                )
    for name in names:
        try:
            os.replace(stage / name, name, dst_dir_fd=fd)  # a link there is replaced, not followed
        except OSError as exc:
            why = describe_os_error(exc)
            raise RunDirError(f"cannot write {out / name}: {why}", out / name, exc.errno) from None
        for ours, other in _OTHER_CLIP.items():
            if name.endswith(ours):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(name[: -len(ours)] + other, dir_fd=fd)
    fsync_dir(out)


def _named_in_out(exc: RunDirError, stage: Path, out: Path) -> RunDirError:
    """``exc`` naming the file of ``out`` it was writing, not the stage's; a full disk's says
    so and that the report already there is left as it was."""
    where = exc.path or out
    with contextlib.suppress(ValueError):
        where = out / where.relative_to(stage)
    if not disk_full(exc):
        return RunDirError(str(exc).replace(f"{stage}{os.sep}", f"{out}{os.sep}"), where, exc.errno)
    why = describe_os_error(OSError(exc.errno, ""))
    return RunDirError(
        f"cannot write {where}: {why}; nothing in {out} was changed (free some space, then "
        "run cosil report again)",
        where,
        exc.errno,
    )
