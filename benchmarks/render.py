"""Rendering designs: seconds per design pictured (a new model each, its first frame), with
``mujoco.Renderer`` (an OpenGL context of its own per model) against cosil's renderer (every
model in one context, :mod:`cosil.envs.offscreen`), the two interleaved design by design.

Prints one JSON object on its last line:
``{"robot": ..., "size": [w, h], "designs": n, "mujoco_renderer_s": ..., "shared_context_s":
..., "ratio": ..., "frames_equal": true}``; each time is the median over the designs.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import cosil.envs  # noqa: E402
from cosil.envs.offscreen import OffscreenRenderer  # noqa: E402


def first_frame(env, make) -> tuple[float, np.ndarray]:
    """Seconds to make a renderer for ``env``'s model and draw its first frame."""
    start = time.perf_counter()
    renderer = make(env.model, env.height, env.width)
    renderer.update_scene(env.data, camera=env.camera())
    frame = renderer.render()
    seconds = time.perf_counter() - start
    renderer.close()
    return seconds, frame


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--robot", default="walker")
    parser.add_argument("--designs", type=int, default=8)
    parser.add_argument("--size", type=int, nargs=2, default=(320, 240), metavar=("W", "H"))
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    width, height = args.size
    env = cosil.envs.make(args.robot, render_mode="rgb_array", width=width, height=height)
    env = env.unwrapped
    OffscreenRenderer(env.model, 1, 1).close()  # the shared context, made once a process
    own, shared, equal = [], [], True
    for _ in range(args.designs):
        space = env.design_space
        env.reset(seed=0, options={"design": rng.uniform(space.low, space.high)})
        t_own, a = first_frame(env, mujoco.Renderer)
        t_shared, b = first_frame(env, OffscreenRenderer)
        own.append(t_own)
        shared.append(t_shared)
        equal &= bool(np.array_equal(a, b))
    out = {
        "robot": args.robot,
        "size": [width, height],
        "designs": args.designs,
        "mujoco_renderer_s": round(float(np.median(own)), 3),
        "shared_context_s": round(float(np.median(shared)), 3),
        "ratio": round(float(np.median(own) / np.median(shared)), 2),
        "frames_equal": equal,
        "gl": os.environ["MUJOCO_GL"],
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
