"""The run directory: everything one co-design run writes, in one place.

Layout::

    <run>/
      config.json      the full resolved config, pretty-printed JSON (indent 2, key order kept):
                       human-readable and machine-readable, enough to rerun; no YAML dependency
      meta.json        cosil version, git commit (+ dirty flag), python/numpy/jax/mujoco
                       versions, hostname, pid, argv, start time; resumes appended to "resumes"
      status           one word on the first line: running | stopped | completed | failed,
                       then a line with the UTC time and an optional detail (written atomically)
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
holder's PID. ``open(..., writer=True)`` changes nothing else until ``start_writing``, so that
a resume can refuse leaving the run as it was. None of the entries above may be a symbolic
link: cosil never writes through one.
"""

from __future__ import annotations

import dataclasses
import errno
import os
import shutil
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from cosil.runs.atomic import (
    RunDirError,
    atomic_write_json,
    atomic_write_text,
    describe_os_error,
)
from cosil.runs.files import (
    HeldDir,
    UnreadableFile,
    check_dir,
    check_names,
    creatable_under,
    read_json,
    read_text,
)
from cosil.runs.meta import collect_meta, now
from cosil.runs.writerlock import LOCK_NAME, WriterLock, writer_pid

__all__ = [
    "CHECKPOINTED",
    "LOCK_NAME",
    "RUN_STATUSES",
    "RunDir",
    "WriterLock",
    "collect_meta",
    "writer_pid",
]

RUN_STATUSES = ("running", "stopped", "completed", "failed")
#: meta.json's mark that the run wrote a checkpoint: rows without one were lost, not unsaved
CHECKPOINTED = "checkpointed"
#: Entries a run writes; each must be a plain file or directory, never a symbolic link.
_ENTRIES = (
    "config.json", "meta.json", "status", "metrics.csv", "diagnostics.csv", "expert.json",
    "designs.jsonl", "log.txt", "tb", "checkpoints", "buffers", "policies", LOCK_NAME,
)  # fmt: skip
_FOLDERS = ("tb", "checkpoints", "buffers", "policies")
_MIN_FREE_BYTES = 1 << 30  # below this a multi-day run will likely fill the disk: warn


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


def _not_empty(path: Path) -> RunDirError:
    """--out names a directory with files: say what it holds and what to do instead."""
    if (path / "config.json").is_file():
        return RunDirError(
            f"--out {path} already holds a cosil run; to continue it use "
            f"`cosil resume {path}`, or choose an empty or new --out",
            path,
        )
    return RunDirError(
        f"--out {path} already exists and is not empty, and it holds no cosil run (no "
        "config.json); choose an empty or new --out",
        path,
    )


def _check_creatable(path: Path) -> None:
    """Refuse ``path`` (absent) whose nearest existing ancestor cannot hold new directories,
    before anything (e.g. the cache) is created for the run."""
    ancestor = next((p for p in path.parents if os.path.lexists(p)), Path("."))
    why = "is not a directory" if not ancestor.is_dir() else None
    if why is None and (cause := creatable_under(ancestor)) is not None:
        why = f"cannot hold a new directory ({cause})"
    if why is not None:
        raise RunDirError(
            f"--out {path} cannot be created: {ancestor} {why}; choose another output directory",
            path,
        )


def _check_entries(path: Path) -> None:
    """No entry is a link, and a folder cosil keeps is a folder if it is there at all."""
    for name in _ENTRIES:
        if (path / name).is_symlink():
            raise RunDirError(
                f"{path / name} is a symbolic link; cosil never writes through links "
                "(copy the run without links, e.g. cp -r without -s, or remove the link)",
                path / name,
            )
        if name in _FOLDERS and os.path.lexists(path / name) and not (path / name).is_dir():
            raise RunDirError(
                f"{path / name} is not a directory; cosil keeps its {name} folder there "
                "(move the file away, or restore the folder from a copy of the run)",
                path / name,
            )


def _has_files(path: Path) -> bool:
    try:
        return any(path.iterdir())
    except OSError:
        return True  # unreadable: it may hold anything


