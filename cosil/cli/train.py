"""``cosil train ROBOT`` and ``cosil resume DIR``: run (or continue) Algorithm 1."""

from __future__ import annotations

import argparse
import os
from typing import Any

from cosil.cli.flags import config_flags, config_overrides
from cosil.coadapt.config import METHODS
from cosil.coadapt.presets import SIZE_PRESETS


def run_train(args: argparse.Namespace) -> int:
    from cosil.coadapt.presets import make_config
    from cosil.runs.lifecycle import train

    overrides = config_overrides(args)
    if args.design_sequence is not None:
        from cosil.runs.replay import read_design_sequence

        overrides["design_sequence"] = read_design_sequence(args.design_sequence)
    config = make_config(args.robot, args.method, args.preset, args.seed, **overrides)
    out = args.out or os.path.join("runs", f"{args.robot}-{args.method}-seed{args.seed}")
    session = train(config, out)
    print(
        f"results in {session.run_dir.path}/ (cosil report {session.run_dir.path} --out "
        f"{session.run_dir.path}/report)"
    )
    return 0


def run_resume(args: argparse.Namespace) -> int:
    from cosil.runs.lifecycle import resume

    session = resume(args.dir, restart=args.restart, designs=args.designs)
    if session is None:
        print(f"{args.dir}: the run is already complete")
    return 0


def add_parsers(subparsers: Any, robots: list[str]) -> None:
    train = subparsers.add_parser(
        "train",
        help="run a co-design experiment (Algorithm 1)",
        description="Co-design ROBOT with METHOD. Every config field can be set by a flag; "
        "unset fields take the preset's value (paper: the paper's settings for the robot).",
    )
    train.add_argument("robot", choices=robots)
    train.add_argument("--method", default="cosil", choices=METHODS)
    train.add_argument("--seed", type=int, default=0)
    train.add_argument(
        "--preset",
        default="paper",
        choices=list(SIZE_PRESETS),
        help="run size: paper, quick (about 15 min here) or smoke (tests)",
    )
    train.add_argument(
        "--out",
        default=None,
        help="run directory (default runs/ROBOT-METHOD-seedN); must not exist",
    )
    train.add_argument(
        "--design-sequence",
        default=None,
        metavar="FILE",
        help="replay the designs another run trained after its bootstrap (its designs.jsonl) "
        "instead of choosing them: compares learning on the same designs (config field "
        "design_sequence)",
    )
    config_flags(train)
    train.set_defaults(run=run_train)

    resume = subparsers.add_parser("resume", help="continue a run from its newest valid checkpoint")
    resume.add_argument("dir", help="the run directory")
    resume.add_argument(
        "--designs",
        type=int,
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
    resume.set_defaults(run=run_resume)
