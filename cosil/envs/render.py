"""Pictures of designs: one frame of a design standing, and strips of several designs."""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

import cosil.envs


def render_design(
    robot: str,
    design: Sequence[float] | NDArray[np.floating] | None = None,
    *,
    width: int = 640,
    height: int = 360,
    settle_steps: int = 0,
    camera_scale: float | None = None,
) -> NDArray[np.uint8]:
    """An RGB frame of ``robot`` with ``design`` in its start pose (after ``settle_steps``
    zero-action steps, to show it resting on the floor), from the robot's camera: its distance is
    fixed per robot (fitted to the default design), so designs rendered alike share one scale;
    ``camera_scale`` multiplies it (e.g. to fit a design far larger than the default)."""
    env = cosil.envs.make(robot, render_mode="rgb_array", width=width, height=height).unwrapped
    env.camera_scale = camera_scale
    try:
        options = None if design is None else {"design": np.asarray(design, dtype=np.float64)}
        env.reset(seed=0, options=options)
        for _ in range(settle_steps):
            env.step(np.zeros(env.action_space.shape))
        return env.render()
    finally:
        env.close()


def common_camera_scale(robot: str, designs: Sequence[NDArray[np.floating]]) -> float:
    """One ``camera_scale`` that backs the camera off enough for the tallest of ``designs``
    (1 when none stands taller than the default design)."""
    env = cosil.envs.make(robot).unwrapped
    scales = []
    for design in designs:
        env.set_design(design)
        scales.append(env.height_scale)
    return max(1.0, *scales)


def design_strip(frames: Sequence[NDArray[np.uint8]], columns: int = 5) -> NDArray[np.uint8]:
    """Frames tiled left to right, row after row (as the paper's Figs. 8-10)."""
    if not frames:
        raise ValueError("design_strip needs at least one frame")
    h, w, c = frames[0].shape
    rows = -(-len(frames) // columns)
    cols = min(columns, len(frames))
    out = np.full((rows * h, cols * w, c), 255, dtype=np.uint8)
    for i, frame in enumerate(frames):
        r, k = divmod(i, columns)
        out[r * h : (r + 1) * h, k * w : (k + 1) * w] = frame
    return out


def png_bytes(image: NDArray[np.uint8]) -> bytes:
    """``image`` encoded as a PNG (the caller writes it: atomically, never through a link)."""
    import imageio.v3 as iio

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return iio.imwrite("<bytes>", image, extension=".png")
