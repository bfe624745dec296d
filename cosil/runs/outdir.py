"""A folder of a few files that cosil writes whole (``cosil export``'s bundle), never a mix.

The files are written into a temporary sibling folder (each one fsynced), which then takes the
folder's place in one rename: a new or empty folder is replaced at once, an earlier version is
swapped out atomically where the file system can (Linux's ``renameat2(RENAME_EXCHANGE)``), else
moved aside for the instant of the rename. A failure (a full disk, Ctrl-C) removes the
temporary folder and leaves an earlier version exactly as it was. Nothing is written through a
link: the folder and every entry of an earlier version must be a plain folder and plain files
of the names cosil writes (checked with ``lstat``, again just before the swap).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import os
import secrets
import stat
from collections.abc import Collection, Mapping
from pathlib import Path

from cosil.runs.atomic import TMP_SUFFIX, RunDirError, atomic_write, describe_os_error, fsync_dir
from cosil.runs.files import HeldDir, check_names, open_dir

__all__ = ["check_out", "write_folder"]


def check_out(
    out: str | os.PathLike[str],
    names: Collection[str],
    *,
    flag: str = "--out",
    inside: str | os.PathLike[str] | None = None,
) -> Path:
    """``out`` if it is a new folder in an existing one, an empty folder, or an earlier
    version (plain files named in ``names`` only), and not within the folder ``inside``;
    else a ``ValueError`` naming the path, what it is and what is allowed."""
    if not os.fspath(out):
        raise ValueError(f"{flag} is empty; allowed: the path of a folder to write")
    out = Path(out)
    check_names(out, flag)
    try:
        info = os.lstat(out)
    except (FileNotFoundError, NotADirectoryError):
        parent = out.parent
        if not parent.is_dir():
            what = "is not a folder" if os.path.lexists(parent) else "does not exist"
            raise ValueError(f"{flag} {out}: its folder {parent} {what}") from None
        _not_inside(out, inside, flag)
        return out
    except OSError as exc:
        raise ValueError(f"{flag} {out}: cannot look at it ({describe_os_error(exc)})") from None
    if stat.S_ISLNK(info.st_mode):
        raise ValueError(f"{flag} {out} is a symbolic link; cosil never writes through links")
    if not stat.S_ISDIR(info.st_mode):
        raise ValueError(f"{flag} {out} is not a folder ({_kind(info.st_mode)})")
    _not_inside(out, inside, flag)
    _check_entries(out, names, flag)
    return out


def _kind(mode: int) -> str:
    kinds = {stat.S_ISLNK: "a symbolic link", stat.S_ISDIR: "a folder", stat.S_ISFIFO: "a FIFO"}
    kinds[stat.S_ISREG] = "a file"
    return next((what for test, what in kinds.items() if test(mode)), "a device or socket")


def _leftover(name: str) -> bool:
    """A temporary file of an earlier write cut short (``.NAME.xxxx.tmp``)."""
    return name.startswith(".") and name.endswith(TMP_SUFFIX)


def _check_entries(out: Path, names: Collection[str], flag: str) -> None:
    try:
        listing = sorted(os.listdir(out))
    except OSError as exc:
        raise ValueError(f"{flag} {out}: cannot list it ({describe_os_error(exc)})") from None
    if other := [n for n in listing if n not in names and not _leftover(n)]:
        raise ValueError(
            f"{flag} {out} holds files an export does not write ({', '.join(other[:5])}); "
            "allowed: a new or empty folder, or an earlier export"
        )
    for name in listing:  # cosil wrote plain files: anything else was planted, and stays
        mode = os.lstat(out / name).st_mode
        if not stat.S_ISREG(mode):
            raise ValueError(
                f"{flag} {out / name} is {_kind(mode)}, not a file cosil wrote; allowed: an "
                "earlier export's plain files (remove it, or choose another folder)"
            )


def _not_inside(out: Path, inside: str | os.PathLike[str] | None, flag: str) -> None:
    """A run directory holds what its run writes: an export inside it would change the run."""
    if inside is None:
        return
    where, run = out.parent.resolve() / out.name, Path(inside).resolve()
    if where == run or run in where.parents:
        raise ValueError(
            f"{flag} {out} is inside the run directory {inside}; allowed: a folder outside it "
            "(cosil never adds files to a run)"
        )


def write_folder(out: str | os.PathLike[str], files: Mapping[str, bytes]) -> Path:
    """Make ``out`` hold exactly ``files`` (name -> bytes), replacing an earlier version whole
    (see the module's docstring); ``out`` must pass :func:`check_out` for these names."""
    out = check_out(out, files)  # again: the folder may have changed while the bytes were made
    tmp = out.parent / f".{out.name}.{secrets.token_hex(6)}{TMP_SUFFIX}"
    try:
        os.mkdir(tmp)
    except OSError as exc:
        raise RunDirError(f"cannot write {out}: {describe_os_error(exc)}", out, exc.errno) from None
    try:
        held = HeldDir(tmp)
        try:
            for name, data in files.items():
                atomic_write(out / name, lambda f, data=data: f.write(data), dir_fd=held.check())
        finally:
            held.close()
        _swap_in(tmp, out, files)
    except BaseException:
        _remove(tmp, files)
        raise
    return out


def _swap_in(tmp: Path, out: Path, names: Collection[str]) -> None:
    """Put the folder ``tmp`` in the place of ``out``; an earlier ``out`` is removed."""
    try:
        os.rename(tmp, out)  # a new name, or an empty folder: replaced in one step
    except OSError as exc:
        if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST):
            raise _replaced(out, exc) from None
    else:
        fsync_dir(out.parent)
        return
    check_out(out, names)  # still the earlier export: its plain files, no link
    old = out.parent / f".{out.name}.{secrets.token_hex(6)}.old{TMP_SUFFIX}"
    try:
        if _exchange(tmp, out):
            old = tmp
        else:  # no atomic swap here: out is missing for the instant between two renames
            os.rename(out, old)
            try:
                os.rename(tmp, out)
            except OSError:
                os.rename(old, out)
                raise
    except OSError as exc:
        raise _replaced(out, exc) from None
    _remove(old, names)
    fsync_dir(out.parent)


def _replaced(out: Path, exc: OSError) -> RunDirError:
    if exc.errno == errno.ENOTDIR or os.path.islink(out):
        return RunDirError(
            f"{out} was replaced (by a symbolic link or a file) while cosil was writing it; "
            "cosil never writes through links",
            out,
        )
    return RunDirError(f"cannot write {out}: {describe_os_error(exc)}", out, exc.errno)


_AT_FDCWD, _RENAME_EXCHANGE = -100, 2


def _exchange(a: Path, b: Path) -> bool:
    """Swap the folders ``a`` and ``b`` in one step; False where the system cannot."""
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        return False  # not Linux, or a C library without it
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p]
    renameat2.argtypes += [ctypes.c_uint]
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False  # a file system without the exchange (NFS, some FUSE mounts)
    raise OSError(code, os.strerror(code), str(b))


def _remove(folder: Path, names: Collection[str]) -> None:
    """Remove ``folder`` if it holds only files of ``names`` and leftovers; else leave it."""
    with contextlib.suppress(OSError, RunDirError):
        fd = open_dir(folder)  # never a link: nothing is removed through one
        try:
            for name in os.listdir(fd):
                if name in names or _leftover(name):
                    os.unlink(name, dir_fd=fd)
        finally:
            os.close(fd)
        os.rmdir(folder)
