"""``cosil report DIR [DIR ...] [--out OUT]``: figures, videos and an index.html."""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path
from typing import Any

from cosil.analysis.intervals import DEFAULT_REPS
from cosil.analysis.summary import BASELINE, DROP_EPISODES
from cosil.analysis.variants import base_method
from cosil.cli.sizes import at_least, check_out_dir, frame_size
from cosil.coadapt.config import METHODS
from cosil.runs.atomic import RunDirError
from cosil.runs.runlog import printable


def run(args: argparse.Namespace) -> int:
    from cosil.analysis.report import build_report  # here: Matplotlib is for this command only

    start = time.perf_counter()
    out = args.out or default_out(args.dirs)
    check_out_dir(out, "--out")
    try:
        with warnings.catch_warnings():
            # a figure not made is a warning for library callers; here its note says it once
            warnings.filterwarnings("ignore", r".*: not made \(", RuntimeWarning)
            report = build_report(
                args.dirs,
                out,
                include_bootstrap=not args.no_bootstrap,
                strips=not args.no_render,
                videos=not (args.no_render or args.no_video),
                max_strip_designs=args.strip_designs,
                tile=args.tile,
                video_steps=args.video_steps,
                video_size=args.video_size,
                bootstrap_reps=args.bootstrap_reps,
                drop_episodes=args.drop_episodes,
                paired_reference=args.paired_reference,
            )
    except RunDirError as exc:
        print(printable(f"cosil: error: {exc}"), file=sys.stderr)
        return 2
    for note in report.notes:  # notes quote the runs' files: status lines, paths
        print(printable(f"note: {note}", keep="\t"), file=sys.stderr)
    runs, files = len(report.data["runs"]), len(report.files)
    print(
        f"{runs} run{'s' * (runs != 1)}, {files} file{'s' * (files != 1)} in "
        f"{time.perf_counter() - start:.1f} s; open {report.index}"
    )
    return 0


def default_out(dirs: list[str]) -> str:
    """``NAME-report`` for one directory (NAME: its name), ``report`` for several."""
    if len(dirs) == 1:
        return f"{Path(dirs[0]).resolve().name}-report"
    return "report"


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``cosil report DIR [DIR ...] [--out OUT]`` to a ``add_subparsers()`` object."""
    p = subparsers.add_parser(
        "report",
        help="figures, videos and an index.html from run directories",
        usage="%(prog)s DIR [DIR ...] [--out OUT] [--no-bootstrap] [--no-video] [options]",
        description="Read run directories (or sweep directories holding them), group them by "
        "robot and method, and write the paper's figures, design strips, best-design videos "
        "and an offline index.html into OUT.",
    )
    p.add_argument("dirs", nargs="+", metavar="DIR", help="run directory or sweep directory")
    p.add_argument(
        "--out",
        default=None,
        help="output directory (created; own files replaced; default NAME-report for one "
        "directory NAME, report for several)",
    )
    p.add_argument(
        "--no-bootstrap",
        action="store_true",
        help="leave the bootstrap (random) designs out of every score: figures, the best-design "
        "table, the statistics and the paired comparison",
    )
    p.add_argument("--no-render", action="store_true", help="no design strips and no videos")
    p.add_argument("--no-video", action="store_true", help="no best-design videos")
    p.add_argument(
        "--strip-designs",
        type=at_least(1),
        default=10,
        help="designs per strip, evenly picked (default 10, as the paper)",
    )
    p.add_argument("--tile", type=frame_size, default=(640, 360), help="strip tile size WxH")
    p.add_argument(
        "--video-steps",
        type=at_least(1),
        default=None,
        help="env steps per video (default: 10 s of simulated time)",
    )
    p.add_argument("--video-size", type=frame_size, default=(640, 360), help="video size WxH")
    p.add_argument(
        "--bootstrap-reps",
        type=at_least(100),
        default=DEFAULT_REPS,
        help=f"bootstrap resamples per 95%% interval (default {DEFAULT_REPS})",
    )
    p.add_argument(
        "--drop-episodes",
        type=at_least(1),
        default=DROP_EPISODES,
        metavar="K",
        help=f"episodes each side of a design change in the return drop (Fig. 7b; default "
        f"{DROP_EPISODES})",
    )
    p.add_argument(
        "--paired-reference",
        default=BASELINE,
        type=_reference,
        metavar="METHOD",
        help=f"method the paired per-seed differences are taken to (default {BASELINE}), or a "
        "variant of one as the report names it (coadapt[optimiser=random,random_samples=1]); "
        "every other method of a robot is paired with its runs of the same seed",
    )
    p.set_defaults(run=run)
    return p


def _reference(text: str) -> str:
    """A method, or a variant of one (``METHOD[field=value,...]``)."""
    base = base_method(text)
    if base not in METHODS or (text != base and not text.endswith("]")):
        raise argparse.ArgumentTypeError(
            f"{text!r} is no method; choose one of {list(METHODS)}, or a variant of one as "
            "the report names it, e.g. coadapt[optimiser=random,random_samples=1]"
        )
    return text
