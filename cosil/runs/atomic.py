"""Crash-safe file writes.

A file written here is either the complete old version or the complete new version, never a
mix: data goes to a temporary file in the same directory, is flushed and fsynced, renamed over
the target with ``os.replace`` (atomic on POSIX), and the directory is fsynced so the rename
itself survives a power cut. On failure the temporary file is removed and a ``RunDirError``
names the path and the cause in plain words.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import secrets
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

__all__ = [
    "RunDirError",
    "atomic_write",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "describe_os_error",
    "ensure_dir",
    "fsync_dir",
    "open_nofollow",
    "TMP_SUFFIX",
]

#: Suffix of in-flight temporary files; readers must ignore files ending with it.
TMP_SUFFIX = ".tmp"

_PLAIN_CAUSES = {
    errno.ENOSPC: "disk full (no space left on device)",
    errno.EDQUOT: "disk quota exceeded",
    errno.EACCES: "permission denied",
    errno.EPERM: "permission denied (operation not permitted)",
    errno.EROFS: "read-only file system",
    errno.ENOENT: "directory does not exist",  # a write's cause; a reader says "no such file"
    errno.ENOTDIR: "a parent path is not a directory",
    errno.EIO: "input/output error (failing disk or network file system)",
    errno.EISDIR: "the target is a directory",
}


class RunDirError(RuntimeError):
    """A run-directory file could not be written or read; the message says which and why."""

    def __init__(
        self, message: str, path: str | os.PathLike[str] | None = None, errno_: int | None = None
    ) -> None:
        super().__init__(message)
        self.path = None if path is None else Path(path)
        self.errno = errno_


def describe_os_error(exc: OSError) -> str:
    """Plain-words cause of an OSError ("disk full", "permission denied", ...)."""
    if exc.errno in _PLAIN_CAUSES:
        return _PLAIN_CAUSES[exc.errno]
    return exc.strerror or str(exc)


def _error(action: str, path: Path, exc: OSError) -> RunDirError:
    return RunDirError(f"cannot {action} {path}: {describe_os_error(exc)}", path, exc.errno)


def ensure_dir(directory: str | os.PathLike[str]) -> Path:
    """``directory`` (and its parents) created if missing, or a RunDirError saying why not."""
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _error("create", directory, exc) from exc
    return directory


def open_nofollow(path: str | os.PathLike[str], flags: int, mode: int = 0o644) -> int:
    """``os.open`` that refuses a symbolic link at ``path`` (a planted ``log.txt -> ~/.bashrc``
    must not be written through), and anything but a regular file of one name (a FIFO, a hard
    link shared with another run); returns the file descriptor."""
    path = Path(path)
    try:
        fd = os.open(path, flags | os.O_NOFOLLOW | os.O_CLOEXEC | os.O_NONBLOCK, mode)
    except OSError as exc:
        if exc.errno == errno.ELOOP or path.is_symlink():
            raise RunDirError(
                f"{path} is a symbolic link; cosil never writes through links "
                "(remove it, or copy the run without links)",
                path,
                exc.errno,
            ) from exc
        if exc.errno == errno.ENXIO:  # a FIFO no process reads, opened to write
            raise RunDirError(
                f"{path} is not a regular file (a FIFO); cosil writes only files of its own",
                path,
                exc.errno,
            ) from exc
        raise _error("open", path, exc) from exc
    info = os.fstat(fd)
    if not stat.S_ISREG(info.st_mode) or info.st_nlink > 1:
        os.close(fd)
        what = "not a regular file" if not stat.S_ISREG(info.st_mode) else "a hard link"
        raise RunDirError(
            f"{path} is {what} ({info.st_nlink} names); cosil writes only files of its own "
            "(copy the run without links, e.g. cp -r, not cp -al)",
            path,
        )
    os.set_blocking(fd, True)
    return fd


def fsync_dir(directory: str | os.PathLike[str]) -> None:
    """fsync a directory so that renames and new files in it are durable."""
    fd = os.open(directory, os.O_RDONLY)
    try:
        _fsync_fd(fd)
    finally:
        os.close(fd)


def _fsync_fd(fd: int) -> None:
    try:
        os.fsync(fd)
    except OSError as exc:
        # Some file systems (and some network mounts) cannot fsync a directory; that is not
        # a failed write, so only real errors propagate.
        if exc.errno not in (errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EBADF):
            raise


def atomic_write(
    path: str | os.PathLike[str],
    writer: Callable[[BinaryIO], Any],
    *,
    mode: int = 0o644,
    dir_fd: int | None = None,
) -> Any:
    """Atomically create/replace ``path`` with what ``writer(f)`` writes to binary file ``f``.

    Returns what ``writer`` returns (e.g. a checksum computed while streaming). Raises
    ``RunDirError`` for OS errors; any other exception from ``writer`` propagates unchanged.
    Either way no temporary file is left behind and an existing ``path`` is untouched.
    ``dir_fd``: a descriptor of the directory to write in (``path``'s name is used, its
    directory is not looked up again: a link swapped in for it is never written through).
    """
    path = Path(path)
    if dir_fd is not None:
        return _atomic_write_at(dir_fd, path, writer, mode)
    directory = path.parent
    try:
        fd, tmp_name = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=TMP_SUFFIX)
    except OSError as exc:
        raise _error("create a file in", directory, exc) from exc
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "wb") as f:
            os.fchmod(f.fileno(), mode)  # mkstemp's 0600 would hide run files from the group
            result = writer(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        fsync_dir(directory)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError):
            raise _error("write", path, exc) from exc
        raise
    return result


def _atomic_write_at(dir_fd: int, path: Path, writer: Callable[[BinaryIO], Any], mode: int) -> Any:
    """:func:`atomic_write` inside the directory held open as ``dir_fd``."""
    tmp = f".{path.name}.{secrets.token_hex(6)}{TMP_SUFFIX}"
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC
    try:
        fd = os.open(tmp, flags, 0o600, dir_fd=dir_fd)
    except OSError as exc:
        raise _error("create a file in", path.parent, exc) from exc
    try:
        with os.fdopen(fd, "wb") as f:
            os.fchmod(f.fileno(), mode)
            result = writer(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path.name, src_dir_fd=dir_fd, dst_dir_fd=dir_fd)
        _fsync_fd(dir_fd)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp, dir_fd=dir_fd)
        if isinstance(exc, OSError):
            raise _error("write", path, exc) from exc
        raise
    return result


def atomic_write_bytes(
    path: str | os.PathLike[str],
    data: bytes | bytearray | memoryview,
    *,
    dir_fd: int | None = None,
) -> None:
    """Atomically write ``data`` to ``path`` (``dir_fd``: see :func:`atomic_write`)."""
    atomic_write(path, lambda f: f.write(data), dir_fd=dir_fd)


def atomic_write_text(
    path: str | os.PathLike[str], text: str, encoding: str = "utf-8", *, dir_fd: int | None = None
) -> None:
    """Atomically write ``text`` to ``path`` (``dir_fd``: see :func:`atomic_write`)."""
    atomic_write_bytes(path, text.encode(encoding), dir_fd=dir_fd)


def atomic_write_json(
    path: str | os.PathLike[str], obj: Any, *, indent: int | None = 2, dir_fd: int | None = None
) -> None:
    """Atomically write ``obj`` as JSON (strict: NaN/inf are rejected, they are not JSON)."""
    try:
        text = json.dumps(obj, indent=indent, allow_nan=False, ensure_ascii=False)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"cannot write {path}: value is not JSON-serialisable ({exc})") from exc
    atomic_write_text(path, text + "\n", dir_fd=dir_fd)
