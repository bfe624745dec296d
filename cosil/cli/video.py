"""``cosil video DIR --design best|last|ID [--out FILE.mp4]``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from cosil.analysis import results
from cosil.analysis.discovery import discover_runs
from cosil.analysis.results import load_run, resolve_design
from cosil.analysis.video import VIDEO_SIZE
from cosil.cli.sizes import at_least, check_out_file, frame_size


def run(args: argparse.Namespace) -> int:
    from cosil.analysis.video import record_video

    if args.out is not None:  # checked before any work; the default needs the design's id
        check_out_file(args.out, "--out", suffixes=(".mp4", ".gif"))
    dirs = discover_runs([args.dir], one=True)
    if len(dirs) != 1 or Path(dirs[0]).resolve() != Path(args.dir).resolve():
        raise ValueError(
            f"{args.dir} is not one run directory (found {len(dirs)} inside); "
            "cosil video takes one run directory"
        )
    run = load_run(dirs[0])
    d = resolve_design(run, args.design)
    out = args.out or f"{Path(run.path).resolve().name}-design{d.design_id}.mp4"
    check_out_file(out, "--out", suffixes=(".mp4", ".gif"))
    try:
        loader = results.default_policy_loader()  # looked up at call time: tests patch it
    except ImportError as exc:
        raise ValueError(
            f"cosil video needs the policy loader cosil.runs.policy_io, which "
            f"is not available ({exc})"
        ) from exc
    policy = loader(run.path, d.design_id)
    written = record_video(
        run.robot,
        d.design,
        policy,
        out,
        steps=args.steps,
        width=args.size[0],
        height=args.size[1],
        seed=args.seed,
    )
    print(f"wrote {written} ({run.robot}, design {d.design_id}, score {d.score:.1f})")
    return 0


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``cosil video DIR --design best|last|ID [--out FILE.mp4]``."""
    p = subparsers.add_parser(
        "video",
        help="record a design's trained policy from a run directory (MP4, GIF fallback)",
        usage="%(prog)s DIR [--design best|last|ID] [--out FILE.mp4] [options]",
    )
    p.add_argument("dir", metavar="DIR", help="run directory")
    p.add_argument("--design", default="best", help="best, last or a design id (default best)")
    p.add_argument(
        "--out",
        default=None,
        help="video file (.mp4; .gif written if MP4 fails; default RUN-designID.mp4 in the "
        "current directory, RUN being the run directory's name)",
    )
    p.add_argument(
        "--steps",
        type=at_least(1),
        default=None,
        help="env steps (default: 10 s of simulated time); ~30 of them a second are filmed",
    )
    p.add_argument(
        "--size", type=frame_size, default=VIDEO_SIZE, help="frame size WxH (default 640x360)"
    )
    p.add_argument(
        "--seed", type=at_least(0), default=0, help="seed of the env reset (an integer >= 0)"
    )
    p.set_defaults(run=run)
    return p
