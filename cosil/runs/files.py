"""Reading a run's small files and holding its directories, never through links.

A copied run directory may hold anything under a file's name: a FIFO (``open`` would wait for a
writer forever), a character device (``/dev/zero``: read until memory runs out), a symbolic
link to a file elsewhere, a file of gigabytes. :func:`read_bytes` opens without blocking and
without following a link, accepts regular files only and reads at most a size cap; every small
file cosil reads (``config.json``, ``status``, ``meta.json``, ``designs.jsonl``, ``metrics.csv``,
``diagnostics.csv``, ``expert.json``, ``sweep.json`` ...) goes through it. Failures are an
:class:`UnreadableFile` (a ``ValueError`` and a ``RunDirError``) naming the file; an absent file
stays ``FileNotFoundError``.

Directories cosil writes into are opened with :func:`open_dir` (``O_DIRECTORY | O_NOFOLLOW``):
one swapped for a link is refused, and the descriptor pins the directory it checked.
"""

from __future__ import annotations

import errno
import json
import os
import stat
import weakref
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from cosil.runs.atomic import RunDirError, atomic_write, describe_os_error

__all__ = [
    "JSON_LIMIT",
    "HeldDir",
    "TABLE_LIMIT",
    "UnreadableFile",
    "check_dir",
    "check_names",
    "creatable_under",
    "loads_json",
    "open_dir",
    "npy_header",
    "read_bytes",
    "read_json",
    "read_text",
    "write_in_dir",
]

#: Size caps: a config, status or meta file is a few KiB; a paper run's tables a few MiB.
JSON_LIMIT = 16 << 20
TABLE_LIMIT = 1 << 30


class UnreadableFile(RunDirError, ValueError):
    """A run file that is not a readable regular file of sensible size, or not valid JSON."""


