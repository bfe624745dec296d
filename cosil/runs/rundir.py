"""The run directory: everything one co-design run writes, in one place.

Layout::

    <run>/
      config.json      the full resolved config, pretty-printed JSON (indent 2, key order kept):
                       human-readable and machine-readable, enough to rerun; no YAML dependency
      meta.json        cosil version, git commit (+ dirty flag), python/numpy/jax/mujoco
                       versions, hostname, pid, argv, start time; resumes appended to "resumes"
      status           one word on the first line: running | completed | failed, then a line
                       with the UTC time and an optional detail (written atomically)
      metrics.csv      one row per episode (append-only; see metrics.EpisodeLog)
      diagnostics.csv  one row per episode: what its updates did (coadapt.diagnostics)
      expert.json      the expert behind the demonstrations: design, returns (imitation only)
      designs.jsonl    one JSON line per design (append-only; see metrics.DesignLog)
      log.txt          the human log (see runlog)
      tb/              TensorBoard event files
      checkpoints/     ckpt-<step>.cosil, the last two kept (see checkpoint)
      buffers/         append-only chunk stores, e.g. buffers/P/chunk-000000.cosil (see chunks)
      .lock            held (flock) by the one process writing the run; holds its PID

One writer per run directory: ``create`` and ``open(..., writer=True)`` take an exclusive lock
that the process holds until ``release`` (or exit); a second writer fails at once, naming the
holder's PID. None of the entries above may be a symbolic link: cosil never writes through one.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import errno
import fcntl
import importlib.metadata
import os
import platform
import shutil
import socket
import subprocess
import sys
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import cosil
from cosil.runs.atomic import (
    RunDirError,
    atomic_write_json,
    atomic_write_text,
    describe_os_error,
    open_nofollow,
)
from cosil.runs.files import UnreadableFile, check_names, read_json, read_text

__all__ = ["RUN_STATUSES", "RunDir", "collect_meta"]

RUN_STATUSES = ("running", "completed", "failed")
LOCK_NAME = ".lock"
#: Entries a run writes; each must be a plain file or directory, never a symbolic link.
_ENTRIES = (
    "config.json", "meta.json", "status", "metrics.csv", "diagnostics.csv", "expert.json",
    "designs.jsonl", "log.txt", "tb", "checkpoints", "buffers", "policies", LOCK_NAME,
)  # fmt: skip
_MIN_FREE_BYTES = 1 << 30  # below this a multi-day run will likely fill the disk: warn


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def _git_info() -> dict[str, Any]:
    """Commit of the checkout the package was imported from, best effort (None if unknown)."""
    src = Path(__file__).resolve().parent
    try:

        def git(*args: str) -> str:
            return subprocess.run(
                ["git", "-C", str(src), *args],
                capture_output=True,
                text=True,
                timeout=5,
                check=True,
            ).stdout.strip()

        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
        return {"commit": commit, "dirty": dirty}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


def collect_meta() -> dict[str, Any]:
    """Provenance of this process: versions, commit, host, time."""
    return {
        "cosil_version": cosil.__version__,  # the code running (editable metadata can lag)
        "git": _git_info(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "versions": {
            d: _version(d)
            for d in ("numpy", "jax", "jaxlib", "flax", "optax", "mujoco", "gymnasium")
        },
        "hostname": socket.gethostname(),
        "pid": os.getpid(),
        "argv": list(sys.argv),
        "start_time": _now(),
    }


def _check_writable(directory: Path) -> None:
    probe = directory / ".write-test"
    try:
        atomic_write_text(probe, "ok\n")
        probe.unlink()
    except RunDirError as exc:
        raise RunDirError(
            f"run directory {directory} is not writable: {exc}", directory, exc.errno
        ) from exc
    free = shutil.disk_usage(directory).free
    if free < _MIN_FREE_BYTES:
        warnings.warn(
            f"only {free / 2**20:.0f} MiB free under {directory}; a long run may fill the disk",
            RuntimeWarning,
            stacklevel=3,
        )


class WriterLock:
    """An exclusive ``flock`` on ``<run>/.lock``, released on ``release()`` or process exit."""

    def __init__(self, run_path: Path) -> None:
        path = run_path / LOCK_NAME
        self.fd = open_nofollow(path, os.O_RDWR | os.O_CREAT)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = os.pread(self.fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(self.fd)
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                raise RunDirError(f"cannot lock {path}: {describe_os_error(exc)}", path) from exc
            raise RunDirError(
                f"run directory {run_path} is being written by another cosil process "
                f"(PID {holder}); one writer per run directory: wait for it or stop it",
                run_path,
            ) from None
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, f"{os.getpid()}\n".encode(), 0)

    def release(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)  # closing the descriptor drops the flock
            self.fd = -1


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


def _not_empty(path: Path) -> RunDirError:
    return RunDirError(
        f"run directory {path} already exists and is not empty; to continue that run use "
        f"`cosil resume {path}`, or choose a new output directory",
        path,
    )


def _check_no_links(path: Path) -> None:
    for name in _ENTRIES:
        if (path / name).is_symlink():
            raise RunDirError(
                f"{path / name} is a symbolic link; cosil never writes through links "
                "(copy the run without links, e.g. cp -r without -s, or remove the link)",
                path / name,
            )


@dataclasses.dataclass(frozen=True)
class RunDir:
    """Paths and small state files of one run directory (see the module docstring)."""

    path: Path
    lock: WriterLock | None = dataclasses.field(default=None, compare=False, repr=False)

    # -- creating and opening -------------------------------------------------------------
    @classmethod
    def create(
        cls,
        path: str | os.PathLike[str],
        config: Mapping[str, Any] | Any,
        *,
        extra_meta: Mapping[str, Any] | None = None,
    ) -> RunDir:
        """Start a new run in ``path`` (must be absent or empty); writes config/meta/status.

        ``config`` is a JSON-able mapping or a dataclass. Refuses a non-empty directory, so a
        run is never silently overwritten; continuing one is ``cosil resume``.
        """
        path = Path(path)
        if dataclasses.is_dataclass(config) and not isinstance(config, type):
            config = dataclasses.asdict(config)
        if not isinstance(config, Mapping):
            raise ValueError(
                f"config is a {type(config).__name__}; allowed: a mapping or a dataclass instance"
            )
        check_names(path, "--out")
        if path.is_symlink() or (path.exists() and not path.is_dir()):
            raise RunDirError(
                f"--out {path} exists and is not a directory; choose a new output directory",
                path,
            )
        if path.is_dir() and any(path.iterdir()):
            raise _not_empty(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.mkdir(exist_ok=True)  # absent or empty only: checked again under the lock
        except OSError as exc:
            raise RunDirError(
                f"cannot create run directory {path}: {describe_os_error(exc)}", path, exc.errno
            ) from exc
        lock = WriterLock(path)  # two creators of one path: the second stops here
        try:
            if any(p.name != LOCK_NAME for p in path.iterdir()):
                raise _not_empty(path)
            _check_writable(path)
            run = cls(path, lock)
            for d in (run.tb_dir, run.checkpoints_dir, run.buffers_dir):
                d.mkdir(exist_ok=True)
            atomic_write_json(run.config_path, dict(config))
            meta = {**collect_meta(), "resumes": [], **dict(extra_meta or {})}
            atomic_write_json(run.meta_path, meta)
            run.set_status("running")
        except BaseException:
            lock.release()  # a failed creation holds nothing
            raise
        return run

    @classmethod
    def open(cls, path: str | os.PathLike[str], *, writer: bool = False) -> RunDir:
        """Open an existing run: to read it, or with ``writer`` to continue it (takes the
        writer lock and checks the directory is writable)."""
        path = Path(path)
        if writer and path.is_symlink():
            raise RunDirError(
                f"{path} is a symbolic link; cosil continues only a run directory itself, "
                "never through a link (use the directory it points to)",
                path,
            )
        if not (path / "config.json").is_file():
            raise RunDirError(
                f"{path} is not a cosil run directory (no config.json); start a "
                "new run there instead",
                path,
            )
        _check_no_links(path)
        if not writer:
            return cls(path)
        run = cls(path, WriterLock(path))
        try:
            _check_writable(path)
            for d in (run.tb_dir, run.checkpoints_dir, run.buffers_dir):
                d.mkdir(exist_ok=True)
        except BaseException:
            run.release()
            raise
        return run

    def release(self) -> None:
        """Give up the writer lock (another process may then continue the run)."""
        if self.lock is not None:
            self.lock.release()

    def record_resume(self, *, from_step: int | None = None) -> None:
        """Append this process's provenance to meta.json's ``resumes`` list; mark running."""
        meta = self.meta
        info = collect_meta()
        meta.setdefault("resumes", []).append(
            {
                "time": info["start_time"],
                "from_step": from_step,
                "hostname": info["hostname"],
                "cosil_version": info["cosil_version"],
                "git": info["git"],
                "argv": info["argv"],
            }
        )
        atomic_write_json(self.meta_path, meta)
        self.set_status("running", f"resumed from step {from_step}")

    # -- paths ----------------------------------------------------------------------------
    @property
    def config_path(self) -> Path:
        return self.path / "config.json"

    @property
    def meta_path(self) -> Path:
        return self.path / "meta.json"

    @property
    def status_path(self) -> Path:
        return self.path / "status"

    @property
    def metrics_path(self) -> Path:
        return self.path / "metrics.csv"

    @property
    def diagnostics_path(self) -> Path:
        return self.path / "diagnostics.csv"

    @property
    def expert_path(self) -> Path:
        return self.path / "expert.json"

    @property
    def designs_path(self) -> Path:
        return self.path / "designs.jsonl"

    @property
    def log_path(self) -> Path:
        return self.path / "log.txt"

    @property
    def tb_dir(self) -> Path:
        return self.path / "tb"

    @property
    def checkpoints_dir(self) -> Path:
        return self.path / "checkpoints"

    @property
    def buffers_dir(self) -> Path:
        return self.path / "buffers"

    # -- small state files ----------------------------------------------------------------
    @property
    def config(self) -> dict[str, Any]:
        return read_json(self.config_path)

    @property
    def meta(self) -> dict[str, Any]:
        meta = read_json(self.meta_path)
        if not isinstance(meta, dict):
            raise UnreadableFile(
                f"{self.meta_path} holds a {type(meta).__name__}; expected an object",
                self.meta_path,
            )
        return meta

    def set_status(self, status: str, detail: str = "") -> None:
        """Atomically write the status marker (``running``, ``completed`` or ``failed``)."""
        if status not in RUN_STATUSES:
            raise ValueError(f"status = {status!r}; allowed: {RUN_STATUSES}")
        detail = " ".join(detail.split())  # one line, whatever the exception text looked like
        atomic_write_text(self.status_path, f"{status}\n{_now()} {detail}".rstrip() + "\n")

    @property
    def status(self) -> str | None:
        """The status word, or None when the marker is missing."""
        try:
            return read_text(self.status_path).split("\n", 1)[0].strip()
        except FileNotFoundError:
            return None
