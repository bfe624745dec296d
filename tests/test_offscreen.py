"""Frames drawn in the shared OpenGL context equal ``mujoco.Renderer``'s own, model by model."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import cosil.envs
from cosil.envs.offscreen import OffscreenRenderer


def _env(robot: str, seed: int):
    env = cosil.envs.make(robot, render_mode="rgb_array", width=80, height=60).unwrapped
    rng = np.random.default_rng(seed)
    space = env.design_space
    env.reset(seed=seed, options={"design": rng.uniform(space.low, space.high)})
    return env


def _reference(env) -> tuple[np.ndarray, np.ndarray]:
    """mujoco.Renderer's RGB frame and each pixel's geom id (-1: no geom)."""
    with mujoco.Renderer(env.model, env.height, env.width) as renderer:
        renderer.update_scene(env.data, camera=env.camera())
        rgb = renderer.render()
        renderer.enable_segmentation_rendering()
        renderer.update_scene(env.data, camera=env.camera())
        seg = renderer.render()
    return rgb, np.where(seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM, seg[..., 0], -1)


@pytest.mark.parametrize("robot", ["halfcheetah", "walker", "humanoid", "go1"])
def test_frames_and_geom_ids_equal_mujocos_renderer(robot):
    env = _env(robot, seed=3)
    try:
        rgb = env.render()  # each renderer's first frame (Go1's differs from its later ones)
        steady = env.render()
        ids = env.renderer.geom_ids()
        ref_rgb, ref_ids = _reference(env)
        assert np.array_equal(rgb, ref_rgb)
        assert np.array_equal(ids, ref_ids)
        assert (ids >= 0).any() and (ids < 0).any()  # robot and floor, and sky
        assert np.array_equal(env.render(), steady)  # the segmentation pass restored the flags
    finally:
        env.close()


def test_renderers_of_two_models_interleave_and_close_independently():
    # Each draws into its own model's framebuffer in the one shared context.
    a, b = _env("walker", seed=0), _env("halfcheetah", seed=1)
    try:
        a.render(), b.render()
        first_a, first_b = a.render(), b.render()
        assert not np.array_equal(first_a, first_b)
        assert np.array_equal(a.render(), first_a) and np.array_equal(b.render(), first_b)
        a.close()
        assert np.array_equal(b.render(), first_b)
    finally:
        a.close()
        b.close()


def test_a_frame_larger_than_the_offscreen_buffer_or_after_close_is_refused():
    env = _env("walker", seed=0)
    with pytest.raises(ValueError, match="larger than the model's offscreen buffer"):
        OffscreenRenderer(env.model, env.model.vis.global_.offheight + 1, 10)
    renderer = OffscreenRenderer(env.model, 10, 10)
    renderer.close()
    with pytest.raises(RuntimeError, match="after close"):
        renderer.render()
    env.close()
