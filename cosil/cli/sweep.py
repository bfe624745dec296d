"""``cosil sweep``: a grid of robots x methods x seeds, locally or on a Ray cluster."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from cosil.analysis.discovery import is_run_dir
from cosil.cli.flags import config_flags, config_overrides
from cosil.cli.sizes import check_out_dir, signal_exit_code
from cosil.coadapt.config import METHODS
from cosil.coadapt.presets import SIZE_PRESETS
from cosil.envs import ROBOT_MODULES_ENV, ROBOTS
from cosil.sweep import ENGINES, SweepSpec, run_sweep


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``cosil sweep`` to an ``add_subparsers()`` object."""
    p = subparsers.add_parser(
        "sweep",
        help="run a grid of robots x methods x seeds, locally or on a Ray cluster",
        # the full usage lists every config flag (~46 lines) above each one-line error
        usage="%(prog)s --robots R [R ...] --methods M [M ...] [--seeds S ...] --out OUT [options]",
        description="Expand robots x methods x seeds into runs, each its own run directory "
        "OUT/ROBOT-METHOD-seedN, and execute them. Rerunning the same command skips completed "
        "runs, resumes interrupted ones and retries failed ones. Config-field flags apply to "
        "every run.",
    )
    p.add_argument(
        "--robots",
        nargs="+",
        required=True,
        metavar="ROBOT",
        help=f"robots: {', '.join(sorted(ROBOTS))}",
    )
    p.add_argument(
        "--methods",
        nargs="+",
        required=True,
        metavar="METHOD",
        help=f"methods: {', '.join(METHODS)}",
    )
    p.add_argument(
        "--seeds",
        nargs="+",
        default=["0-3"],
        metavar="SEEDS",
        help="seeds and ranges, e.g. 0-3 or 0 1 2 (default 0-3)",
    )
    p.add_argument(
        "--preset",
        default="paper",
        choices=list(SIZE_PRESETS),
        help="run size: paper (default), quick or smoke",
    )
    p.add_argument("--out", required=True, help="sweep directory (created; reused to continue)")
    _engine_arguments(p)
    config_flags(p)
    # The sweep keeps its shared data beside its runs unless told otherwise (plan.py).
    for action in p._actions:
        if action.dest == "cache_dir":
            action.help = "shared experts and bootstrap runs (default OUT/.cache)"
    p.set_defaults(run=run)
    return p


def _engine_arguments(p: argparse.ArgumentParser) -> None:
    """Where and how the runs execute: engine, parallelism, resources, retries."""
    p.add_argument(
        "--engine",
        default="local",
        choices=list(ENGINES),
        help="local: worker processes on this machine; ray: Ray tasks",
    )
    p.add_argument(
        "--address",
        default=None,
        metavar="HEAD_IP:PORT",
        help="with --engine ray, required: the address of a Ray cluster you started and "
        "secured (or set RAY_ADDRESS); cosil never starts a Ray instance of its own",
    )
    p.add_argument(
        "--parallel",
        type=int,
        default=None,
        metavar="K",
        help="local: worker processes (default: cores / cpus-per-run); "
        "ray: most jobs in flight (default: as many as the cluster fits)",
    )
    p.add_argument(
        "--cpus-per-run",
        type=int,
        default=None,
        metavar="C",
        help="cores (and threads) per run (local default: cores / parallel; ray: 1)",
    )
    p.add_argument(
        "--gpus-per-run",
        type=float,
        default=0.0,
        metavar="G",
        help="ray: GPUs per run (may be a fraction; default 0: CPU only); local: refused, "
        "the K workers share this machine's GPU if JAX sees one",
    )
    p.add_argument(
        "--retries",
        type=int,
        default=2,
        help="a run that failed 1 + RETRIES times is not started again (default 2)",
    )
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="print each run's state and what would be done; start nothing",
    )


def spec_from_args(args: argparse.Namespace) -> SweepSpec:
    return SweepSpec(
        robots=args.robots,
        methods=args.methods,
        seeds=args.seeds,
        out=Path(args.out),
        preset=args.preset,
        overrides=config_overrides(args),
        engine=args.engine,
        address=args.address,
        parallel=args.parallel,
        cpus_per_run=args.cpus_per_run,
        gpus_per_run=args.gpus_per_run,
        retries=args.retries,
    )


def _check_robot_modules() -> None:
    """A robot module named by module name must be importable by the sweep's jobs."""
    from cosil.sweep.spawn import unreachable_robot_modules

    listed = os.environ.get(ROBOT_MODULES_ENV, "").split(os.pathsep)
    unreachable = unreachable_robot_modules([m for m in listed if m and not m.endswith(".py")])
    if unreachable:
        name, found = unreachable[0]
        raise ValueError(
            f"--robot-module {name}: found at {found} through the working folder, which a "
            "sweep's jobs do not search (they start with python -P, so that a file planted "
            f"where cosil runs is never imported); name its file instead: --robot-module {found}"
        )


def run(args: argparse.Namespace) -> int:
    check_out_dir(args.out, "--out")
    _check_robot_modules()
    if is_run_dir(Path(args.out)):
        raise ValueError(
            f"--out {args.out} is a cosil run directory; a sweep needs a directory of its own"
        )
    result = run_sweep(spec_from_args(args), dry_run=args.dry_run)
    if args.dry_run or result.ok:
        return 0
    return signal_exit_code(result.signal_name) if result.stopped else 1
