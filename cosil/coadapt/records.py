"""What a co-design run records and where it is: per-episode and per-design records, the
progress that continues a run exactly, and the timed steps between two designs."""

from __future__ import annotations

import time
from dataclasses import dataclass, field


@dataclass
class EpisodeRecord:
    """One row of the per-episode metrics."""

    design_id: int
    episode: int
    env_return: float
    il_return: float | None
    episode_length: int
    unstable: bool
    wall_time: float
    #: the episode's learning diagnostics (:data:`~cosil.coadapt.diagnostics.DIAGNOSTIC_FIELDS`)
    diagnostics: dict[str, float | None] = field(default_factory=dict)


@dataclass
class DesignRecord:
    """One finished design: its vector, how it was chosen and its score (Fig. 1)."""

    design_id: int
    design: list[float]
    phase: str  # "bootstrap", "optimised", "random" or "replayed" (design_sequence)
    score: float
    episodes: int
    env_returns: list[float]
    optimiser: dict | None
    wall_time: float
    #: Eq. (14) at the design split into its two terms, over the final swarm too
    surrogate: dict | None = None


@dataclass
class Progress:
    """Where the run is: enough, with the states, to continue it exactly."""

    design_id: int = 0
    design_episode: int = 0
    episode: int = 0
    phase: str = "bootstrap"
    optimiser: dict | None = None
    design_returns: list[float] = field(default_factory=list)
    surrogate: dict | None = None
    #: whether the current design was opened (population trained, design chosen)
    opened: bool = True
    done: bool = False


class PhaseTimes:
    """The steps between two designs with their wall-clock durations, for one log line."""

    def __init__(self) -> None:
        self.parts: list[str] = []
        self._last = time.perf_counter()

    def done(self, what: str) -> None:
        now = time.perf_counter()
        self.parts.append(f"{what} in {now - self._last:.0f} s")
        self._last = now

    def __str__(self) -> str:
        return "; ".join(self.parts)
