"""``cosil train ROBOT``: run Algorithm 1 (``cosil resume DIR`` continues a run: resume.py)."""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any

from cosil.cli.flags import config_flags, config_overrides
from cosil.cli.sizes import (
    note_resume,
    report_hint,
    stopped_exit_code,
    stopped_while_preparing,
)
from cosil.coadapt.config import METHODS
from cosil.coadapt.presets import SIZE_PRESETS


def run_train(args: argparse.Namespace) -> int:
    from cosil.cli.config_file import OWN, resolve_config
    from cosil.runs.lifecycle import StoppedBySignal, train

    own = {name: getattr(args, name) for name in OWN if getattr(args, name) is not None}
    config = resolve_config(
        args.config,
        own,
        config_overrides(args),
        sequence_file=args.design_sequence_file,
        note=lambda message: print(f"cosil: {message}", file=sys.stderr),  # stdout: the config
    )
    if args.print_config:
        print(json.dumps(config.to_dict(), indent=2, allow_nan=False, ensure_ascii=False))
        return 0
    # a smoke or quick run never lands in (or resumes) the paper-size run's folder
    size = "" if config.preset == "paper" else f"-{config.preset}"
    name = f"{config.robot}-{config.method}{size}-seed{config.seed}"
    out = args.out or os.path.join("runs", name)
    try:
        session = train(config, out)
    except StoppedBySignal as exc:
        return stopped_while_preparing(exc, out, config.robot)
    except KeyboardInterrupt as exc:
        note_resume(exc, out, config.robot)
        raise
    code = stopped_exit_code(session)
    if code == 0:
        print(report_hint(session.run_dir.path, config.robot))
    return code


def add_parser(subparsers: Any, robots: list[str]) -> None:
    train = subparsers.add_parser(
        "train",
        # The full usage lists every config flag (~46 lines) above each one-line error.
        usage="%(prog)s [ROBOT] [--method M] [--seed N] [--preset P] [--config FILE] [options]",
        help="run a co-design experiment (Algorithm 1)",
        description="Co-design ROBOT with METHOD. Every config field can be set by a flag; "
        "unset fields take the --config file's value (rebased where ROBOT, --method, --preset "
        "or --reward-scale differ from the file's; see --config), else the preset's (paper: "
        "the paper's settings for the robot).",
    )
    train.add_argument("robot", nargs="?", default=None, choices=robots, help="(or from --config)")
    train.add_argument("--method", default=None, choices=METHODS, help="(default cosil)")
    train.add_argument("--seed", type=int, default=None, help="(default 0)")
    train.add_argument(
        "--preset",
        default=None,
        choices=list(SIZE_PRESETS),
        help="run size: paper (default), quick (about 15 min here) or smoke (tests)",
    )
    train.add_argument(
        "--config",
        default=None,
        metavar="FILE",
        help="config file as the base: a run's config.json, or JSON/TOML of flat field names "
        "(lr, pso_particles); fields it leaves out take the preset's value. ROBOT, --method, "
        "--preset or --reward-scale other than the file's rebase it: each field on which the "
        "old and new presets differ takes the new preset's value (--method coadapt: omega 0), "
        "every other field keeps the file's. Field flags win over both (omega_opt follows "
        "--omega unless --omega-opt is given or the file sets it apart from omega). Its "
        "cache_dir is not used (a path of the machine that ran it): --cache-dir sets one",
    )
    train.add_argument(
        "--print-config",
        action="store_true",
        help="print the resolved config (as config.json would hold it) and exit; nothing runs",
    )
    train.add_argument(
        "--out",
        default=None,
        help="run directory (default runs/ROBOT-METHOD-seedN, runs/ROBOT-METHOD-PRESET-seedN for "
        "the quick and smoke presets); must be new or empty",
    )
    train.add_argument(
        "--design-sequence",
        dest="design_sequence_file",
        default=None,
        metavar="FILE",
        help="replay the designs another run trained after its bootstrap (its designs.jsonl) "
        "instead of choosing them: compares learning on the same designs (config field "
        "design_sequence); designs defaults to the number it holds unless --designs or "
        "--config sets it",
    )
    config_flags(train)
    train.set_defaults(run=run_train)
