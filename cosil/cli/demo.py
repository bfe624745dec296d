"""``cosil demo ROBOT``: random designs of a robot with a random policy, and a picture."""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any

import numpy as np


def run(args: argparse.Namespace) -> int:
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


def add_parser(subparsers: Any, robots: list[str]) -> None:
    demo = subparsers.add_parser("demo", help="random designs of a robot, with a picture of them")
    demo.add_argument("robot", choices=robots)
    demo.add_argument("--designs", type=int, default=5, help="how many designs (first: stock)")
    demo.add_argument("--steps", type=int, default=300, help="random-action steps per design")
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--out", default="runs/demo", help="output directory")
    demo.set_defaults(run=run)
