"""``cosil demo ROBOT``: random designs of a robot with a random policy, and a picture."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from cosil.cli.sizes import at_least


def run(args: argparse.Namespace) -> int:
    """Random designs of a robot with a random policy: returns, features and a picture."""
    import cosil
    from cosil.cli.sizes import check_out_dir
    from cosil.envs.render import common_camera_scale, design_strip, png_bytes, render_design
    from cosil.runs.files import write_in_dir

    check_out_dir(args.out, "--out")

    env = cosil.envs.make(args.robot).unwrapped
    env.action_space.seed(args.seed)
    rng = np.random.default_rng(args.seed)
    designs = [env.default_design] + [
        rng.uniform(env.design_space.low, env.design_space.high) for _ in range(args.designs - 1)
    ]
    summary, frames = [], []
    start = time.perf_counter()
    for i, design in enumerate(designs):
        env.reset(seed=args.seed + i, options={"design": design})
        total, steps, terminated = 0.0, 0, False
        while steps < args.steps and not terminated:
            _, reward, terminated, _, _ = env.step(env.action_space.sample())
            total += float(reward)
            steps += 1
        summary.append({"design": design.tolist(), "return": total, "steps": steps})  # exact
        print(f"design {i}: {np.round(design, 3)} return {total:8.2f} over {steps} steps")
    scale = common_camera_scale(args.robot, designs)
    for design in designs:
        frames.append(render_design(args.robot, design, width=320, height=320, camera_scale=scale))
    out = Path(args.out)  # written through a descriptor of the folder: never through a link
    write_in_dir(out / "designs.png", png_bytes(design_strip(frames)))
    text = json.dumps({"robot": args.robot, "designs": summary}, indent=2, allow_nan=False)
    write_in_dir(out / "demo.json", (text + "\n").encode())
    n, took = len(designs), time.perf_counter() - start
    print(f"{n} design{'s' * (n != 1)} in {took:.1f} s; results in {args.out}/")
    return 0


def add_parser(subparsers: Any, robots: list[str]) -> None:
    demo = subparsers.add_parser("demo", help="random designs of a robot, with a picture of them")
    demo.add_argument("robot", choices=robots, help="the robot")
    demo.add_argument(
        "--designs", type=at_least(1), default=5, help="how many designs (first: stock; default 5)"
    )
    demo.add_argument(
        "--steps",
        type=at_least(1),
        default=300,
        help="random-action steps per design, at most (default 300; a fall ends it sooner)",
    )
    demo.add_argument(
        "--seed", type=at_least(0), default=0, help="seed of the random designs (default 0)"
    )
    demo.add_argument("--out", default="runs/demo", help="output directory (default runs/demo)")
    demo.set_defaults(run=run)
