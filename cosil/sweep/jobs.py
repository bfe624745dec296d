"""What the scheduler hands an engine, and what it gets back.

A *job* is either one co-design run (train it, or resume it from its checkpoints) or the shared
preparation of a group of runs (:func:`cosil.runs.lifecycle.prepare_shared`).
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

from cosil.runs.atomic import RunDirError, open_nofollow

__all__ = ["REFUSED", "STOP_GRACE_S", "Job", "Outcome", "refusal"]

#: Seconds a stopped child gets to checkpoint and exit before it is killed.
STOP_GRACE_S = 300.0

#: The exit code of a job that refused its input (a config, a robot, a file it cannot use), as
#: ``cosil`` exits 2: the same job would refuse again, so it is not retried.
REFUSED = 2
_REFUSAL_PREFIX = "cosil: error: "


def refusal(log_path: str) -> str | None:
    """The refusal a job's log ends with (its last ``cosil: error:`` line), if any; read from
    its last 64 KiB, never through a link planted in its place."""
    try:
        fd = open_nofollow(log_path, os.O_RDONLY)
    except (OSError, RunDirError):
        return None
    try:
        size = os.fstat(fd).st_size
        tail = os.pread(fd, 65536, max(0, size - 65536))
    finally:
        os.close(fd)
    lines = tail.decode("utf-8", "replace").splitlines()
    found = [ln[len(_REFUSAL_PREFIX) :] for ln in lines if ln.startswith(_REFUSAL_PREFIX)]
    return found[-1][:500] if found else None


@dataclasses.dataclass(frozen=True)
class Job:
    """One unit of work: ``kind`` is ``run`` or ``prepare``; ``payload`` is JSON-able."""

    kind: str
    name: str
    attempt: int
    payload: dict[str, Any]
    log_path: str
    result_path: str
    cpus: int = 1
    gpus: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Job:
        return cls(**d)


@dataclasses.dataclass
class Outcome:
    """How a job's process ended. ``returncode`` None: it never ran or its task was lost."""

    returncode: int | None
    wall_time: float
    host: str
    cpus: list[int] | None
    error: str = ""
    stopped: bool = False  #: the sweep asked it to stop

    @property
    def ok(self) -> bool:
        return self.returncode == 0
