"""A robot's state observation as data: which ``MjData`` arrays, from which row, clipped how.

The four robots declare their observation as :class:`ObsPart` s, so that the same
declaration builds it in the environment and is written into an export's ``policy.json``: any
MuJoCo program can then rebuild the observation from ``robot.xml`` alone."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["AFTER_STEP", "ObsPart", "observe"]

#: ``MjData`` arrays that ``mj_step`` leaves stale: ``mj_rnePostConstraint`` fills them
AFTER_STEP = frozenset({"cacc", "cfrc_int", "cfrc_ext"})


@dataclasses.dataclass(frozen=True)
class ObsPart:
    """``MjData.<field>[start:]``, flattened row by row (a per-body array: ``start=1`` leaves
    the world body out), clipped to ``[-clip, clip]`` where ``clip`` is given."""

    field: str
    start: int = 0
    clip: float | None = None

    def read(self, data: Any) -> NDArray[np.float64]:
        values = np.asarray(getattr(data, self.field))[self.start :].ravel()
        return values if self.clip is None else np.clip(values, -self.clip, self.clip)

    def recipe(self) -> dict[str, Any]:
        """What ``policy.json`` says of this part."""
        return {"field": self.field, "rows_from": self.start, "clip": self.clip}


def observe(data: Any, parts: Sequence[ObsPart]) -> NDArray[np.float64]:
    """The parts of ``data`` (an ``MjData``), in order, as one vector."""
    return np.concatenate([p.read(data) for p in parts])
