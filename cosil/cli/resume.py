"""``cosil resume DIR``: continue a run from its newest usable checkpoint."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from cosil.cli.sizes import (
    at_least,
    note_resume,
    report_hint,
    stopped_exit_code,
    stopped_while_preparing,
)


def run_resume(args: argparse.Namespace) -> int:
    from cosil.runs.lifecycle import StoppedBySignal, resume

    try:
        session = resume(
            args.dir, restart=args.restart, designs=args.designs, cache_dir=args.cache_dir
        )
    except StoppedBySignal as exc:
        return stopped_while_preparing(exc, args.dir, _robot_of(args.dir))
    except KeyboardInterrupt as exc:
        note_resume(exc, args.dir, _robot_of(args.dir))
        raise
    if session is None:
        again = " (--restart does not redo a completed run: train it into a new --out)"
        print(f"{args.dir}: the run is already complete{again if args.restart else ''}")
    code = stopped_exit_code(session)
    if code == 0 and session is not None:
        print(report_hint(session.run_dir.path, session.config.robot))
    return code


def add_parser(subparsers: Any) -> None:
    resume = subparsers.add_parser(
        "resume",
        help="continue a run from its newest valid checkpoint",
        description="Continue the run in DIR from its newest checkpoint that verifies. A run "
        "it cannot continue (no usable checkpoint, an edited config.json) is refused before "
        "anything in DIR changes.",
    )
    resume.add_argument("dir", help="the run directory")
    resume.add_argument(
        "--designs",
        type=at_least(0),
        default=None,
        metavar="N",
        help="extend the run to N optimised designs (at least its current number); "
        "recorded in config.json and meta.json",
    )
    resume.add_argument(
        "--restart",
        action="store_true",
        help="start the run over from episode 0, dropping its rows (for a run with no usable "
        "checkpoint, which resume otherwise refuses, changing nothing)",
    )
    resume.add_argument(
        "--cache-dir",
        default=None,
        metavar="DIR",
        help="use DIR as the cache for this process instead of the run's cache_dir (e.g. a "
        "run copied from another machine); the cache only holds the shared expert "
        "demonstrations and bootstrap runs, checked against their keys, so no result "
        "changes; config.json keeps its value, meta.json records DIR",
    )
    resume.set_defaults(run=run_resume)


def _robot_of(run_dir: str) -> str:
    """The run's robot (for the hint's --robot-module), or "" where config.json says none."""
    from cosil.runs.files import read_json

    try:
        config = read_json(Path(run_dir) / "config.json")
    except (OSError, ValueError):
        return ""
    return str(config.get("robot", "")) if isinstance(config, dict) else ""
