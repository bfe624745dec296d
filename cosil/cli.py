"""The ``cosil`` command line."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np


def _demo(args: argparse.Namespace) -> int:
    """Random designs of a robot with a random policy: returns, features and a picture."""
    import cosil
    from cosil.envs.render import common_camera_scale, design_strip, render_design, save_png

    env = cosil.envs.make(args.robot).unwrapped
    env.action_space.seed(args.seed)
    rng = np.random.default_rng(args.seed)
    designs = [env.default_design] + [
        rng.uniform(env.design_space.low, env.design_space.high) for _ in range(args.designs - 1)
    ]
    os.makedirs(args.out, exist_ok=True)
    summary, frames = [], []
    start = time.perf_counter()
    for i, design in enumerate(designs):
        env.reset(seed=args.seed + i, options={"design": design})
        total, steps, terminated = 0.0, 0, False
        while steps < args.steps and not terminated:
            _, reward, terminated, _, _ = env.step(env.action_space.sample())
            total += float(reward)
            steps += 1
        summary.append({"design": design.round(4).tolist(), "return": total, "steps": steps})
        print(f"design {i}: {np.round(design, 3)} return {total:8.2f} over {steps} steps")
    scale = common_camera_scale(args.robot, designs)
    for design in designs:
        frames.append(render_design(args.robot, design, width=320, height=320, camera_scale=scale))
    save_png(os.path.join(args.out, "designs.png"), design_strip(frames))
    with open(os.path.join(args.out, "demo.json"), "w") as f:
        json.dump({"robot": args.robot, "designs": summary}, f, indent=2)
    print(f"{len(designs)} designs in {time.perf_counter() - start:.1f} s; results in {args.out}/")
    return 0


def _render(args: argparse.Namespace) -> int:
    from cosil.envs.render import render_design, save_png

    frame = render_design(args.robot, args.design, width=args.width, height=args.height)
    save_png(args.out, frame)
    print(f"wrote {args.out}")
    return 0


def _config_flags(parser: argparse.ArgumentParser) -> None:
    """One flag per config field (``--episodes-per-design 50``), documented from the field."""
    import dataclasses
    import typing

    from cosil.coadapt.config import CoDesignConfig

    hints = typing.get_type_hints(CoDesignConfig)
    group = parser.add_argument_group("config fields (defaults: the chosen preset)")
    for f in dataclasses.fields(CoDesignConfig):
        if f.name in ("robot", "method", "seed", "preset"):
            continue
        flag = "--" + f.name.replace("_", "-")
        kind, help_text = hints[f.name], f.metadata["help"]
        if kind is bool:
            group.add_argument(flag, action=argparse.BooleanOptionalAction, help=help_text)
        elif typing.get_origin(kind) is tuple:
            item = typing.get_args(kind)[0]
            group.add_argument(
                flag, type=item, nargs="+", metavar=item.__name__.upper(), help=help_text
            )
        else:
            group.add_argument(flag, type=kind, metavar=kind.__name__.upper(), help=help_text)


def _overrides(args: argparse.Namespace) -> dict:
    import dataclasses

    from cosil.coadapt.config import CoDesignConfig

    names = {f.name for f in dataclasses.fields(CoDesignConfig)} - {
        "robot",
        "method",
        "seed",
        "preset",
    }
    return {n: getattr(args, n) for n in names if getattr(args, n, None) is not None}


def _train(args: argparse.Namespace) -> int:
    from cosil.coadapt.presets import make_config
    from cosil.experiment.session import train

    config = make_config(args.robot, args.method, args.preset, args.seed, **_overrides(args))
    out = args.out or os.path.join("runs", f"{args.robot}-{args.method}-seed{args.seed}")
    session = train(config, out)
    print(
        f"results in {session.run_dir.path}/ (cosil report {session.run_dir.path} --out "
        f"{session.run_dir.path}/report)"
    )
    return 0


def _resume(args: argparse.Namespace) -> int:
    from cosil.experiment.session import resume

    session = resume(args.dir)
    if session is None:
        print(f"{args.dir}: the run is already complete")
    return 0


def build_parser() -> argparse.ArgumentParser:
    import cosil

    robots = sorted(cosil.envs.ROBOTS)
    parser = argparse.ArgumentParser(prog="cosil", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="random designs of a robot, with a picture of them")
    demo.add_argument("robot", choices=robots)
    demo.add_argument("--designs", type=int, default=5, help="how many designs (first: stock)")
    demo.add_argument("--steps", type=int, default=300, help="random-action steps per design")
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--out", default="runs/demo", help="output directory")
    demo.set_defaults(run=_demo)

    render = sub.add_parser("render", help="render one design of a robot to a PNG")
    render.add_argument("robot", choices=robots)
    render.add_argument("--design", type=float, nargs="+", default=None)
    render.add_argument("--out", required=True, help="PNG file to write")
    render.add_argument("--width", type=int, default=480)
    render.add_argument("--height", type=int, default=480)
    render.set_defaults(run=_render)

    from cosil.coadapt.config import METHODS
    from cosil.coadapt.presets import SIZE_PRESETS

    train = sub.add_parser(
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
    _config_flags(train)
    train.set_defaults(run=_train)

    resume = sub.add_parser("resume", help="continue a run from its newest valid checkpoint")
    resume.add_argument("dir", help="the run directory")
    resume.set_defaults(run=_resume)

    from cosil.experiment.report import add_report_parser, add_video_parser

    add_report_parser(sub)
    add_video_parser(sub)

    from cosil.experiment.sweep import add_sweep_parser

    add_sweep_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    from cosil.envs.base import RenderingUnavailable
    from cosil.experiment.atomic import RunDirError

    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except (ValueError, RenderingUnavailable, RunDirError) as err:  # clear message, no trace
        print(f"cosil: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
