"""Finding run directories (alone or inside sweep directories) and reading them for a report:
a run named on the command line must be readable; one found inside a folder that cannot be
read is left out with a note, so one damaged run does not stop a sweep's report. A search
never follows a symbolic link (a link loop would count one run many times, a link to ``/``
would search the machine): a link met inside a searched folder is left out with a note."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from cosil.analysis.results import RunData, load_run
from cosil.runs.atomic import RunDirError

__all__ = ["discover_runs", "is_run_dir", "load_runs"]

_MAX_DEPTH = 4  # how deep a sweep directory is searched for run directories


def is_run_dir(path: Path) -> bool:
    # lexists: a FIFO or link under a run file's name makes a run directory that is then
    # refused, with its name, rather than one silently skipped
    return os.path.lexists(path / "config.json") or os.path.lexists(path / "metrics.csv")


def discover_runs(paths: Iterable[str | Path], *, one: bool = False) -> list[Path]:
    """Run directories named by ``paths``: each a run directory or a directory holding some
    (searched ``_MAX_DEPTH`` levels deep, hidden folders skipped). Raises ``ValueError`` naming
    a path that is neither (``one``: for a command that takes one run directory)."""
    return [run for run, _ in _named_runs(paths, one)]


def load_runs(paths: Iterable[str | Path]) -> tuple[list[RunData], list[str]]:
    """The runs of :func:`discover_runs`, read, and a note for each run found inside a
    directory that cannot be read: ``"RUN: left out of the report: WHY"`` (the rest are
    reported). A run named itself, or none readable at all, raises the ``ValueError`` of
    :func:`load_run`."""
    runs, first_error = [], None
    left_out: list[str] = []
    for path, named in _named_runs(paths, left_out=left_out):
        try:
            runs.append(load_run(path))
        except (ValueError, RunDirError) as exc:
            if named:
                raise
            first_error = first_error or exc
            left_out.append(f"{path}: left out of the report: {exc}")
    if first_error is not None and not runs:
        raise first_error
    return runs, left_out


def _named_runs(
    paths: Iterable[str | Path], one: bool = False, left_out: list[str] | None = None
) -> list[tuple[Path, bool]]:
    """(run directory, named itself rather than found inside a directory), each once; what a
    search left out (a link, a folder it cannot read) is noted in ``left_out``."""
    notes = [] if left_out is None else left_out
    found: list[tuple[Path, bool]] = []
    for raw in paths:
        path = Path(raw)
        if not path.is_dir():
            what = "is not a directory" if os.path.lexists(path) else "does not exist"
            wanted = "a run directory" if one else "a run directory or a directory of them"
            raise ValueError(f"{path} {what}; expected {wanted}")
        named = is_run_dir(path)
        runs = [path] if named else _search(path, _MAX_DEPTH, notes)
        if not runs:
            why = f"; {notes[-1]}" if notes else ""  # e.g. its runs are links, not followed
            raise ValueError(
                f"{path} is not a cosil run directory (no config.json or metrics.csv) and "
                f"contains none (searched {_MAX_DEPTH} levels deep){why}"
            )
        seen = {f.resolve() for f, _ in found}
        found.extend((r, named) for r in runs if r.resolve() not in seen)
    return found


def _search(path: Path, depth: int, notes: list[str]) -> list[Path]:
    if depth == 0:
        return []
    try:
        children = sorted(p for p in path.iterdir() if not p.name.startswith("."))
    except OSError as exc:
        notes.append(f"{path}: not searched: {exc.strerror or exc}")
        return []
    out: list[Path] = []
    for child in children:
        if child.is_symlink():
            if child.is_dir():
                notes.append(f"{child}: a symbolic link, not followed (name it to report it)")
            continue
        if child.is_dir():
            out.extend([child] if is_run_dir(child) else _search(child, depth - 1, notes))
    return out
