"""``cosil render ROBOT --design ... [--out FILE.png]``: one design, rendered."""

from __future__ import annotations

import argparse
from typing import Any

from cosil.cli.sizes import pixels


def run(args: argparse.Namespace) -> int:
    from cosil.cli.sizes import check_out_file
    from cosil.envs.render import png_bytes, render_design
    from cosil.runs.atomic import atomic_write_bytes

    out = args.out or f"{args.robot}.png"
    check_out_file(out, "--out", suffixes=(".png",))
    frame = render_design(args.robot, args.design, width=args.width, height=args.height)
    atomic_write_bytes(out, png_bytes(frame))
    print(f"wrote {out}")
    return 0


def add_parser(subparsers: Any, robots: list[str]) -> None:
    render = subparsers.add_parser("render", help="render one design of a robot to a PNG")
    render.add_argument("robot", choices=robots, help="the robot")
    render.add_argument(
        "--design",
        type=float,
        nargs="+",
        default=None,
        metavar="X",
        help="the design parameters in the robot's design space (default: the stock design)",
    )
    render.add_argument("--out", default=None, help="PNG file to write (default ROBOT.png)")
    render.add_argument("--width", type=pixels, default=640, help="image width (16-8192)")
    render.add_argument("--height", type=pixels, default=360, help="image height (16-8192)")
    render.set_defaults(run=run)
