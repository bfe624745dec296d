"""Argument types, output-path checks and exit codes shared by the commands."""

from __future__ import annotations

import argparse
import os
import re
import shlex
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from cosil.envs import cosil_command
from cosil.runs.files import check_names, creatable_under
from cosil.runs.runlog import printable
from cosil.runs.signals import signal_exit_code


def at_least(minimum: int) -> Callable[[str], int]:
    """An argparse type: an integer >= ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < minimum:
            raise argparse.ArgumentTypeError(f"{text!r} is not allowed; an integer >= {minimum}")
        return value

    return parse


def frame_size(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"(\d{1,5})x(\d{1,5})", text)
    if not m or not all(16 <= int(v) <= 8192 for v in m.groups()):
        raise argparse.ArgumentTypeError(
            f"size = {text[:40]!r}; allowed: WIDTHxHEIGHT, each from 16 to 8192"
        )
    return int(m[1]), int(m[2])


def pixels(text: str) -> int:
    """An image side in pixels: 16 to 8192."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 16 <= value <= 8192:
        raise argparse.ArgumentTypeError(f"{text!r}; allowed: an integer from 16 to 8192")
    return value


def check_out_dir(out: str | os.PathLike[str], flag: str) -> None:
    """``out`` is (or can be created as) a writable directory: else a ValueError naming it."""
    if not str(out).strip():
        raise ValueError(f"{flag} {str(out)!r} is empty; name a directory")
    path = Path(out)
    check_names(path, flag)
    if path.is_symlink():
        raise ValueError(
            f"{flag} {path} is a symbolic link; cosil never writes through links: name the "
            "directory itself, or a new one"
        )
    if path.exists() and not path.is_dir():
        raise ValueError(f"{flag} {path} exists and is not a directory; choose a directory")
    parent = next((p for p in (path, *path.parents) if p.exists()), Path("."))
    cause = "not a directory" if not parent.is_dir() else creatable_under(parent)
    if cause is not None:
        raise ValueError(f"{flag} {path}: {parent} is not a writable directory ({cause})")


def check_out_file(out: str | os.PathLike[str], flag: str, suffixes: Sequence[str]) -> None:
    """``out`` names a file with one of ``suffixes`` in an existing, writable directory."""
    path = Path(out)
    check_names(path, flag)
    if path.suffix.lower() not in suffixes:
        raise ValueError(f"{flag} {path}: allowed file types {list(suffixes)}")
    if path.is_dir():
        raise ValueError(f"{flag} {path} is a directory; name a file")
    if not path.parent.is_dir():
        what = "is not a directory" if os.path.lexists(path.parent) else "does not exist"
        raise ValueError(f"{flag} {path}: {path.parent} {what}")
    if not os.access(path.parent, os.W_OK | os.X_OK):
        raise ValueError(f"{flag} {path}: the directory {path.parent} is not writable")


def report_hint(path: Path, robot: str) -> str:
    """Where a finished run's results are and the command that reports them."""
    cosil = cosil_command(robot)
    # The report's default folder: NAME-report in the current directory.
    name = f"{Path(path).resolve().name}-report"
    return f"results in {path}/ ({cosil} report {shlex.quote(str(path))} writes {name}/ here)"


def note_resume(exc: BaseException, out: str | Path, robot: str) -> None:
    """An abort (a second Ctrl-C) of the run in ``out`` says what continues it, once the run
    exists."""
    if (Path(out) / "config.json").is_file():
        exc.add_note(f"continue with {cosil_command(robot)} resume {shlex.quote(str(out))}")


def stopped_exit_code(session: Any) -> int:
    """0 for a run that finished; for one stopped by a signal (checkpointed, to be resumed),
    128 + the signal's number, as a shell reports a process the signal ended: a job script or
    scheduler can tell "finished" from "pre-empted" (``cosil sweep`` exits likewise)."""
    if session is None or session.run_dir.status == "completed" or session.stop is None:
        return 0
    name = session.stop.signal_name
    cosil = cosil_command(session.config.robot)
    out = printable(f"{session.run_dir.path}", keep="")
    print(f"stopped ({name}); continue with {cosil} resume {out}", file=sys.stderr)
    return signal_exit_code(name)


def stopped_while_preparing(exc: Any, out: str | os.PathLike[str], robot: str | None) -> int:
    """A signal stopped the shared bootstrap a run was preparing: say so, exit as it does."""
    cosil = cosil_command(robot)
    print(printable(f"{exc}; continue with {cosil} resume {out}"), file=sys.stderr)
    return signal_exit_code(exc.signal_name)
