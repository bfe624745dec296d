"""Rotating checkpoints in a run directory: ``checkpoints/ckpt-<step>.cosil`` (the file format
of :mod:`cosil.runs.checkpoint`), the newest few kept; a reader never changes the folder."""

from __future__ import annotations

import contextlib
import os
import re
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from cosil.runs.atomic import TMP_SUFFIX, ensure_dir
from cosil.runs.checkpoint import CheckpointError, load_tree, save_tree, verify
from cosil.runs.files import HeldDir

__all__ = ["CheckpointManager"]

_NAME = re.compile(r"^ckpt-(\d+)\.cosil$")


class CheckpointManager:
    """Numbered checkpoints ``<run_dir>/checkpoints/ckpt-<step>.cosil``, keeping the last few.

    ``step`` is any increasing counter chosen by the caller (e.g. episodes completed).
    """

    def __init__(
        self,
        run_dir: str | os.PathLike[str],
        keep: int = 2,
        subdir: str = "checkpoints",
        *,
        read_only: bool = False,
    ) -> None:
        if not isinstance(keep, int) or keep < 1:
            raise ValueError(f"keep = {keep!r}; allowed: an int >= 1")
        self.keep, self.read_only = keep, read_only
        self.directory = Path(run_dir) / subdir
        self._reclaimed = False
        self.held: HeldDir | None = None  # read-only without the folder: no checkpoints
        if not read_only:
            ensure_dir(run_dir)
            self.held = HeldDir(self.directory, create=True)  # written through its descriptor
        elif os.path.lexists(self.directory):
            self.held = HeldDir(self.directory)

    def path_for(self, step: int) -> Path:
        return self.directory / f"ckpt-{step:06d}.cosil"

    def list_checkpoints(self) -> list[tuple[int, Path]]:
        """All checkpoint files (verified or not), newest (highest step) first."""
        if self.held is None:
            return []
        found = []
        for name in os.listdir(self.held.check()):
            m = _NAME.match(name)
            if m:
                found.append((int(m.group(1)), self.directory / name))
        return sorted(found, key=lambda sp: sp[0], reverse=True)

    def _valid(self) -> Iterator[tuple[int, Path]]:
        for step, p in self.list_checkpoints():
            try:
                verify(p)
            except (CheckpointError, FileNotFoundError) as exc:
                warnings.warn(f"skipping checkpoint {p.name}: {exc}", RuntimeWarning, stacklevel=3)
                continue
            yield step, p

    def list_valid(self) -> list[tuple[int, Path]]:
        """Checkpoints whose digest verifies, newest first (warns about each corrupt one)."""
        return list(self._valid())

    def save(self, step: int, tree: Any, *, meta: dict[str, Any] | None = None) -> Path:
        """Write checkpoint ``step`` durably, then prune old ones; returns its path.

        Pruning runs only after the new file is renamed into place and the directory fsynced,
        so at every instant at least one complete checkpoint exists. Checkpoints with a higher
        step than ``step`` belong to an abandoned timeline (the run resumed from an earlier
        one) and are removed too. On a failed write (``RunDirError``) nothing is pruned.
        """
        if not isinstance(step, int) or isinstance(step, bool) or step < 0:
            raise ValueError(f"step = {step!r}; allowed: an int >= 0")
        if self.held is None or self.read_only:
            raise ValueError(f"{self.directory}: opened read-only; checkpoints are not written")
        self._reclaim_temp()
        path = self.path_for(step)
        save_tree(path, tree, meta={"step": step, **(meta or {})}, dir_fd=self.held.check())
        rest = [(s, p) for s, p in self.list_checkpoints() if s != step]
        newer = [p for s, p in rest if s > step]
        older = [p for s, p in rest if s < step]
        for p in newer + older[self.keep - 1 :]:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(p.name, dir_fd=self.held.check())
        return path

    def _reclaim_temp(self) -> None:
        """Temp files of a write interrupted by a crash are never trusted: the writer reclaims
        their space before its first checkpoint (a reader leaves the folder as it is)."""
        if self._reclaimed or self.held is None:
            return
        for name in os.listdir(self.held.check()):
            if name.startswith(".ckpt-") and name.endswith(TMP_SUFFIX):
                with contextlib.suppress(OSError):
                    os.unlink(name, dir_fd=self.held.fd)
        self._reclaimed = True

    def load_latest(
        self, accept: Callable[[int, Any, dict[str, Any]], None] | None = None
    ) -> tuple[int, Any] | None:
        """``(step, tree)`` of the newest checkpoint that verifies and that ``accept(step, tree,
        meta)`` does not reject (by raising ``CheckpointError``, e.g. because a buffer chunk it
        needs is missing), or None. Each one skipped is warned about and recorded, with why,
        in ``self.rejected``.
        """
        self.rejected: list[tuple[Path, str]] = []
        for step, p in self.list_checkpoints():
            try:
                tree, meta = load_tree(p, with_meta=True)
                if accept is not None:
                    accept(step, tree, meta)
                return step, tree
            except (CheckpointError, FileNotFoundError) as exc:
                self.rejected.append((p, str(exc)))
                warnings.warn(
                    f"skipping checkpoint {p.name}: {exc}; falling back to an older one",
                    RuntimeWarning,
                    stacklevel=2,
                )
        return None
