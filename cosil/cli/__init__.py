"""The ``cosil`` command line: one module per command, each with ``add_parser`` and ``run``."""

from __future__ import annotations

import argparse
import os
import shlex
import signal
import sys

DESCRIPTION = (
    "Co-design robot bodies and behaviour with self-imitation learning (CoSIL) and its "
    "baselines: train a run, resume it, sweep robots x methods x seeds, report the "
    "results with intervals, plots and videos, and export a design with its policy. "
    "`cosil COMMAND --help` for each command."
)


def build_parser() -> argparse.ArgumentParser:
    # The commands are imported here, not with this package: `cosil --version` needs none.
    import cosil
    from cosil.cli import demo, export, render, report, resume, sweep, train, video

    robots = sorted(cosil.envs.ROBOTS)
    parser = argparse.ArgumentParser(prog="cosil", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"cosil {cosil.__version__}")
    parser.add_argument(
        "--robot-module",
        action="append",
        default=[],
        metavar="FILE_OR_MODULE",
        help="import a module that registers robots of your own (cosil.envs.register_robot) "
        "before the command: a .py file or a module name; repeatable. Also read from "
        "$COSIL_ROBOT_MODULES (separated by ':'), and passed on to sweep jobs",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    demo.add_parser(sub, robots)
    render.add_parser(sub, robots)
    train.add_parser(sub, robots)
    resume.add_parser(sub)
    report.add_parser(sub)
    video.add_parser(sub)
    export.add_parser(sub)
    sweep.add_parser(sub)
    return parser


def _import_robot_modules(argv: list[str]) -> None:
    """The ``--robot-module`` files or modules of ``argv`` (and ``$COSIL_ROBOT_MODULES``),
    imported so that their robots are registered before the parser lists the robots."""
    import cosil

    _check_robot_module_place(argv)
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--robot-module", action="append", default=[])
    known, _ = pre.parse_known_args(argv)
    cosil.envs.import_robot_modules(known.robot_module)


def _check_robot_module_place(argv: list[str]) -> None:
    """ValueError for a ``--robot-module`` after the command: a flag of ``cosil`` itself, which
    the command's own parser would call an unrecognized argument."""
    i = 0
    while i < len(argv) and argv[i].startswith("-"):  # cosil's own flags, then the command
        i += 2 if argv[i] == "--robot-module" else 1
    before, rest = argv[: i + 1], argv[i + 1 :]
    for j, arg in enumerate(rest):
        if arg == "--robot-module" or arg.startswith("--robot-module="):
            value = arg.partition("=")[2] or (rest[j + 1] if j + 1 < len(rest) else "FILE")
            moved = [*before[:-1], "--robot-module", value, *before[-1:]]
            moved += [
                a for k, a in enumerate(rest) if k != j and not (k == j + 1 and "=" not in arg)
            ]
            raise ValueError(
                f"--robot-module {value} comes after the command {before[-1]!r}; it is cosil's "
                f"own flag and goes before the command: {shlex.join(['cosil', *moved])}"
            )


#: The exit status of an abort (a second Ctrl-C), as a shell reports a process SIGINT ended.
ABORTED = 128 + signal.SIGINT


def main(argv: list[str] | None = None) -> int:
    """``cosil`` as a function (scripts and tests call it in a process that lives on): the
    command's exit status."""
    try:
        return _command(sys.argv[1:] if argv is None else argv)
    except KeyboardInterrupt as exc:  # a Ctrl-C no session turned into a checkpoint and a stop
        _say_aborted(exc)
        return ABORTED


def console() -> None:
    """The ``cosil`` command (and ``python -m cosil``): :func:`main`, ending the process.

    After an abort it ends at once, without the exit handlers of the libraries loaded (JAX's,
    Python's thread joins): the interrupt may have landed inside one of their locks, and the
    handler would wait on it forever. The run's own files are closed and its status written by
    then; only the process ends early."""
    try:
        code = _command(sys.argv[1:])
    except KeyboardInterrupt as exc:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a third Ctrl-C would undo this
        _say_aborted(exc)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(ABORTED)
    sys.exit(code)


def _say_aborted(exc: KeyboardInterrupt) -> None:
    from cosil.runs.runlog import printable  # notes may quote a run folder's text

    notes = "".join(f"; {n}" for n in getattr(exc, "__notes__", ()))
    print(printable(f"cosil: aborted{notes}"), file=sys.stderr)


def _command(argv: list[str]) -> int:
    """The command ``argv`` names, run: its exit status (a Ctrl-C passes through)."""
    if argv == ["--version"]:  # answered before the commands (and JAX) are imported
        from cosil import __version__

        print(f"cosil {__version__}")
        return 0
    from cosil.envs.base import RenderingUnavailable
    from cosil.runs.atomic import RunDirError
    from cosil.runs.runlog import printable  # messages may quote a run folder's text

    try:
        _import_robot_modules(argv)
    except ValueError as err:
        print(printable(f"cosil: error: {err}"), file=sys.stderr)
        return 2
    from cosil.cli.flags import show_defaults

    helped = "train" in argv and {"-h", "--help"} & set(argv)  # each field's default, resolved
    show_defaults(argv[argv.index("train") + 1 :] if helped else None)
    args = build_parser().parse_args(argv)  # the robots' names are choices: registered first
    try:
        return args.run(args)
    except (ValueError, RenderingUnavailable, RunDirError) as err:  # clear message, no trace
        print(printable(f"cosil: error: {err}"), file=sys.stderr)
        return 2
