"""The human log: ``log.txt`` in the run directory plus the console, via stdlib logging.

Records logged with ``extra={FILE_ONLY: True}`` go to the file only (used for per-episode lines
while a live progress bar already shows them on the console). Python warnings are captured
into the log so that e.g. a skipped corrupt checkpoint is recorded in log.txt.
"""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path
from typing import TextIO

from cosil.runs.atomic import open_nofollow

__all__ = ["FILE_ONLY", "close_run_logger", "printable", "setup_run_logger"]

FILE_ONLY = "cosil_file_only"
_MARK = "_cosil_run_handler"
_FORMAT = "%(asctime)s %(levelname)-7s %(name)s: %(message)s"


class _CurrentStderrHandler(logging.StreamHandler):
    """Writes to whatever ``sys.stderr`` is at emit time.

    rich's live display swaps sys.stderr for a proxy that prints above the bar; a handler that
    captured the original stream at setup would scribble over the bar instead.
    """

    def __init__(self) -> None:
        super().__init__(sys.stderr)

    @property  # type: ignore[override]
    def stream(self) -> TextIO:
        return sys.stderr

    @stream.setter
    def stream(self, value: TextIO) -> None:  # StreamHandler.__init__ assigns it
        pass


class _NoFollowFileHandler(logging.FileHandler):
    """Appends to the log file without following a symlink planted in its place."""

    def _open(self) -> TextIO:
        fd = open_nofollow(self.baseFilename, os.O_WRONLY | os.O_APPEND | os.O_CREAT)
        return os.fdopen(fd, "a", encoding=self.encoding)


def printable(text: str, keep: str = "\t\n") -> str:
    """``text`` with control characters but ``keep`` escaped (``\x1b`` for ESC): untrusted text
    from a run folder (a path, a status line) can then neither forge a line nor drive the
    terminal (cursor moves, colours, the clipboard)."""
    return "".join(c if c.isprintable() or c in keep else repr(c)[1:-1] for c in text)


class _OneLineFormatter(logging.Formatter):
    """One record, one line: control characters in messages (which may carry untrusted text
    such as paths or config values) are escaped, so no message can forge a log line."""

    def formatMessage(self, record: logging.LogRecord) -> str:  # noqa: N802 - stdlib name
        return printable(super().formatMessage(record), keep="\t")


def _console_filter(record: logging.LogRecord) -> bool:
    return not getattr(record, FILE_ONLY, False)


def setup_run_logger(
    log_path: str | os.PathLike[str] | None,
    *,
    name: str = "cosil",
    level: int = logging.INFO,
    console: bool = True,
) -> logging.Logger:
    """Configure logger ``name`` to append to ``log_path`` and (optionally) the console.

    Idempotent: handlers from an earlier call are replaced. Resuming appends to the same file.
    """
    logger = logging.getLogger(name)
    close_run_logger(logger)
    logger.setLevel(level)
    logger.propagate = False  # the run owns its output; avoid duplicates via the root logger
    fmt = _OneLineFormatter(_FORMAT, datefmt="%Y-%m-%d %H:%M:%S")
    handlers: list[logging.Handler] = []
    if log_path is not None:
        handlers.append(_NoFollowFileHandler(Path(log_path), mode="a", encoding="utf-8"))
    if console:
        ch = _CurrentStderrHandler()
        ch.addFilter(_console_filter)
        handlers.append(ch)
    for h in handlers:
        h.setFormatter(fmt)
        setattr(h, _MARK, True)
        logger.addHandler(h)
    logging.captureWarnings(True)
    warn_logger = logging.getLogger("py.warnings")
    warn_logger.propagate = False  # else the root's last-resort handler prints them twice
    for h in handlers:
        warn_logger.addHandler(h)
    return logger


def close_run_logger(logger: logging.Logger | str = "cosil") -> None:
    """Remove and close the handlers ``setup_run_logger`` added."""
    if isinstance(logger, str):
        logger = logging.getLogger(logger)
    warn_logger = logging.getLogger("py.warnings")
    for h in [h for h in logger.handlers if getattr(h, _MARK, False)]:
        logger.removeHandler(h)
        if h in warn_logger.handlers:
            warn_logger.removeHandler(h)
        h.close()
    if not any(getattr(h, _MARK, False) for h in warn_logger.handlers):
        logging.captureWarnings(False)
        warn_logger.propagate = True