def _check_is_run(path: Path) -> None:
    """What ``cosil resume`` (or a reader) is pointed at must hold a run: say what it is else."""
    there = f"start a new run there with `cosil train ROBOT --out {path}`"
    if not os.path.lexists(path):
        raise RunDirError(f"run directory {path} does not exist; {there}", path, errno.ENOENT)
    if not path.is_dir():
        raise RunDirError(f"{path} is not a directory, so it holds no cosil run", path)
    config = path / "config.json"
    if os.path.lexists(config) and (config.is_symlink() or not config.is_file()):
        raise RunDirError(
            f"{config} is not a regular file (a link, a FIFO or a device); cosil reads only "
            "files of its own: restore the run's config.json",
            config,
        )
    if not config.is_file():
        if _has_files(path):  # train refuses it too: send the user elsewhere
            there = "start a new run in an empty or new directory (`cosil train ROBOT --out DIR`)"
        raise RunDirError(
            f"{path} is not a cosil run directory: it holds no config.json; {there}", path
        )


class _Entry:
    """A path in the run directory, as a read-only attribute of :class:`RunDir`."""

    def __init__(self, name: str) -> None:
        self.name = name

    def __get__(self, run: RunDir | None, owner: type | None = None) -> Path:
        if run is None:
            raise AttributeError(f"{self.name}: a path of a RunDir instance")
        return run.path / self.name


