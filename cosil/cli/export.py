"""``cosil export RUN [--design best|last|ID] --out DIR``: a design and its policy, as files."""

from __future__ import annotations

import argparse
import os
import shlex
from pathlib import Path
from typing import Any


def run(args: argparse.Namespace) -> int:
    from cosil.analysis.discovery import discover_runs
    from cosil.analysis.results import load_run, resolve_design
    from cosil.runs.export import check_design, check_out, export_design

    check_out(args.out)  # before any work: a link, or a folder with other files, is refused
    check_design(args.design, "--design")
    dirs = discover_runs([args.run_dir], one=True)
    if len(dirs) != 1 or Path(dirs[0]).resolve() != Path(args.run_dir).resolve():
        raise ValueError(
            f"{args.run_dir} is not one run directory (found {len(dirs)} inside); "
            "cosil export takes one run directory"
        )
    run_data = load_run(dirs[0])
    record = resolve_design(run_data, args.design)
    out = export_design(dirs[0], record.design_id, record.design, record.score, args.out)
    print(
        f"wrote {out}/ (robot.xml, design.json, policy.npz, policy.json): design "
        f"{record.design_id}, score {record.score:.1f}; run it with "
        f"{run_exported_command(out, run_data.robot)}"
    )
    return 0


def run_exported_command(out: str | Path, robot: str) -> str:
    """The example's command for the bundle ``out``: a robot of the user's own needs its
    module, which the script takes once as a flag (several: through the variable it reads)."""
    from cosil.envs import ROBOT_MODULES_ENV, robot_modules

    modules = robot_modules(robot)
    command = f"python examples/run_exported.py {shlex.quote(str(out))}"
    if len(modules) == 1:
        return f"{command} --robot-module {shlex.quote(modules[0])}"
    if modules:
        return f"{ROBOT_MODULES_ENV}={shlex.quote(os.pathsep.join(modules))} {command}"
    return command


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``cosil export RUN [--design best|last|ID] --out DIR``."""
    p = subparsers.add_parser(
        "export",
        help="write a run's design and its policy as robot.xml (MJCF), design.json, "
        "policy.npz and policy.json (how to build the observation from MuJoCo's data), usable "
        "without cosil",
        description="Write one design of a run and the policy trained on it to DIR: "
        "robot.xml (the environment's MuJoCo model at that design, its start state as the "
        "keyframe 'start'), design.json, policy.npz (plain arrays) and policy.json (how "
        "to compute an action from them). examples/run_exported.py runs it with numpy.",
        usage="%(prog)s RUN [--design best|last|ID] --out DIR",
    )
    p.add_argument("run_dir", metavar="RUN", help="run directory")
    p.add_argument("--design", default="best", help="best, last or a design id (default best)")
    p.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="folder to write (new, empty, or an earlier export; never a link)",
    )
    p.set_defaults(run=run)
    return p
