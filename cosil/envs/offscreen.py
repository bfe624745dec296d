"""Offscreen frames of MuJoCo models, every model drawn in one OpenGL context per thread.

``mujoco.Renderer`` makes an OpenGL context of its own for every model. With Mesa's software
renderer (llvmpipe, what a machine without a GPU draws with) a new context costs about 1.4 s
before its first frame (its first ``MjrContext`` and the shaders' compilation), where a model's
``MjrContext`` in a context already made costs about 0.25 s. The robots compile a new model for
every design, and a report pictures many designs, so all of them share one context here. Each
model still gets its own ``MjrContext`` (its meshes and textures) and offscreen framebuffer.
"""

from __future__ import annotations

import threading
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

__all__ = ["OffscreenRenderer"]

_THREAD = threading.local()


def _shared_context() -> Any:
    """This thread's OpenGL context, made current (made on first use; it lives as long as the
    thread). Its own size does not matter: frames are drawn in each model's offscreen buffer."""
    context = getattr(_THREAD, "context", None)
    if context is None:
        from mujoco import gl_context

        if getattr(gl_context, "GLContext", None) is None:  # MUJOCO_GL=disable
            raise RuntimeError("no OpenGL backend: MUJOCO_GL disables it")
        context = _THREAD.context = gl_context.GLContext(64, 64)
    context.make_current()
    return context


class OffscreenRenderer:
    """RGB frames of one model's scene, ``height`` x ``width`` pixels (what
    ``mujoco.Renderer(model, height, width)`` draws, in the shared context)."""

    def __init__(self, model: mujoco.MjModel, height: int, width: int, max_geom: int = 10000):
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise ValueError(
                f"frame {width}x{height} is larger than the model's offscreen buffer "
                f"{model.vis.global_.offwidth}x{model.vis.global_.offheight}"
            )
        self.model = model
        self.height, self.width = height, width
        self.scene = mujoco.MjvScene(model, maxgeom=max_geom)
        self._option = mujoco.MjvOption()
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._context = _shared_context()  # the MjrContext below belongs to this one
        self._mjr: mujoco.MjrContext | None = mujoco.MjrContext(
            model, mujoco.mjtFontScale.mjFONTSCALE_150.value
        )

    def update_scene(self, data: mujoco.MjData, camera: mujoco.MjvCamera) -> None:
        """The scene of ``data``'s state seen from ``camera``."""
        mujoco.mjv_updateScene(
            self.model, data, self._option, None, camera, mujoco.mjtCatBit.mjCAT_ALL.value,
            self.scene,
        )  # fmt: skip

    def render(self) -> NDArray[np.uint8]:
        """The scene as an RGB frame (rows top to bottom)."""
        return self._draw()

    def geom_ids(self) -> NDArray[np.int32]:
        """Each pixel's geom id in the scene, -1 where no geom of the model is seen (the
        scene's other objects: the sky, decorations)."""
        flags = self.scene.flags
        saved = flags.copy()
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        try:
            rgb = self._draw().astype(np.int64)
        finally:
            np.copyto(flags, saved)
        segid = rgb[..., 0] + rgb[..., 1] * 2**8 + rgb[..., 2] * 2**16  # 0: background
        geoms = self.scene.geoms[: self.scene.ngeom]
        lookup = np.full(len(geoms) + 2, -1, dtype=np.int32)  # the last: any id out of range
        for g in geoms:
            if g.segid >= 0 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lookup[g.segid + 1] = g.objid
        return lookup[np.clip(segid, 0, len(geoms) + 1)]

    def _draw(self) -> NDArray[np.uint8]:
        if self._mjr is None:
            raise RuntimeError("OffscreenRenderer: render after close")
        self._context.make_current()  # another renderer (mujoco.Renderer) may have switched
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._mjr)
        mujoco.mjr_render(self._rect, self.scene, self._mjr)
        frame = np.empty((self.height, self.width, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(frame, None, self._rect, self._mjr)
        return np.ascontiguousarray(frame[::-1])  # OpenGL's rows run bottom to top

    def close(self) -> None:
        """Free the model's ``MjrContext`` (the shared OpenGL context stays)."""
        if self._mjr is not None:
            self._context.make_current()
            self._mjr.free()
            self._mjr = None
