"""A live progress bar for the whole run (rich), silent when output is not a terminal.

Interactive (stderr is a TTY and ``CI`` is not set): one bar with the current design,
episode, last return, episodes/s and the ETA for the run. Non-interactive: nothing is drawn;
the caller's per-episode log line (``log_episode``) is the output instead, and it carries the
same numbers (``status_line``).

The rate is the average over this session (since ``__enter__``), not a short moving window:
episode cost jumps at design changes (SAIL pre-training), and a whole-run ETA should not.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable
from typing import Any

from cosil.runs.runlog import FILE_ONLY

__all__ = ["RunProgress", "format_duration", "is_interactive"]


def is_interactive(console: Any = None) -> bool:
    """True when a live display makes sense: a real terminal and not CI."""
    if os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no"):
        return False
    if console is None:
        from rich.console import Console

        console = Console(stderr=True)
    return bool(console.is_terminal) and not console.is_dumb_terminal


def format_duration(seconds: float | None) -> str:
    """``1d02h03m``, ``2h03m``, ``4m05s`` or ``-`` when unknown."""
    if seconds is None or seconds != seconds or seconds == float("inf"):
        return "-"
    s = int(round(seconds))
    d, s = divmod(s, 86400)
    h, s = divmod(s, 3600)
    m, s = divmod(s, 60)
    if d:
        return f"{d}d{h:02d}h{m:02d}m"
    if h:
        return f"{h}h{m:02d}m"
    return f"{m}m{s:02d}s"


class RunProgress:
    """``with RunProgress(total) as p: p.update(design=d, episode=e, ret=r)`` once per episode.

    ``completed`` is the number of episodes already done (resume). ``console`` is an optional
    rich Console (tests); ``clock`` a monotonic time source (tests).
    """

    def __init__(
        self,
        total_episodes: int,
        *,
        interactive: bool | None = None,
        completed: int = 0,
        console: Any = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not isinstance(total_episodes, int) or total_episodes < 1:
            raise ValueError(f"total_episodes = {total_episodes!r}; allowed: an int >= 1")
        if not isinstance(completed, int) or not 0 <= completed <= total_episodes:
            raise ValueError(f"completed = {completed!r}; allowed: 0..{total_episodes}")
        self.total = total_episodes
        self.completed = completed
        self._session_start_completed = completed
        self._console = console
        self.interactive = is_interactive(console) if interactive is None else interactive
        self._clock = clock
        self._t0: float | None = None
        self.design: Any = None
        self.episode: int | None = None
        self.ret: float | None = None
        self._progress: Any = None
        self._task: Any = None

    # -- numbers --------------------------------------------------------------------------
    @property
    def rate(self) -> float | None:
        """Episodes per second in this session (None before the first episode)."""
        done = self.completed - self._session_start_completed
        if self._t0 is None or done <= 0:
            return None
        elapsed = self._clock() - self._t0
        return done / elapsed if elapsed > 0 else None

    @property
    def eta_s(self) -> float | None:
        """Seconds until the whole run is done at the current rate."""
        r = self.rate
        return None if r is None else (self.total - self.completed) / r

    def status_line(self) -> str:
        r = self.rate
        ret = "-" if self.ret is None else f"{self.ret:.2f}"
        return (
            f"design {self.design if self.design is not None else '-'} "
            f"episode {self.episode if self.episode is not None else '-'} "
            f"[{self.completed}/{self.total}] return {ret} "
            f"{'-' if r is None else f'{r:.3g}'} ep/s ETA {format_duration(self.eta_s)}"
        )

    # -- display --------------------------------------------------------------------------
    def __enter__(self) -> RunProgress:
        self._t0 = self._clock()
        if self.interactive:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

            self._progress = Progress(
                TextColumn("[bold]{task.fields[where]}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("return {task.fields[ret]}"),
                TextColumn("{task.fields[rate]} ep/s"),
                TextColumn("ETA {task.fields[eta]}"),
                console=self._console,
                transient=False,
                refresh_per_second=2,
            )
            self._progress.start()
            self._task = self._progress.add_task(
                "run", total=self.total, completed=self.completed, **self._fields()
            )
        return self

    def _fields(self) -> dict[str, str]:
        r = self.rate
        return {
            "where": f"design {self.design if self.design is not None else '-'} "
            f"ep {self.episode if self.episode is not None else '-'}",
            "ret": "-" if self.ret is None else f"{self.ret:.1f}",
            "rate": "-" if r is None else f"{r:.3g}",
            "eta": format_duration(self.eta_s),
        }

    def update(
        self,
        *,
        design: Any = None,
        episode: int | None = None,
        ret: float | None = None,
        advance: int = 1,
    ) -> None:
        """Record a finished episode (``advance`` episodes done) and refresh the bar."""
        if design is not None:
            self.design = design
        if episode is not None:
            self.episode = episode
        if ret is not None:
            self.ret = float(ret)
        self.completed = min(self.total, self.completed + advance)
        if self._progress is not None:
            self._progress.update(self._task, completed=self.completed, **self._fields())

    def log_episode(self, logger: logging.Logger, message: str | None = None) -> None:
        """Log the per-episode line: always to log.txt, to the console only without a bar."""
        logger.info(message or self.status_line(), extra={FILE_ONLY: self.interactive})

    def __exit__(self, *exc: object) -> None:
        if self._progress is not None:
            self._progress.stop()
            self._progress = None