@dataclasses.dataclass(frozen=True)
class RunDir:
    """Paths and small state files of one run directory (see the module docstring)."""

    path: Path
    lock: WriterLock | None = dataclasses.field(default=None, compare=False, repr=False)
    #: the run directory itself, held open by a writer: its own files are written through this
    #: descriptor, so a link swapped in for the directory mid-run is never written through
    held: HeldDir | None = dataclasses.field(default=None, compare=False, repr=False)

    config_path = _Entry("config.json")
    meta_path = _Entry("meta.json")
    status_path = _Entry("status")
    metrics_path = _Entry("metrics.csv")
    diagnostics_path = _Entry("diagnostics.csv")
    expert_path = _Entry("expert.json")
    designs_path = _Entry("designs.jsonl")
    log_path = _Entry("log.txt")
    tb_dir = _Entry("tb")
    checkpoints_dir = _Entry("checkpoints")
    buffers_dir = _Entry("buffers")

    # -- creating and opening -------------------------------------------------------------
    @staticmethod
    def check_new(path: str | os.PathLike[str]) -> Path:
        """Refuse a ``--out`` that cannot take a new run (a link, a file, a directory with
        files, a name too long, a place that cannot be written) before anything is created."""
        path = Path(path)
        check_names(path, "--out")
        if path.is_symlink():
            raise RunDirError(
                f"--out {path} is a symbolic link; cosil never writes through links: name the "
                "directory itself, or a new one",
                path,
            )
        if path.exists() and not path.is_dir():
            raise RunDirError(
                f"--out {path} exists and is not a directory; choose a new output directory",
                path,
            )
        if path.is_dir() and _has_files(path):
            raise _not_empty(path)
        if not path.exists():
            _check_creatable(path)
        return path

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
        if dataclasses.is_dataclass(config) and not isinstance(config, type):
            config = dataclasses.asdict(config)
        if not isinstance(config, Mapping):
            raise ValueError(
                f"config is a {type(config).__name__}; allowed: a mapping or a dataclass instance"
            )
        path = cls.check_new(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.mkdir(exist_ok=True)  # absent or empty only: checked again under the lock
        except OSError as exc:
            raise RunDirError(
                f"cannot create run directory {path}: {describe_os_error(exc)}", path, exc.errno
            ) from exc
        held = HeldDir(path)  # refuses a link swapped in since check_new
        try:
            lock = WriterLock(path)  # two creators of one path: the second stops here
        except BaseException:
            held.close()
            raise
        run = cls(path, lock, held)
        try:
            if any(p.name != LOCK_NAME for p in path.iterdir()):
                raise _not_empty(path)
            _check_writable(path)
            run.start_writing()
            run.write_json(run.config_path, dict(config))
            meta = {**collect_meta(), "resumes": [], **dict(extra_meta or {})}
            run.write_json(run.meta_path, meta)
            run.set_status("running")
        except BaseException:
            run.release()  # a failed creation holds nothing
            raise
        return run

    @classmethod
    def open(cls, path: str | os.PathLike[str], *, writer: bool = False) -> RunDir:
        """Open an existing run: to read it, or with ``writer`` to continue it.

        ``writer`` takes the writer lock and checks the directory is writable, and changes
        nothing else (a ``.lock`` it had to create goes again on :meth:`release`): whoever
        continues the run decides first, then calls :meth:`start_writing`."""
        path = Path(path)
        if writer and path.is_symlink():
            raise RunDirError(
                f"{path} is a symbolic link; cosil continues only a run directory itself, "
                "never through a link (use the directory it points to)",
                path,
            )
        _check_is_run(path)
        _check_entries(path)
        if not writer:
            return cls(path)
        held = HeldDir(path)
        try:
            run = cls(path, WriterLock(path, announce=False), held)
        except BaseException:
            held.close()
            raise
        try:
            _check_writable(path)
        except BaseException:
            run.release()
            raise
        return run

    def start_writing(self) -> None:
        """Make the run's folders (its PID goes into ``.lock`` once it runs: see
        :meth:`record_resume`; a refusal before that leaves the last writer's there)."""
        if self.lock is None:
            raise RunDirError(f"{self.path} was opened to read; open it with writer=True")
        self.check()
        for d in (self.tb_dir, self.checkpoints_dir, self.buffers_dir):
            check_dir(d, create=True)  # a file or link under a folder's name is refused

    def release(self) -> None:
        """Give up the writer lock (another process may then continue the run)."""
        if self.lock is not None:
            self.lock.release()
        if self.held is not None:
            self.held.close()

    def check(self) -> None:
        """Refuse to go on once the run's path no longer names the directory this writer
        holds (swapped for a link or another directory): called before anything is opened by
        path under it (a no-op for a reader)."""
        if self.held is not None:
            self.held.check()

    def write_json(self, path: Path, obj: Any) -> None:
        """Atomically write one of the run's own files (``path``: one of its entries), through
        the held directory when this is the writer."""
        atomic_write_json(path, obj, dir_fd=None if self.held is None else self.held.fd)

    def record_resume(
        self, *, from_step: int | None = None, extra: Mapping[str, Any] | None = None
    ) -> None:
        """Append this process's provenance (and ``extra``, e.g. a ``cache_dir`` used instead
        of the config's) to meta.json's ``resumes`` list; mark the run running."""
        if self.lock is not None and not self.lock.announced:
            self.lock.announce()
        meta = self.meta
        info = collect_meta()
        kept = {k: info[k] for k in ("hostname", "cosil_version", "git", "argv")}
        entry = {"time": info["start_time"], "from_step": from_step, **kept}
        meta.setdefault("resumes", []).append({**entry, **dict(extra or {})})
        self.write_json(self.meta_path, meta)
        self.set_status("running", f"resumed from step {from_step}")

    # -- small state files ----------------------------------------------------------------
    @property
    def config(self) -> dict[str, Any]:
        return read_json(self.config_path)

    @property
    def meta(self) -> dict[str, Any]:
        try:
            meta = read_json(self.meta_path)
        except FileNotFoundError:
            raise UnreadableFile(
                f"{self.meta_path} is missing (the run's provenance: where, when and how it "
                "ran); restore it from a copy of the run",
                self.meta_path,
            ) from None
        if not isinstance(meta, dict):
            raise UnreadableFile(
                f"{self.meta_path} holds a {type(meta).__name__}; expected an object",
                self.meta_path,
            )
        return meta

    def mark_checkpointed(self) -> None:
        """Record in meta.json, once, that the run has written a checkpoint."""
        meta = self.meta
        if meta.get(CHECKPOINTED) is not True:
            self.write_json(self.meta_path, {**meta, CHECKPOINTED: True})

    def set_status(self, status: str, detail: str = "") -> None:
        """Atomically write the status marker: ``running``, ``stopped`` (by a signal, with its
        checkpoint: resume continues it), ``completed`` or ``failed``."""
        if status not in RUN_STATUSES:
            raise ValueError(f"status = {status!r}; allowed: {RUN_STATUSES}")
        detail = " ".join(detail.split())  # one line, whatever the exception text looked like
        text = f"{status}\n{now()} {detail}".rstrip() + "\n"
        atomic_write_text(
            self.status_path, text, dir_fd=None if self.held is None else self.held.fd
        )

    @property
    def status(self) -> str | None:
        """The status word, or None when the marker is missing."""
        try:
            return read_text(self.status_path).split("\n", 1)[0].strip()
        except FileNotFoundError:
            return None
