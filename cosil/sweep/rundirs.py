"""What the sweep reads from run directories (state, status, designs, progress), and the
repairs a killed attempt needs before its run directory can be trained or resumed."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from cosil.runs.atomic import TMP_SUFFIX, RunDirError
from cosil.runs.files import TABLE_LIMIT, loads_json, read_bytes, read_text

__all__ = [
    "clear_unstarted",
    "episodes_done",
    "last_write",
    "read_designs",
    "run_dir_state",
    "run_status",
]

#: What ``RunDir.create`` writes before the first episode.
_UNSTARTED = {"config.json", "status", ".write-test", ".lock"}


def _refuse_link(path: Path) -> None:
    if path.is_symlink():
        raise RunDirError(
            f"{path} is a symbolic link; a sweep trains and cleans only run directories of its "
            "own (remove the link, or choose another --out)",
            path,
        )


def run_dir_state(path: Path) -> str:
    """``new`` (absent, or never started), ``completed``, ``resumable`` or ``foreign``.

    A run directory that is a symbolic link, or no directory, is refused (``RunDirError``): the
    sweep would write, and clean, wherever it points."""
    _refuse_link(path)
    if not path.exists():
        return "new"
    if not path.is_dir():  # a FIFO would read as an empty, new run: refused before any work
        raise RunDirError(
            f"{path} is not a directory (a file, a FIFO or a device); a sweep keeps a run "
            "directory there (move it away, or choose another --out)",
            path,
        )
    files = [p for p in path.rglob("*") if p.is_file()]
    if not (path / "config.json").is_file():
        return "foreign" if files else "new"
    status = run_status(path) or ""
    if status == "completed":
        return "completed"
    if not (path / "meta.json").is_file() and all(
        p.parent == path and (p.name in _UNSTARTED or p.name.endswith(TMP_SUFFIX)) for p in files
    ):
        return "new"  # killed inside RunDir.create
    return "resumable"


def run_status(run_dir: Path) -> str | None:
    """The first line of the run's ``status`` file; None if it has none."""
    try:
        return read_text(run_dir / "status").split("\n", 1)[0].strip()
    except FileNotFoundError:
        return None


def read_designs(run_dir: Path) -> list[dict[str, Any]]:
    """The records of ``designs.jsonl`` (a torn last line is left out); none if it is absent.
    Anything but a regular file under its name (a FIFO, a link, a folder) is refused, naming
    it, as a run's own reader refuses it (:class:`~cosil.runs.files.UnreadableFile`)."""
    path = run_dir / "designs.jsonl"
    if not os.path.lexists(path):
        return []
    out = []
    for n, line in enumerate(read_text(path, TABLE_LIMIT).split("\n")[:-1], 1):
        if line.strip():
            out.append(loads_json(line, f"{path} line {n}"))
    return out


def episodes_done(run_dir: Path) -> int:
    try:
        return max(0, read_bytes(run_dir / "metrics.csv", TABLE_LIMIT).count(b"\n") - 1)
    except FileNotFoundError:
        return 0


def last_write(path: Path) -> float | None:
    """Newest modification time of a run directory's logs (or of a file), if any."""
    names = ("status", "metrics.csv", "designs.jsonl", "log.txt")
    files = [path / n for n in names] if path.is_dir() else [path]
    times = [f.stat().st_mtime for f in files if f.is_file()]
    return max(times) if times else None


def clear_unstarted(path: Path) -> None:
    """Remove what a run killed inside ``RunDir.create`` left (no episode was run)."""
    _refuse_link(path)
    for p in sorted(path.rglob("*"), reverse=True):
        if p.is_symlink():
            raise RunDirError(f"{path}: unexpected link {p} in an unstarted run directory", p)
        if p.is_dir():
            p.rmdir()  # fails if anything unexpected is inside: never delete real results
        elif p.parent == path and (p.name in _UNSTARTED or p.name.endswith(TMP_SUFFIX)):
            p.unlink()
        else:
            raise RuntimeError(f"{path}: unexpected {p} in an unstarted run directory")