def read_bytes(path: str | os.PathLike[str], limit: int = JSON_LIMIT) -> bytes:
    """The bytes of the regular file ``path`` (at most ``limit``), opened without following a
    link and without blocking; ``FileNotFoundError`` if absent, else :class:`UnreadableFile`."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise
    except OSError as exc:
        why = "a symbolic link" if exc.errno == errno.ELOOP else describe_os_error(exc)
        raise UnreadableFile(f"cannot read {path}: {why}", path, exc.errno) from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise UnreadableFile(f"cannot read {path}: not a regular file", path)
        if info.st_size > limit:
            raise UnreadableFile(
                f"cannot read {path}: {info.st_size} bytes, more than the {limit} allowed", path
            )
        os.set_blocking(fd, True)
        # One byte past the size seen (capped): a buffer of `limit` bytes for every small file
        # would be allocated, however briefly, on each read.
        data = os.pread(fd, min(info.st_size, limit) + 1, 0)
    except OSError as exc:
        raise UnreadableFile(f"cannot read {path}: {describe_os_error(exc)}", path) from None
    finally:
        os.close(fd)
    if len(data) > limit:  # grew while being read
        raise UnreadableFile(f"cannot read {path}: more than the {limit} bytes allowed", path)
    return data


def read_text(path: str | os.PathLike[str], limit: int = JSON_LIMIT) -> str:
    """:func:`read_bytes` decoded as UTF-8."""
    try:
        return read_bytes(path, limit).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise UnreadableFile(f"cannot read {path}: not UTF-8 text ({exc})", path) from None


def loads_json(text: str | bytes, where: str) -> Any:
    """``json.loads`` whose failures (nesting too deep for Python's parser included) are one
    :class:`UnreadableFile` naming ``where``."""
    try:
        return json.loads(text)
    except (ValueError, RecursionError) as exc:
        detail = "nested too deeply" if isinstance(exc, RecursionError) else str(exc)[:200]
        raise UnreadableFile(f"{where}: not valid JSON ({detail})") from None


def read_json(path: str | os.PathLike[str], limit: int = JSON_LIMIT) -> Any:
    """The JSON value in ``path`` (see :func:`read_bytes` and :func:`loads_json`)."""
    return loads_json(read_text(path, limit), str(path))


def check_names(path: str | os.PathLike[str], flag: str) -> None:
    """A ``ValueError`` if a part of ``path`` is longer than its file system allows: checked
    before anything is created, so a refused path leaves no directories behind."""
    path = Path(path)
    base = next((p for p in path.parents if p.is_dir()), Path("."))
    try:
        limit = os.pathconf(base, "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    for part in path.parts:
        if len(os.fsencode(part)) > limit:
            raise ValueError(
                f"{flag} {str(path)[:60]}...: the name {part[:20]}... has "
                f"{len(os.fsencode(part))} bytes; allowed: at most {limit} per name here"
            )


def creatable_under(ancestor: Path) -> str | None:
    """Why a directory cannot be made in ``ancestor`` (an existing directory), or None: tried
    by making and removing one, since ``os.access`` says yes to root where the file system says
    no (``/proc``, a read-only mount). Leaves nothing behind."""
    import tempfile

    try:
        os.rmdir(tempfile.mkdtemp(prefix=".cosil-probe-", dir=ancestor))
    except OSError as exc:
        return describe_os_error(exc)
    return None


def _link_error(path: Path) -> RunDirError:
    return RunDirError(
        f"{path} is a symbolic link or not a directory; cosil never reads or writes through links "
        "(remove it, or copy the run without links)",
        path,
    )


def open_dir(path: str | os.PathLike[str], *, create: bool = False) -> int:
    """A descriptor of the directory ``path`` itself (created first with ``create``), refusing a
    link or anything but a directory under that name."""
    path = Path(path)
    if create:
        try:
            os.mkdir(path)
        except FileExistsError:
            pass
        except OSError as exc:
            raise RunDirError(f"cannot create {path}: {describe_os_error(exc)}", path) from None
    try:
        return os.open(path, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError as exc:
        if exc.errno in (errno.ELOOP, errno.ENOTDIR):
            raise _link_error(path) from None
        raise RunDirError(f"cannot open {path}: {describe_os_error(exc)}", path) from None


class HeldDir:
    """A directory opened once (see :func:`open_dir`) and written into through its descriptor.
    :meth:`check` refuses to go on if its path no longer names it (a link or another directory
    swapped in while the run was writing)."""

    def __init__(self, path: str | os.PathLike[str], *, create: bool = False) -> None:
        self.path = Path(path)
        self.fd = open_dir(self.path, create=create)
        info = os.fstat(self.fd)
        self._id = (info.st_dev, info.st_ino)
        self._finalizer = weakref.finalize(self, os.close, self.fd)

    def check(self) -> int:
        """The descriptor, once ``path`` is checked to still name this directory."""
        try:
            info = os.lstat(self.path)
            same = not stat.S_ISLNK(info.st_mode) and (info.st_dev, info.st_ino) == self._id
        except OSError:
            same = False
        if not same:
            raise RunDirError(
                f"{self.path} was replaced (by a symbolic link or another directory) while "
                "cosil was writing into it; cosil never writes through links: put the "
                "directory back, then resume",
                self.path,
            )
        return self.fd

    def close(self) -> None:
        self._finalizer()


def write_in_dir(path: str | os.PathLike[str], data: bytes) -> None:
    """Atomically write ``data`` to ``path``, creating its directory (and parents) if need be,
    through a descriptor of that directory: a link under the directory's name is refused."""
    parent = Path(path).parent
    parent.parent.mkdir(parents=True, exist_ok=True)
    held = HeldDir(parent, create=True)
    try:
        atomic_write(path, lambda f: f.write(data), dir_fd=held.check())
    finally:
        held.close()


def check_dir(path: str | os.PathLike[str], *, create: bool = False) -> Path:
    """``path`` if it is a directory and not a link (see :func:`open_dir`)."""
    os.close(open_dir(path, create=create))
    return Path(path)


def npy_header(f: BinaryIO) -> tuple[tuple[int, ...], bool, np.dtype]:
    """The ``(shape, fortran_order, dtype)`` an ``.npy`` stream declares, read without its data
    (so a size can be checked before anything is inflated). Raises ``ValueError`` for a
    version other than 1.0 or 2.0."""
    version = np.lib.format.read_magic(f)
    if version not in ((1, 0), (2, 0)):
        raise ValueError(f".npy version {version}; allowed: 1.0 or 2.0")
    if version == (1, 0):
        return np.lib.format.read_array_header_1_0(f)
    return np.lib.format.read_array_header_2_0(f)
