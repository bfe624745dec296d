"""What the sweep reads from run directories (state, status, designs, progress), and the
repairs a killed attempt needs before its run directory can be trained or resumed."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from cosil.runs.atomic import TMP_SUFFIX

__all__ = [
    "clear_unstarted",
    "episodes_done",
    "has_checkpoint_files",
    "last_write",
    "read_designs",
    "run_dir_state",
    "run_status",
]

#: What ``RunDir.create`` writes before the first episode.
_UNSTARTED = {"config.json", "status", ".write-test", ".lock"}


def run_dir_state(path: Path) -> str:
    """``new`` (absent, or never started), ``completed``, ``resumable`` or ``foreign``."""
    if not path.exists():
        return "new"
    files = [p for p in path.rglob("*") if p.is_file()]
    if not (path / "config.json").is_file():
        return "foreign" if files else "new"
    status = (path / "status").read_text().split("\n", 1)[0] if (path / "status").is_file() else ""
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
        return (run_dir / "status").read_text(encoding="utf-8").split("\n", 1)[0].strip()
    except FileNotFoundError:
        return None


def read_designs(run_dir: Path) -> list[dict[str, Any]]:
    """The records of ``designs.jsonl`` (a torn last line is left out)."""
    path = run_dir / "designs.jsonl"
    if not path.is_file():
        return []
    out = []
    for line in path.read_text(encoding="utf-8").split("\n")[:-1]:
        if line.strip():
            out.append(json.loads(line))
    return out


def episodes_done(run_dir: Path) -> int:
    try:
        return max(0, (run_dir / "metrics.csv").read_bytes().count(b"\n") - 1)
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
    for p in sorted(path.rglob("*"), reverse=True):
        if p.is_dir():
            p.rmdir()  # fails if anything unexpected is inside: never delete real results
        elif p.parent == path and (p.name in _UNSTARTED or p.name.endswith(TMP_SUFFIX)):
            p.unlink()
        else:
            raise RuntimeError(f"{path}: unexpected {p} in an unstarted run directory")


def has_checkpoint_files(path: Path) -> bool:
    """Whether the run wrote any checkpoint (usable or not); read-only."""
    return any((path / "checkpoints").glob("ckpt-*.cosil"))
